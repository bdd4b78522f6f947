"""Projected wall-clock of the paper-scale study (60 seeds x 4 conditions x 2400 episodes).

Usage: python bench/paper_scale_projection.py [--study results/paper_study] [--seeds 60]
           [--episodes 2400] [--workers 1 2 8 32 128] [--lockstep-speedup 1.0]

From a study that was measured on this machine (default: the 5-seed, 300-episode paper
study of RESULTS.md): each run's measured seconds per env step (its whole wall-clock,
greedy evaluations included, over its env steps) and its env steps per episode over its
last 50 training episodes, which the projection assumes for the episodes past the measured
ones. The four deep conditions (the tabular baseline is left out, as in the paper) at
``--seeds`` seeds each cost the sum of their runs' projected seconds; on N workers of this
machine's speed, each training one job at a time, the wall-clock is at least the total / N
and at least the longest job. ``--lockstep-speedup``: the run-steps/s ratio of lockstep
training to one run at a time (bench/lockstep_throughput.py), applied to the conditions
lockstep trains (no transition model).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

DEEP_CONDITIONS = ("paper_instrumental", "paper_pavlovian", "paper_dyna", "paper_full")
LOCKSTEP_CONDITIONS = ("paper_instrumental", "paper_pavlovian")


def run_projection(study: Path, condition: str, seed: int, episodes: int) -> tuple[float, float]:
    """(seconds measured, seconds projected to ``episodes``) of one measured run."""
    rows = {(r["condition"], r["seed"]): r for r in csv.DictReader((study / "runs.csv").open())}
    row = rows[(condition, str(seed))]
    seconds, env_steps, measured = float(row["wall_clock_s"]), float(row["env_steps"]), int(row["episodes"])
    metrics = list(csv.DictReader((study / "runs" / f"{condition}_seed{seed}" / "metrics.csv").open()))
    tail = metrics[-50:]
    steps_per_episode = (float(tail[-1]["env_steps"]) - float(tail[0]["env_steps"])) / max(1, len(tail) - 1)
    projected_steps = env_steps + max(0, episodes - measured) * steps_per_episode
    return seconds, seconds / env_steps * projected_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=Path("results/paper_study"))
    parser.add_argument("--seeds", type=int, default=60)
    parser.add_argument("--episodes", type=int, default=2400)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 8, 32, 128])
    parser.add_argument("--lockstep-speedup", type=float, default=1.0)
    args = parser.parse_args()
    rows = list(csv.DictReader((args.study / "runs.csv").open()))
    total, longest = 0.0, 0.0
    print(f"measured study: {args.study}; projected to {args.seeds} seeds x {args.episodes} episodes")
    for condition in DEEP_CONDITIONS:
        seeds = [int(r["seed"]) for r in rows if r["condition"] == condition]
        runs = [run_projection(args.study, condition, s, args.episodes) for s in seeds]
        projected = np.array([p for _, p in runs])
        if condition in LOCKSTEP_CONDITIONS:
            projected = projected / args.lockstep_speedup
        per_run = float(projected.mean())
        longest = max(longest, float(projected.max()))
        total += per_run * args.seeds
        print(
            f"  {condition:20s} measured {np.mean([m for m, _ in runs]):7.0f} s/run -> "
            f"projected {per_run:8.0f} s/run, x {args.seeds} seeds = {per_run * args.seeds / 3600:6.1f} h"
        )
    print(f"total: {total / 3600:.1f} CPU-hours of this machine's 1-thread runs")
    for workers in args.workers:
        wall = max(total / workers, longest)
        jobs = math.ceil(4 * args.seeds / workers)
        print(f"  on {workers:4d} workers: >= {wall / 3600:7.2f} h ({jobs} runs each)")


if __name__ == "__main__":
    main()
