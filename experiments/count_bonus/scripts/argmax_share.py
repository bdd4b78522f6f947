"""How far from the argmax a softmax policy at a small temperature acts, and where.

    python experiments/count_bonus/scripts/argmax_share.py CHECKPOINT \
        [--network target] [--temperature 0.01] [--episodes 64]

Runs the episodes of ``pavrl.training.evaluate.evaluate_greedy`` with the softmax at the
temperature and prints: the share of live agent-steps whose sampled action is the argmax
of the same values, the median gap between the best and the second-best action value
(reward units), and the success rate; then the same by the agent's path distance to the
target (cells): the median gap, and the share of agent-steps whose argmax is a move that
shortens that distance, against a uniformly drawn action's. Near ties (a gap well under
the temperature) are where the argmax can loop and the softmax steps off.
"""

import argparse
import json

import numpy as np
import torch

from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import map_from_spec
from pavrl.training.evaluate import StackedPolicy, load_agent

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("checkpoint")
parser.add_argument("--network", choices=("online", "target"))
parser.add_argument("--temperature", type=float, default=0.01)
parser.add_argument("--episodes", type=int, default=64)
args = parser.parse_args()
agent = load_agent(args.checkpoint, network=args.network)
config = agent.config
grid_map = map_from_spec(config.env.map)
distance = torch.as_tensor(grid_map.distance_to_target.astype(np.int64))
engine = BatchedLocalization(
    grid_map,
    num_envs=args.episodes,
    seed=config.train.seed,
    config=config.env.task,
    auto_reset=False,
)
generator = torch.Generator().manual_seed(config.train.seed + 1)
policy = StackedPolicy([agent.agent])
observation = engine.reset()["observation"]
live = torch.ones(args.episodes, dtype=torch.bool)
success = torch.zeros_like(live)
same, steps, gaps, distances, downhill, uniform = 0, 0, [], [], [], []
with torch.no_grad():
    while bool(live.any()):
        # The policy's preferences without successors: the bias off (these runs had none).
        preference = policy.preferences(observation, [0.0], None)  # [E, A, 5]
        probs = torch.softmax(preference / args.temperature, dim=-1)
        actions = torch.multinomial(probs.reshape(-1, 5), 1, generator=generator).view(probs.shape[:-1])
        top = preference.topk(2, dim=-1).values
        mask = live[:, None].expand_as(actions)
        same += int(((actions == preference.argmax(-1)) & mask).sum())
        steps += int(mask.sum())
        gaps.append((top[..., 0] - top[..., 1])[mask])
        here = engine.positions
        d_here = distance[here[..., 1], here[..., 0]]
        # Where the argmax would take each agent alone (the engine's own successor table).
        local = engine.successor_table[engine.cell] % engine.cells_per_map  # [E, A, 5]
        shortens = distance[local // engine.width, local % engine.width] < d_here[..., None]
        distances.append(d_here[mask])
        downhill.append(shortens.gather(-1, preference.argmax(-1, keepdim=True)).squeeze(-1)[mask])
        uniform.append(shortens.float().mean(-1)[mask])
        out = engine.step(actions)["next"]
        success |= out["done"] & out["terminated"] & live
        live &= ~out["done"]
        observation = out["observation"]
gap = torch.cat(gaps)
distances, downhill, uniform = torch.cat(distances), torch.cat(downhill), torch.cat(uniform)
bands = []
for low, high in ((0, 10), (10, 25), (25, 50), (50, 100), (100, 200), (200, 10**9)):
    band = (distances >= low) & (distances < high)
    if bool(band.any()):
        bands.append(
            {
                "distance_cells": f"{low}-{high}" if high < 10**9 else f">={low}",
                "agent_steps": int(band.sum()),
                "median_value_gap": float(gap[band].median()),
                "argmax_shortens_path": float(downhill[band].float().mean()),
                "uniform_action_shortens_path": float(uniform[band].mean()),
            }
        )
print(
    json.dumps(
        {
            "checkpoint": args.checkpoint,
            "network": args.network or config.train.eval_network,
            "temperature": args.temperature,
            "success_rate": float(success.float().mean()),
            "argmax_share": same / steps,
            "median_value_gap": float(gap.median()),
            "share_of_steps_with_gap_below_temperature": float((gap < args.temperature).float().mean()),
            "by_distance": bands,
        },
        indent=1,
    )
)
