"""Evaluation of trained runs on groups of maps, against the oracle on each map.

    python -m pavrl.study.generalization RUN_DIR [RUN_DIR ...] \\
        --group seen=generated:24x24:0-9 --group held_out=generated:24x24:1000-1019 \\
        --group paper=paper --episodes 4 --out results/generalization

For every run (its ``best.pt``, which training chose on its own validation map ``env.map``,
or ``--checkpoint last.pt``) and every map of every group: the success rate and steps to
mission of the run's evaluation policy (greedy unless its ``train.eval_network`` and
``train.eval_temperature`` say otherwise) over ``--episodes`` episodes (they differ by the
GPS-denied position noise and the softmax's draws), and the oracle's proven lower bound on
the team's steps to mission on that map
(:func:`pavrl.envs.oracle.oracle_bound`; "not computed" where its exact search is too
large; kept in ``OUT/oracle_cache.json`` for the next evaluation). Writes
``generalization.json`` (every map) and ``generalization.md`` (per group: success rate,
steps to mission, their ratio to the oracle).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from pavrl.envs.maps import expand_map_specs, map_from_spec
from pavrl.envs.oracle import oracle_record
from pavrl.files import atomic_write_text
from pavrl.training.checkpoint import CheckpointError
from pavrl.training.evaluate import POLICY_NETWORKS, evaluate_greedy, load_agent, policy_name


def evaluate_groups(
    run_dirs: list[Path],
    groups: dict[str, list[str]],
    episodes: int,
    checkpoint: str,
    seed: int = 0,
    oracle_cache: Path | None = None,
    network: str | None = None,
    temperature: float | None = None,
) -> dict:
    """Every run on every map of every group: the per-map rows and the per-group summary.
    The oracle bounds are kept in ``oracle_cache`` (:func:`pavrl.envs.oracle.oracle_record`).
    ``network`` and ``temperature`` (0: the argmax) override each run's ``train.eval_network``
    and ``train.eval_temperature``; the result's ``policy`` names the policies evaluated."""
    agents, policies = {}, {}
    for run_dir in run_dirs:
        path = run_dir / "checkpoints" / checkpoint
        agent = load_agent(path, network=network)
        agents[str(run_dir)] = agent
        train = agent.config.train
        policies[str(run_dir)] = (
            agent.network_name,
            train.eval_temperature if temperature is None else temperature,
        )
    rows = []
    bounds: dict = {}  # (map, task) -> steps: runs of one study share their task
    for group, specs in groups.items():
        for spec in specs:
            grid_map = map_from_spec(spec)
            for run, agent in agents.items():
                task = agent.config.env.task
                if (spec, task) not in bounds:
                    bounds[spec, task] = oracle_record(spec, task, oracle_cache)["steps"]
                tau = policies[run][1] or None
                report = evaluate_greedy(agent, grid_map, task, episodes, seed=seed, temperature=tau)
                rows.append(
                    {
                        "group": group,
                        "map": spec,
                        "run": run,
                        "success_rate": report["success_rate"],
                        "mean_steps_to_mission": report["mean_steps_to_mission"],
                        "oracle_steps": bounds[spec, task],
                    }
                )
    return {
        "policy": "; ".join(sorted({policy_name(*policy) for policy in policies.values()})),
        "rows": rows,
        "groups": {g: summarize([r for r in rows if r["group"] == g]) for g in groups},
    }


def summarize(rows: list[dict]) -> dict:
    """Success rate over runs x maps; steps to mission and their ratio to the oracle where
    the team succeeded (and the oracle was computed)."""
    success = [r["success_rate"] for r in rows]
    steps = [r["mean_steps_to_mission"] for r in rows if r["mean_steps_to_mission"] is not None]
    ratios = [
        r["mean_steps_to_mission"] / r["oracle_steps"]
        for r in rows
        if r["mean_steps_to_mission"] is not None and r["oracle_steps"]
    ]
    maps = sorted({r["map"] for r in rows})
    return {
        "maps": len(maps),
        "runs": len({r["run"] for r in rows}),
        "success_rate": float(np.mean(success)) if success else math.nan,
        "maps_solved_by_some_run": sum(
            any(r["success_rate"] > 0 for r in rows if r["map"] == m) for m in maps
        ),
        "mean_steps_to_mission": float(np.mean(steps)) if steps else None,
        "mean_ratio_to_oracle": float(np.mean(ratios)) if ratios else None,
        "oracle_computed_maps": len({r["map"] for r in rows if r["oracle_steps"] is not None}),
    }


def markdown(result: dict, episodes: int, checkpoint: str) -> str:
    lines = [
        f"Evaluation ({result['policy']}), {episodes} episodes per (run, map), checkpoint {checkpoint}.",
        "",
        "| maps | runs | success rate | maps solved (any run) | steps to mission | / oracle |",
        "|---|---|---|---|---|---|",
    ]
    for group, s in result["groups"].items():
        steps = "-" if s["mean_steps_to_mission"] is None else f"{s['mean_steps_to_mission']:.1f}"
        ratio = "-" if s["mean_ratio_to_oracle"] is None else f"{s['mean_ratio_to_oracle']:.2f}"
        lines.append(
            f"| {group} ({s['maps']}) | {s['runs']} | {s['success_rate']:.2f} | "
            f"{s['maps_solved_by_some_run']}/{s['maps']} | {steps} | {ratio} "
            f"({s['oracle_computed_maps']} maps with an oracle) |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument(
        "--group", action="append", required=True, help="NAME=SPEC[,SPEC...] (ranges allowed)"
    )
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--checkpoint", default="best.pt")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--network",
        choices=tuple(POLICY_NETWORKS),
        help="acting network (default: the one each run's checkpoint serves, its train.eval_network)",
    )
    parser.add_argument(
        "--temperature",
        type=float,
        help="softmax temperature, 0: argmax (default: each run's train.eval_temperature)",
    )
    args = parser.parse_args(argv)
    groups = {}
    try:
        for item in args.group:
            name, sep, specs = item.partition("=")
            if not sep or not name or not specs:
                raise ValueError(f"--group {item!r}: expected NAME=SPEC[,SPEC...]")
            groups[name] = expand_map_specs(specs.split(","))
            for spec in groups[name]:
                map_from_spec(spec)  # every map must load before any evaluation
        for run in args.runs:
            if not (run / "checkpoints" / args.checkpoint).is_file():
                raise CheckpointError(f"{run}: no checkpoints/{args.checkpoint}")
        if args.temperature is not None and not args.temperature >= 0:
            raise ValueError(f"--temperature must be >= 0 (0: the argmax), got {args.temperature}")
    except (OSError, ValueError, CheckpointError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    result = evaluate_groups(
        args.runs,
        groups,
        args.episodes,
        args.checkpoint,
        oracle_cache=args.out / "oracle_cache.json",
        network=args.network,
        temperature=args.temperature,
    )
    result["seconds"] = time.perf_counter() - started
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "generalization.json", json.dumps(result, indent=1) + "\n")
    table = markdown(result, args.episodes, args.checkpoint)
    atomic_write_text(args.out / "generalization.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
