"""Scripted team policies: baselines, Gymnasium teammates and the README demo.

They act on the engine's true positions (not on observations), batched over envs.
"""

from __future__ import annotations

import numpy as np
import torch

from pavrl.envs.geometry import ACTION_DELTAS, HOVER, NUM_ACTIONS, distance_field
from pavrl.envs.maps import GridMap


def line_of_sight_goals(grid_map: GridMap, max_radius: int = 3) -> list[tuple[int, int]]:
    """One distinct goal cell per agent, in line of sight of the target and close to it.

    Candidates are reachable free LOS cells within Chebyshev distance ``max_radius`` of
    the target (widened until there are enough), never the target itself nor a 4-neighbour
    of an earlier goal. Agents pick greedily, the one with the shortest path first, each
    the candidate nearest to it by path length, so paths rarely cross.
    """
    tx, ty = grid_map.target
    ys, xs = np.mgrid[0 : grid_map.height, 0 : grid_map.width]
    reach = grid_map.distance_to_target >= 0
    from_start = [distance_field(grid_map.free, [s]) for s in grid_map.starts]
    radius = max_radius
    while True:
        near = np.maximum(np.abs(xs - tx), np.abs(ys - ty)) <= radius
        mask = near & reach & grid_map.los
        mask[ty, tx] = False
        if mask.sum() >= 3 * grid_map.num_agents or radius > max(grid_map.width, grid_map.height):
            break
        radius += 1
    cy, cx = np.nonzero(mask)
    taken = np.zeros(cx.size, dtype=bool)
    goals: list[tuple[int, int] | None] = [None] * grid_map.num_agents
    order = sorted(
        range(grid_map.num_agents),
        key=lambda k: grid_map.distance_to_target[grid_map.starts[k][1], grid_map.starts[k][0]],
    )
    for k in order:
        cost = np.where(taken, np.iinfo(np.int32).max, from_start[k][cy, cx])
        best = int(np.argmin(cost))
        goals[k] = (int(cx[best]), int(cy[best]))
        taken |= (np.abs(cx - cx[best]) + np.abs(cy - cy[best])) <= 1
    return [g for g in goals if g is not None]


class ShortestPathPolicy:
    """Each agent walks a shortest path to its own goal cell, then hovers.

    Goals default to :func:`line_of_sight_goals`. Agents ignore each other; the engine's
    collision rules settle conflicts (the blocked agent waits a step).
    """

    def __init__(
        self,
        grid_map: GridMap,
        goals: list[tuple[int, int]] | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        self.map = grid_map
        self.goals = goals or line_of_sight_goals(grid_map)
        fields = np.stack([distance_field(grid_map.free, [g]).ravel() for g in self.goals])
        big = np.iinfo(np.int32).max // 2
        fields = np.where(fields < 0, big, fields)
        # Per agent and cell, the action whose successor (blocked: stay) is nearest the
        # goal; the first such action in action order, so moving wins ties with hovering.
        h, w = grid_map.height, grid_map.width
        ys, xs = np.divmod(np.arange(h * w), w)
        best_distance = np.full(fields.shape, big + 1)
        best = np.zeros(fields.shape, dtype=np.int64)
        for a, (dx, dy) in enumerate(ACTION_DELTAS):
            nx, ny = xs + dx, ys + dy
            ok = (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
            nxt = np.where(ok, ny.clip(0, h - 1) * w + nx.clip(0, w - 1), np.arange(h * w))
            nxt = np.where(grid_map.obstacles.ravel()[nxt], np.arange(h * w), nxt)
            distance = fields[:, nxt]
            better = distance < best_distance
            best = np.where(better, a, best)
            best_distance = np.where(better, distance, best_distance)
        best[fields == 0] = HOVER
        self._best_action = torch.from_numpy(best).to(device)  # [A, H*W]
        self._agent_index = torch.arange(len(self.goals), device=device)

    def __call__(self, cell: torch.Tensor) -> torch.Tensor:
        """Actions [E, A] for agents standing at linear cells ``cell`` [E, A] (y*W + x)."""
        return self._best_action[self._agent_index, cell.to(self._best_action.device)]


class HoverPolicy:
    """Every agent hovers."""

    def __call__(self, cell: torch.Tensor) -> torch.Tensor:
        return torch.full_like(cell, HOVER)


class RandomPolicy:
    """Uniform random actions from its own generator."""

    def __init__(self, seed: int = 0) -> None:
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, cell: torch.Tensor) -> torch.Tensor:
        return torch.randint(0, NUM_ACTIONS, cell.shape, generator=self.generator).to(cell.device)
