"""Memory of the learner by map size: the tabular agent's tables against the deep agent's
networks and replay.

Usage: python bench/learner_memory.py [--sides 128 256 512 1024] [--config configs/big_128.yaml]
                                     [dotted.key=value ...]

Tabular: Q, model and V tables for 4 agents over every cell (pavrl.agents.tabular.table_bytes),
against agent.tabular.max_table_bytes (default 1 GiB; over it a run is refused before any
compute). Deep: the parameters of the online and target networks, and the replay buffer
at train.buffer_size team transitions, the size of one transition measured on a real one;
neither depends on the map.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.nstep import NStepWindow
from pavrl.agents.tabular import table_bytes
from pavrl.envs.engine import BatchedLocalization
from pavrl.training.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def transition_bytes(config) -> int:
    """Bytes of one stored n-step team transition (observation, next observation, ...)."""
    engine = BatchedLocalization("paper", num_envs=1, config=config.env.task)
    dqn = config.agent.dqn
    window = NStepWindow(1, dqn.gamma, config.agent.pavlovian.gamma)
    observation = engine.reset()["observation"]
    actions = engine.positions.new_zeros(1, engine.num_agents)
    nxt = engine.step(actions)["next"]
    transitions = window.push_outcome(observation, actions, nxt)
    return int(sum(t.numel() * t.element_size() for t in transitions.values(True, True)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", type=int, nargs="+", default=[128, 256, 512, 1024])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "big_128.yaml")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. env.task.observe_visits=true")
    args = parser.parse_args()
    config = load_config(args.config, args.overrides)
    limit = config.agent.tabular.max_table_bytes
    engine = BatchedLocalization("paper", num_envs=1, config=config.env.task)
    agent = PavlovianAgent.for_engine(engine, config.agent)
    parameters = sum(p.numel() * p.element_size() for p in agent.parameters()) + sum(
        b.numel() * b.element_size() for b in agent.buffers()
    )
    transition = transition_bytes(config)
    replay = transition * config.train.buffer_size
    print(
        f"deep: networks {parameters / 2**20:.2f} MiB (online + target), replay "
        f"{config.train.buffer_size} x {transition} B = {replay / 2**20:.1f} MiB, any map size"
    )
    for side in args.sides:
        size = table_bytes(4, side * side)
        verdict = "fits" if size <= limit else f"refused (over max_table_bytes = {limit / 2**20:,.0f} MiB)"
        print(f"tabular {side} x {side}: {size / 2**20:10,.1f} MiB  {verdict}")


if __name__ == "__main__":
    main()
