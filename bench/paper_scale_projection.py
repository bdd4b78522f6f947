"""Projected wall-clock of the paper-scale study (60 seeds x 4 conditions x 2400 episodes),
every condition in lockstep, from rates measured in the same invocation.

Usage: python bench/paper_scale_projection.py [--study experiments/paper_study/paper_study]
           [--seeds 60] [--episodes 2400] [--slots 16] [--steps 300] [--buffer 2000]
           [--threads 1] [--workers 1 2 8]

Two measured things, nothing entered by hand:

* how many env steps a run takes: from a study measured earlier (default: the 5-seed,
  300-episode paper study, its committed runs.csv and curves.csv), each condition's env
  steps of its measured episodes plus, for the episodes past them, its mean episode length
  over its last 50 measured episodes;
* how fast lockstep trains them: for each condition, a shard of ``--slots`` runs of its
  config trained here for ``--steps`` batched env steps (updates from step 100, greedy
  evaluations off, replay of ``--buffer`` transitions), timed: seconds per run-step (one
  batched env step of one run, env.num_envs env steps). The model-based parts enter at
  step 100 (agent.dyna.warmup_steps, agent.arbitration.warmup_steps, no Dyna accuracy
  gate), so the rate is that of their steady state, not of the cheaper warm-up.

A condition's 60 runs are shards of ``--slots`` runs (the study runner's lockstep_slots);
each shard is one job, of (its runs x their run-steps x the seconds per run-step). The
wall-clock on N workers of this machine's speed (one job each at a time, 1 torch thread) is
the longest-job-first schedule's makespan of those jobs.
"""

from __future__ import annotations

import argparse
import csv
import heapq
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lockstep_throughput import OVERRIDES, in_lockstep  # noqa: E402

from pavrl.training.config import load_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEEP_CONDITIONS = ("paper_instrumental", "paper_pavlovian", "paper_dyna", "paper_full")
#: The model-based parts from step 100 on, in every condition that has them.
STEADY_STATE = [
    "agent.dyna.warmup_steps=100",
    "agent.dyna.min_accuracy=0.0",
    "agent.arbitration.warmup_steps=100",
]


def projected_env_steps(study: Path, condition: str, episodes: int) -> float:
    """Mean env steps of a run of ``condition`` projected to ``episodes`` episodes."""
    runs = [r for r in csv.DictReader((study / "runs.csv").open()) if r["condition"] == condition]
    curve = [r for r in csv.DictReader((study / "curves.csv").open()) if r["condition"] == condition]
    measured = int(runs[0]["episodes"])
    tail = float(np.mean([float(r["mean_steps"]) for r in curve[-50:]]))
    env_steps = float(np.mean([float(r["env_steps"]) for r in runs]))
    return env_steps + max(0, episodes - measured) * tail


def makespan(jobs: list[float], workers: int) -> float:
    """Longest-job-first schedule of ``jobs`` (seconds) on ``workers``: its wall-clock."""
    loads = [0.0] * workers
    for job in sorted(jobs, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + job)
    return max(loads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=ROOT / "experiments" / "paper_study" / "paper_study")
    parser.add_argument("--seeds", type=int, default=60)
    parser.add_argument("--episodes", type=int, default=2400)
    parser.add_argument("--slots", type=int, default=16, help="runs per lockstep shard (K)")
    parser.add_argument("--steps", type=int, default=300, help="batched env steps of the timed shards")
    parser.add_argument("--buffer", type=int, default=2000, help="replay capacity per run")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the study's runs use 1)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 8])
    args = parser.parse_args()
    for name in ("runs.csv", "curves.csv"):
        if not (args.study / name).is_file():
            parser.error(f"--study {args.study}: no {name} there")
    for key in ("seeds", "episodes", "slots", "steps", "threads"):
        if getattr(args, key) < 1:
            parser.error(f"--{key} {getattr(args, key)}: must be at least 1")
    torch.set_num_threads(args.threads)
    OVERRIDES[:] = STEADY_STATE
    print(
        f"measured study: {args.study}; projected to {args.seeds} seeds x {args.episodes} episodes; "
        f"lockstep shards of {args.slots} timed for {args.steps} steps, {args.threads} torch thread(s)"
    )
    jobs, total = [], 0.0
    for condition in DEEP_CONDITIONS:
        path = ROOT / "configs" / f"{condition}.yaml"
        num_envs = load_config(path).env.num_envs
        rate = in_lockstep(path, args.slots, args.steps, args.buffer, "cpu", "auto")  # run-steps/s
        run_steps = projected_env_steps(args.study, condition, args.episodes) / num_envs
        per_run = run_steps / rate
        full, rest = divmod(args.seeds, args.slots)
        jobs += [per_run * args.slots] * full + ([per_run * rest] if rest else [])
        total += per_run * args.seeds
        print(
            f"  {condition:20s} {rate:7.1f} run-steps/s in lockstep x {run_steps:8.0f} run-steps "
            f"= {per_run:7.0f} s/run, x {args.seeds} seeds = {per_run * args.seeds / 3600:6.1f} h"
        )
    print(f"total: {total / 3600:.1f} CPU-hours of this machine's {args.threads}-thread lockstep shards")
    for workers in args.workers:
        each = math.ceil(len(jobs) / workers)
        print(f"  on {workers:4d} workers: {makespan(jobs, workers) / 3600:7.2f} h (<= {each} shards each)")


if __name__ == "__main__":
    main()
