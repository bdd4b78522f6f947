"""Training throughput: env steps/s of collection, gradient updates/s, and the whole loop.

Usage: python bench/train_throughput.py [--conditions paper_instrumental paper_pavlovian] [--steps 200]

For each condition's config (paper map, 16 envs x 4 agents): the collection loop alone
(act with the softmax policy, including the Pavlovian successor evaluation where w_P > 0,
step the engine, build n-step transitions, learn cues), the gradient update alone (batch
of 64 team transitions = 256 agent transitions, Double DQN + Pavlovian TD, target update),
and the training loop as configured (updates_per_step updates per batched env step).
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


def measure(condition: str, steps: int, runs_dir: str) -> dict:
    base = [f"train.runs_dir={runs_dir}", "train.progress_seconds=0", "train.eval_episodes=0",
            "env.task.max_steps=100000", "train.checkpoint_every=1000000"]
    config = load_config(ROOT / "configs" / f"{condition}.yaml", base + [f"train.name={condition}"])
    trainer = Trainer(config)
    trainer.observation = trainer.engine.reset()["observation"]
    num_envs = config.env.num_envs

    def collect(n: int) -> float:
        use_bias = config.agent.pavlovian.weight > 0
        start = time.perf_counter()
        for _ in range(n):
            successors = trainer.engine.successor_observations() if use_bias else None
            actions = trainer.agent.act(trainer.observation, successors, 0.5, trainer.generator)
            out = trainer.engine.step(actions)
            nxt = out["next"]
            transitions = trainer.window.push(trainer.observation, actions, nxt["reward", "instrumental"],
                                              nxt["observation"], nxt["terminated"], nxt["done"])
            if transitions is not None:
                trainer.replay.extend(transitions)
            trainer.cues.observe(nxt["observation", "vector"][..., 5:8], nxt["reward", "instrumental"],
                                 nxt["done"])
            trainer.observation = out["observation"]
        return time.perf_counter() - start

    collect(20)  # warm-up, and replay content for the updates
    collect_time = collect(steps)
    cue_values = trainer.cues.values()
    for _ in range(5):
        trainer.agent.update(trainer.replay.sample(), cue_values)
    start = time.perf_counter()
    for _ in range(steps // 2):
        trainer.agent.update(trainer.replay.sample(), cue_values)
    update_time = time.perf_counter() - start
    per_step = config.train.updates_per_step
    loop_step = collect_time / steps + per_step * update_time / (steps // 2)
    return {
        "condition": condition,
        "env_steps_per_s": steps * num_envs / collect_time,
        "updates_per_s": (steps // 2) / update_time,
        "agent_transitions_per_update": config.train.batch_size * trainer.engine.num_agents,
        "training_env_steps_per_s": num_envs / loop_step,
        "updates_per_step": per_step,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--conditions", nargs="+", default=["paper_instrumental", "paper_pavlovian"])
    parser.add_argument("--steps", type=int, default=200, help="timed batched env steps per condition")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    with tempfile.TemporaryDirectory() as runs_dir:
        results = [measure(c, args.steps, runs_dir) for c in args.conditions]
    base = results[0]
    for r in results:
        print(f"{r['condition']:<24} collection {r['env_steps_per_s']:>8,.0f} env-steps/s   "
              f"updates {r['updates_per_s']:>6,.1f}/s ({r['agent_transitions_per_update']} agent transitions)   "
              f"training loop {r['training_env_steps_per_s']:>7,.0f} env-steps/s at {r['updates_per_step']} "
              f"updates/step   ({r['training_env_steps_per_s'] / base['training_env_steps_per_s']:.2f}x "
              f"{base['condition']})")


if __name__ == "__main__":
    main()
