"""Training throughput per condition: env steps/s of collection, gradient updates/s, the whole loop.

Usage: python bench/train_throughput.py [--conditions ...] [--steps 150] [--threads 1 2]

Each condition's config (paper map, 16 envs x 4 agents) runs the real training loop
(``Trainer.train``) for a fixed number of batched env steps, twice: with no gradient
updates (collection alone: acting, with the Pavlovian successor evaluation where w_P > 0
and the Q_MB lookahead where arbitration is on, stepping, n-step transitions, cue
learning, SPE, Dyna planning) and as configured. Planning and arbitration warm-ups are set
to 0 so that the model-based parts run throughout. Gradient updates/s are timed apart on
replayed batches. With ``--threads``, every condition is measured at each torch intra-op
thread count in turn, in the same process (the batches are small: a second thread need
not make a run faster).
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
    """Gradient updates per second of the run's learner (the stacked learner with one slot),
    on batches drawn from its own replay."""
    learner = trainer.learner
    every = torch.ones(1, dtype=torch.bool)

    def one() -> None:
        learner._update(every, None)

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
    parser.add_argument(
        "--threads", type=int, nargs="+", default=[0], help="intra-op thread counts (0: torch's default)"
    )
    args = parser.parse_args()
    default_threads = torch.get_num_threads()
    print(f"torch {torch.__version__}, default {default_threads} threads; 16 envs x 4 agents, paper map")
    rows = []
    with tempfile.TemporaryDirectory() as runs_dir:
        for trial, threads in enumerate(args.threads):
            torch.set_num_threads(threads or default_threads)
            for condition in args.conditions:
                # The trainer sets its own thread count: give it the one measured.
                options = [f"train.threads={torch.get_num_threads()}"]
                where = f"{runs_dir}/{trial}"
                no_updates = [*options, "train.updates_per_step=0"]
                collection, _ = loop_rate(condition, args.steps, where, no_updates)
                training, trainer = loop_rate(condition, args.steps, f"{where}/t", options)
                rows.append(
                    (
                        trial,
                        torch.get_num_threads(),
                        condition,
                        collection,
                        update_rate(trainer, 40),
                        training,
                        trainer.config.train.updates_per_step,
                    )
                )
    # Ratios: against the first condition of the same trial, and the same condition's first trial.
    loop = {(trial, condition): training for trial, _, condition, _, _, training, _ in rows}
    first_condition, first_threads = args.conditions[0], rows[0][1]
    for trial, threads, condition, collection, updates, training, per_step in rows:
        print(
            f"{threads} threads  {condition:<20} collection {collection:>7,.0f} env-steps/s   "
            f"updates {updates:>5.1f}/s   training loop {training:>6,.0f} env-steps/s ({per_step} "
            f"updates/step; {loop[trial, first_condition] / training:.2f}x the time of {first_condition} "
            f"per real step; {training / loop[0, condition]:.2f}x the speed at {first_threads} threads)"
        )


if __name__ == "__main__":
    main()
