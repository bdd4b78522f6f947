"""Where a run trained alone and the same run in a lockstep batch part, to rounding.

Usage: python bench/lockstep_divergence.py [--episodes 8] [--max-steps 400] [--slots 2]
                                           [dotted.key=value ...]

Trains configs/smoke.yaml (seed 1, 1 torch thread) alone and in slot 1 of a batch of
``--slots`` runs, and prints both runs' team return and loss per episode and the first
episode whose return differs: batched kernels round differently in the last bits, training
amplifies that, and once one softmax draw comes out differently the runs follow different
trajectories (tests/test_lockstep.py checks agreement over short runs).
"""

from __future__ import annotations

import argparse
import csv
import math
import tempfile
from pathlib import Path

import torch

from pavrl.training.config import load_config
from pavrl.training.lockstep import LockstepRun, LockstepTrainer

ROOT = Path(__file__).resolve().parents[1]


def lockstep_run(folder: Path, seed: int, overrides: list[str]) -> LockstepRun:
    config = load_config(ROOT / "configs" / "smoke.yaml", [f"train.seed={seed}", *overrides])
    return LockstepRun(config, folder / f"seed{seed}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--max-steps", type=int, default=400, help="env.task.max_steps")
    parser.add_argument("--slots", type=int, default=2, help="batch size of the lockstep shard")
    parser.add_argument("overrides", nargs="*", help="more config overrides")
    args = parser.parse_args()
    torch.set_num_threads(1)
    overrides = [
        f"train.episodes={args.episodes}",
        f"env.task.max_steps={args.max_steps}",
        "train.eval_episodes=0",
        *args.overrides,
    ]
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        LockstepTrainer([lockstep_run(root / "alone", 1, overrides)]).train()
        batch = [lockstep_run(root / "batch", seed, overrides) for seed in range(args.slots)]
        LockstepTrainer(batch, slots=args.slots).train()
        curves = []
        for tag in ("alone", "batch"):
            with (root / tag / "seed1" / "metrics.csv").open() as handle:
                curves.append(list(csv.DictReader(handle)))
    parted = None
    print("episode  return alone  return in batch  loss alone  loss in batch")
    for alone, batched in zip(*curves, strict=True):
        returns = float(alone["team_return"]), float(batched["team_return"])
        losses = alone["loss_instrumental"] or "-", batched["loss_instrumental"] or "-"
        print(
            f"{alone['episode']:>7}  {returns[0]:12.4f}  {returns[1]:15.4f}  {losses[0]:>10}  {losses[1]:>13}"
        )
        # A different trajectory changes the return; rounding alone moves it by far less.
        if parted is None and not math.isclose(*returns, rel_tol=1e-6):
            parted = alone["episode"]
    print(f"first episode whose return differs: {parted or 'none'}")


if __name__ == "__main__":
    main()
