"""A lockstep shard with its vmapped loss compiled (torch.compile) against the same shard eager.

Usage: python bench/compiled_update.py [--slots 16 64] [--steps 700]
                                      [--config configs/paper_instrumental.yaml]

Issue 46's item 5: can fusing the stacked update take lockstep past its measured bound?
Each shard of ``--slots`` runs (seeds 0 .. K - 1 of ``--config``, the MLP encoder, 1 torch
thread, bench/lockstep_throughput.py's settings: replay rings of 2,000 transitions, updates
from step 100 on, no evaluations) trains ``--steps`` batched env steps twice in this
process: eager, and with the vmapped function of every gradient update's losses (the
forward; autograd's backward through it) compiled by torch.compile (inductor, static shapes)
the first time it runs. The steady rate is over the second half of the steps, after the
compilation; the whole rate includes it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch
from torch.func import vmap

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lockstep_throughput as lt  # noqa: E402

from pavrl.agents.stacked import StackedAgents  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def compiled_losses(original):
    """StackedAgents._over_runs with its ``_losses`` vmapped and compiled (one per argument layout)."""
    cache: dict = {}

    def over_runs(self, function, *args):
        if self.single_run or function.__name__ != "_losses":
            return original(self, function, *args)
        key = tuple(arg is None for arg in args)
        if key not in cache:
            dims = tuple(None if arg is None else 0 for arg in args)
            cache[key] = torch.compile(vmap(function, in_dims=dims), dynamic=False)
        return cache[key](*args)

    return over_runs


def shard_rate(config: Path, slots: int, steps: int) -> tuple[float, float]:
    """Run-steps/s of one shard: whole and steady."""
    with tempfile.TemporaryDirectory() as folder:
        trainer = lt.lockstep_shard(config, slots, Path(folder), steps, 2000)
        clock = lt.StepClock(trainer, "cpu")
        start = time.perf_counter()
        trainer.train()
        counted, seconds = clock.second_half()
        return slots * steps / (time.perf_counter() - start), slots * counted / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slots", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--steps", type=int, default=700)
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "paper_instrumental.yaml")
    args = parser.parse_args()
    torch.set_num_threads(1)
    lt.OVERRIDES[:] = ["agent.network.encoder=mlp"]
    original = StackedAgents._over_runs
    for slots in args.slots:
        StackedAgents._over_runs = original
        eager = shard_rate(args.config, slots, args.steps)
        StackedAgents._over_runs = compiled_losses(original)
        compiled = shard_rate(args.config, slots, args.steps)
        StackedAgents._over_runs = original
        print(
            f"K = {slots}: eager whole {eager[0]:.0f}, steady {eager[1]:.0f} run-steps/s; compiled whole "
            f"{compiled[0]:.0f}, steady {compiled[1]:.0f} ({compiled[1] / eager[1]:.2f}x steady)"
        )


if __name__ == "__main__":
    main()
