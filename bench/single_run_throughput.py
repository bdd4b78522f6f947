"""One run's training rate on this code against a baseline tree's, in one invocation.

Usage: python bench/single_run_throughput.py --baseline-tree DIR [--steps 400] [--repeats 3]
           [--threads 1] [--conditions NAME=CONFIG[:BASELINE_CONFIG] ...] [--set KEY=VALUE ...]

``DIR`` is a checkout of the code to compare against (``git worktree add /tmp/pavrl_base
d5a0d33``: the single-run learner before pavrl's one learner). Each condition trains one
run of ``train.py``'s Trainer, seed 0, for ``--steps`` batched env steps (16 envs x 4 agents,
no greedy evaluations, replay rings of 2,000 transitions, updates from step 100 on) in a
fresh subprocess, on this tree and on the baseline's in turn, ``--repeats`` times each,
interleaved, so that both see the same machine. CONFIG is the run config here
(BASELINE_CONFIG the baseline tree's, relative to it; default the same path). A rate is
given twice: over the whole training (setup and the first steps included) and steady, over
the second half of the batched steps (every run learning). The ratio is this tree's median
over the baseline's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The conditions timed by default: (i) and (iv) on the paper's constant bias, and the
#: README's main command's config (configs/paper_full.yaml, the fading prior).
DEFAULT_CONDITIONS = [
    "i=configs/paper_instrumental.yaml",
    "iv=configs/paper_faithful/paper_full.yaml:configs/paper_full.yaml",
]

#: One run, timed inside its own process (``{tree}`` holds the code, ``{config}`` the run config).
CHILD = """
import json, sys, tempfile, time
sys.path.insert(0, {tree!r})
import torch
from pavrl.training.config import load_config
from pavrl.training.trainer import Trainer
with tempfile.TemporaryDirectory() as folder:
    config = load_config({config!r}, {overrides!r} + [f"train.runs_dir={{folder}}"])
    start = time.perf_counter()
    trainer = Trainer(config)
    times = []
    step = trainer.engine.step
    def timed(*args, **kwargs):
        out = step(*args, **kwargs)
        times.append(time.perf_counter())
        return out
    trainer.engine.step = timed
    trainer.train()
    half = len(times) // 2
    print(json.dumps({{
        "whole": len(times) / (time.perf_counter() - start),
        "steady": (len(times) - half) / (times[-1] - times[half - 1]),
    }}))
"""


def overrides(steps: int, threads: int, extra: list[str]) -> list[str]:
    return [
        "train.seed=0",
        "train.name=bench",
        "train.eval_episodes=0",
        "train.episodes=1000000",
        "train.checkpoint_every=1000000",
        "train.progress_seconds=0",
        "train.learning_starts=100",
        "train.buffer_size=2000",
        "agent.dyna.buffer_size=2000",
        f"train.max_env_steps={steps}",
        f"train.threads={threads}",
        *extra,
    ]


def one_run(tree: Path, config: Path, options: list[str]) -> dict:
    """Batched env steps per second of one run (whole and steady) with the code of ``tree``."""
    code = CHILD.format(tree=str(tree), config=str(config), overrides=options)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tree)
    if result.returncode:
        raise SystemExit(f"{tree}: the run failed:\n{result.stderr.strip()}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-tree", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--conditions", nargs="+", default=DEFAULT_CONDITIONS)
    parser.add_argument("--set", nargs="+", default=["agent.network.encoder=mlp"], metavar="KEY=VALUE")
    args = parser.parse_args()
    base = args.baseline_tree.resolve()
    options = overrides(args.steps, args.threads, args.set)
    print(
        f"{args.steps} batched steps a run, {args.threads} thread(s), overrides {args.set}; baseline {base}"
    )
    for condition in args.conditions:
        name, paths = condition.split("=", 1)
        mine, _, theirs = paths.partition(":")
        rates: dict[str, list[dict]] = {"this": [], "baseline": []}
        for _ in range(args.repeats):
            rates["this"].append(one_run(ROOT, ROOT / mine, options))
            rates["baseline"].append(one_run(base, base / (theirs or mine), options))
        medians = {
            side: {kind: statistics.median(r[kind] for r in runs) for kind in ("whole", "steady")}
            for side, runs in rates.items()
        }
        for kind in ("whole", "steady"):
            this, baseline = medians["this"][kind], medians["baseline"][kind]
            print(
                f"({name}) {kind:6s}: this {this:6.1f} steps/s, baseline {baseline:6.1f} steps/s, "
                f"ratio {this / baseline:.2f}  (runs: this {[round(r[kind], 1) for r in rates['this']]}, "
                f"baseline {[round(r[kind], 1) for r in rates['baseline']]})"
            )


if __name__ == "__main__":
    main()
