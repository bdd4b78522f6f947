"""The share of a lockstep shard's wall time spent in its checkpoint evaluations, batched over
its runs against evaluated one run at a time.

Usage: python bench/evaluation_share.py [--study experiments/claims/nonstationary_reliability.yaml]
                                        [--condition paper_full] [--slots 4] [--episodes 30]
                                        [--threads 1] [--modes batched one_at_a_time]

A shard of ``--slots`` runs (seeds 0 ..) of a study's condition (default: the nonstationary
study's condition (iv), whose schedule evaluates every 5 episodes, 4 episodes each) trains
``--episodes`` episodes per run, with the study's fixed schedules (exploration and the
fading prior as over its 600 episodes: the first episodes, whose policies fail and whose
evaluations run to ``max_steps``, the dearest). Each mode trains the same shard afresh:

* ``batched``: as the shard does, the runs' queued checkpoints evaluated in one rollout
  (:meth:`LockstepTrainer.flush_checkpoints`);
* ``one_at_a_time``: each checkpoint evaluated as soon as its run queues it, as before
  evaluations were batched (each run's own policies still in one rollout).

Printed per mode: the shard's wall time, the time in its evaluations and their share, and
how many evaluation rollouts there were.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import torch

from pavrl.study.config import load_study
from pavrl.training.config import with_fixed_schedules
from pavrl.training.lockstep import LockstepRun, LockstepTrainer

ROOT = Path(__file__).resolve().parents[1]


def train_shard(specs, folder: Path, mode: str) -> tuple[float, float, int]:
    """(wall seconds, seconds in evaluations, evaluation rollouts) of one shard of ``specs``."""
    runs = [LockstepRun(config, folder / name) for name, config in specs]
    shard = LockstepTrainer(runs, shard_dir=folder / "shard", checkpoint_seconds=1e9)
    spent = [0.0, 0]
    flush = shard.flush_checkpoints

    def timed_flush() -> None:
        if shard.pending:
            start = time.perf_counter()
            flush()
            spent[0] += time.perf_counter() - start
            spent[1] += 1

    def one_at_a_time() -> None:
        pending, shard.pending = shard.pending, []
        for entry in pending:  # each run's checkpoint in a rollout of its own
            shard.pending = [entry]
            timed_flush()

    shard.flush_checkpoints = timed_flush if mode == "batched" else one_at_a_time
    start = time.perf_counter()
    shard.train()
    return time.perf_counter() - start, spent[0], spent[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--study", type=Path, default=ROOT / "experiments/claims/nonstationary_reliability.yaml"
    )
    parser.add_argument("--condition", default="paper_full")
    parser.add_argument("--slots", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--modes", nargs="+", default=["batched", "one_at_a_time"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings, specs = load_study(args.study)
    chosen = []
    for spec in [s for s in specs if s.condition == args.condition][: args.slots]:
        fixed = with_fixed_schedules(spec.config)  # the study's schedules, over fewer episodes
        train = dataclasses.replace(fixed.train, episodes=args.episodes, progress_seconds=0)
        chosen.append((spec.name, dataclasses.replace(fixed, train=train)))
    config = chosen[0][1]
    train = config.train
    print(
        f"{args.study.name}, condition {args.condition}: {len(chosen)} runs in one shard, "
        f"{args.episodes} episodes each, evaluations every {train.checkpoint_every} episodes "
        f"({train.eval_episodes} episodes of at most {config.env.task.max_steps} steps), "
        f"torch threads {args.threads}"
    )
    for mode in args.modes:
        with tempfile.TemporaryDirectory() as folder:
            wall, evaluating, rollouts = train_shard(chosen, Path(folder), mode)
        print(
            f"{mode:>14}: wall {wall:7.1f} s, evaluations {evaluating:7.1f} s "
            f"({evaluating / wall:.0%} of the wall time) in {rollouts} rollouts"
        )


if __name__ == "__main__":
    main()
