"""Train conditions x seeds on the paper map and compare their learning curves.

    python scripts/compare_conditions.py --seeds 0 1 2 3 4 --out results/paper_conditions

Each (condition, seed) run is ``configs/<condition>.yaml`` with ``train.seed=<seed>``,
greedy evaluations every ``--eval-every`` episodes; finished runs are skipped, so a killed
comparison resumes. Writes ``<out>/learning_curves.png`` and ``<out>/summary.md`` (and
``summary.json``): per condition, mean and spread over seeds of the steps to mission per
episode, episodes to a competent policy (the first greedy evaluation with success >= 90%),
the final greedy steps, steps in GPS-denied areas, collisions and wall-clock.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import time
from pathlib import Path

import numpy as np

from pavrl.training.checkpoint import CheckpointError, load_checkpoint
from pavrl.training.config import load_config
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
COMPETENT = 0.9


def run_one(
    condition: str, seed: int, out: Path, episodes: int | None, eval_every: int, extra: list[str]
) -> dict:
    name = f"{condition}_seed{seed}"
    run_dir = out / "runs" / name
    overrides = [
        f"train.seed={seed}",
        f"train.name={name}",
        f"train.runs_dir={out / 'runs'}",
        f"train.checkpoint_every={eval_every}",
        "train.eval_episodes=4",
        "train.progress_seconds=0",
        *extra,
    ]
    if episodes is not None:
        overrides.append(f"train.episodes={episodes}")
    config = load_config(ROOT / "configs" / f"{condition}.yaml", overrides)
    timing_file = run_dir / "wall_clock.json"
    try:
        done = (
            load_checkpoint(run_dir)["counters"]["episodes"] >= config.train.episodes and timing_file.exists()
        )
    except CheckpointError:
        done = False
    if not done:
        started = time.perf_counter()
        if (run_dir / "checkpoints" / "last.pt").exists():  # a killed run: continue it
            Trainer.resume(run_dir, {"train.episodes": config.train.episodes}).train()
        else:
            Trainer(config).train()
        timing_file.write_text(json.dumps({"seconds": time.perf_counter() - started}))
        print(f"{name}: {json.loads(timing_file.read_text())['seconds']:.0f} s", flush=True)
    return {
        "run_dir": run_dir,
        "seconds": json.loads(timing_file.read_text())["seconds"],
        "episodes": config.train.episodes,
        "max_steps": config.env.task.max_steps,
    }


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def summarize(condition: str, runs: list[dict]) -> dict:
    curves, competence, final_steps, gps, collisions = [], [], [], [], []
    competence_no_bias, final_no_bias, cues, weights = [], [], [], []
    for run in runs:
        rows = read_csv(run["run_dir"] / "metrics.csv")[: run["episodes"]]
        curves.append([int(r["episode_steps"]) for r in rows])
        if rows and rows[-1].get("arbitration_weight"):
            weights.append([float(r["arbitration_weight"]) for r in rows])
        cues.append([float(rows[-1][f"cue_value_{c}"]) for c in ("gate", "gps_denied", "nlos")])
        gps.append(statistics.mean(int(r["gps_denied_steps"]) for r in rows))
        collisions.append(statistics.mean(int(r["collisions"]) for r in rows))
        evaluations = read_csv(run["run_dir"] / "evaluations.csv")
        good = [int(e["episode"]) for e in evaluations if float(e["success_rate"]) >= COMPETENT]
        competence.append(good[0] if good else None)
        final_steps.append(float(evaluations[-1]["mean_steps"]))
        if evaluations[-1].get("success_rate_no_bias"):
            plain = [int(e["episode"]) for e in evaluations if float(e["success_rate_no_bias"]) >= COMPETENT]
            competence_no_bias.append(plain[0] if plain else None)
            final_no_bias.append(float(evaluations[-1]["mean_steps_no_bias"]))
    reached = [c for c in competence if c is not None]
    return {
        "condition": condition,
        "seeds": len(runs),
        "curves": curves,
        "episodes_to_competence": competence,
        "competent_runs": len(reached),
        "median_episodes_to_competence": statistics.median(reached) if reached else None,
        "final_greedy_steps": final_steps,
        "mean_gps_denied_steps_per_episode": statistics.mean(gps),
        "mean_collisions_per_episode": statistics.mean(collisions),
        "wall_clock_s": [run["seconds"] for run in runs],
        "cue_values": cues,
        "arbitration_weights": weights,
        "episodes_to_competence_no_bias": competence_no_bias or None,
        "final_greedy_steps_no_bias": final_no_bias or None,
    }


def plot(summaries: list[dict], path: Path, window: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arbitrated = [s for s in summaries if s["arbitration_weights"]]
    fig, axes = plt.subplots(1, 2 if arbitrated else 1, figsize=(14 if arbitrated else 8, 4.5), squeeze=False)
    ax = axes[0, 0]
    for summary in summaries:
        length = min(len(c) for c in summary["curves"])
        curves = np.array([c[:length] for c in summary["curves"]], dtype=float)
        kernel = np.ones(window) / window
        smooth = np.array([np.convolve(c, kernel, mode="valid") for c in curves])
        x = np.arange(window, length + 1)
        mean = smooth.mean(axis=0)
        (line,) = ax.plot(x, mean, label=f"{summary['condition']} ({summary['seeds']} seeds)")
        ax.fill_between(x, smooth.min(axis=0), smooth.max(axis=0), color=line.get_color(), alpha=0.2)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"steps to accomplish the mission ({window}-episode mean)")
    ax.set_yscale("log")
    ax.set_title("Learning rate on the paper map: mean over seeds, band = min..max")
    ax.legend()
    ax.grid(alpha=0.3)
    if arbitrated:
        right = axes[0, 1]
        for summary in arbitrated:
            length = min(len(w) for w in summary["arbitration_weights"])
            w = np.array([c[:length] for c in summary["arbitration_weights"]])
            (line,) = right.plot(np.arange(1, length + 1), w.mean(axis=0), label=summary["condition"])
            right.fill_between(
                np.arange(1, length + 1), w.min(axis=0), w.max(axis=0), color=line.get_color(), alpha=0.2
            )
        right.set_xlabel("episode")
        right.set_ylabel("arbitration weight w (share of Q_MB)")
        right.set_ylim(0, 1)
        right.set_title("Arbitration weight over training")
        right.legend()
        right.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(summaries: list[dict]) -> str:
    lines = [
        "| condition | seeds | runs competent | median episodes to competence (per seed) | "
        "final greedy steps (per seed) | GPS-denied agent-steps / episode | collisions / episode | "
        "wall-clock per run (s) |",
        "|---|---:|---:|---|---|---:|---:|---:|",
    ]
    for s in summaries:
        per_seed = ", ".join("-" if c is None else str(c) for c in s["episodes_to_competence"])
        finals = ", ".join(f"{v:.0f}" for v in s["final_greedy_steps"])
        lines.append(
            f"| {s['condition']} | {s['seeds']} | {s['competent_runs']} "
            f"| {s['median_episodes_to_competence']} "
            f"({per_seed}) | {statistics.mean(s['final_greedy_steps']):.1f} ({finals}) | "
            f"{s['mean_gps_denied_steps_per_episode']:.1f} | {s['mean_collisions_per_episode']:.1f} | "
            f"{statistics.mean(s['wall_clock_s']):.0f} |"
        )
    lines += [
        "",
        "Greedy evaluation with w_P = 0 (the instrumental values alone) of the Pavlovian conditions:",
        "",
        "| condition | runs competent | median episodes to competence (per seed) "
        "| final greedy steps (per seed) |",
        "|---|---:|---|---|",
    ]
    for s in summaries:
        if not s["episodes_to_competence_no_bias"]:
            continue
        reached = [c for c in s["episodes_to_competence_no_bias"] if c is not None]
        per_seed = ", ".join("-" if c is None else str(c) for c in s["episodes_to_competence_no_bias"])
        finals = ", ".join(f"{v:.0f}" for v in s["final_greedy_steps_no_bias"])
        median = statistics.median(reached) if reached else None
        lines.append(
            f"| {s['condition']} | {len(reached)} | {median} ({per_seed}) | "
            f"{statistics.mean(s['final_greedy_steps_no_bias']):.1f} ({finals}) |"
        )
    lines += ["", "Cue values at the end of training (gate, GPS-denied, NLOS), per seed:", ""]
    for s in summaries:
        if s["condition"] == "paper_instrumental":
            continue  # w_P = 0: its cue values play no part
        values = "; ".join("(" + ", ".join(f"{v:+.2f}" for v in seed) + ")" for seed in s["cue_values"])
        lines.append(f"- {s['condition']}: {values}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--conditions", nargs="+", default=["paper_instrumental", "paper_pavlovian", "paper_pavlovian_fixed"]
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=None, help="override every config's train.episodes")
    parser.add_argument("--eval-every", type=int, default=20, help="episodes between greedy evaluations")
    parser.add_argument("--window", type=int, default=10, help="smoothing window of the curves, episodes")
    parser.add_argument("--out", type=Path, default=Path("results/paper_conditions"))
    parser.add_argument("overrides", nargs="*", help="extra dotted.key=value overrides for every run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summaries = []
    for condition in args.conditions:
        runs = [
            run_one(condition, seed, args.out, args.episodes, args.eval_every, args.overrides)
            for seed in args.seeds
        ]
        summaries.append(summarize(condition, runs))
    plot(summaries, args.out / "learning_curves.png", args.window)
    table = markdown(summaries)
    (args.out / "summary.md").write_text(table)
    (args.out / "summary.json").write_text(
        json.dumps(
            [{k: v for k, v in s.items() if k not in ("curves", "arbitration_weights")} for s in summaries],
            indent=2,
        )
    )
    print(table)


if __name__ == "__main__":
    main()
