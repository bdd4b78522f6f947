"""Training throughput per condition: env steps/s of collection, gradient updates/s, the whole loop.

Usage: python bench/train_throughput.py [--conditions ...] [--steps 150]

Each condition's config (paper map, 16 envs x 4 agents) runs the real training loop
(``Trainer.train``) for a fixed number of batched env steps, twice: with no gradient
updates (collection alone: acting, with the Pavlovian successor evaluation where w_P > 0
and the Q_MB lookahead where arbitration is on, stepping, n-step transitions, cue
learning, SPE, Dyna planning) and as configured. Planning and arbitration warm-ups are set
to 0 so that the model-based parts run throughout. Gradient updates/s are timed apart on
replayed batches.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from pavrl.training.config import load_config
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]


def loop_rate(condition: str, steps: int, runs_dir: str, overrides: list[str]) -> tuple[float, Trainer]:
    base = [
        f"train.runs_dir={runs_dir}",
        f"train.name={condition}",
        "train.progress_seconds=0",
        "train.eval_episodes=0",
        "env.task.max_steps=100000",
        "train.episodes=1000000",
        "train.checkpoint_every=1000000",
        "train.learning_starts=20",
        f"train.max_env_steps={steps}",
        "agent.dyna.warmup_steps=0",
        "agent.dyna.min_accuracy=0.0",
        "agent.arbitration.warmup_steps=0",
    ]
    config = load_config(ROOT / "configs" / f"{condition}.yaml", base + overrides)
    trainer = Trainer(config)
    start = time.perf_counter()
    trainer.train()
    return steps * config.env.num_envs / (time.perf_counter() - start), trainer


def update_rate(trainer: Trainer, count: int) -> float:
    cue_values = trainer.cues.values()
    imagined = trainer.planner.buffer if trainer.planner is not None else None

    def one() -> None:
        extra = imagined.sample(trainer.imagined_batch) if imagined is not None and len(imagined) else None
        trainer.agent.update(trainer.replay.sample(), cue_values, extra)

    for _ in range(3):
        one()
    start = time.perf_counter()
    for _ in range(count):
        one()
    return count / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--conditions",
        nargs="+",
        default=["paper_instrumental", "paper_pavlovian", "paper_dyna", "paper_full"],
    )
    parser.add_argument("--steps", type=int, default=150, help="batched env steps per measurement")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; 16 envs x 4 agents, paper map")
    rows = []
    with tempfile.TemporaryDirectory() as runs_dir:
        for condition in args.conditions:
            collection, _ = loop_rate(condition, args.steps, runs_dir, ["train.updates_per_step=0"])
            training, trainer = loop_rate(condition, args.steps, f"{runs_dir}/t", [])
            rows.append(
                (
                    condition,
                    collection,
                    update_rate(trainer, 40),
                    training,
                    trainer.config.train.updates_per_step,
                )
            )
    base = rows[0][3]
    for condition, collection, updates, training, per_step in rows:
        print(
            f"{condition:<20} collection {collection:>7,.0f} env-steps/s   updates {updates:>5.1f}/s   "
            f"training loop {training:>6,.0f} env-steps/s ({per_step} updates/step; "
            f"{base / training:.2f}x the time of {rows[0][0]} per real step)"
        )


if __name__ == "__main__":
    main()
