"""Count-based exploration: a bonus beta / sqrt(N) for arriving in rarely visited cells.

A network generalizes the values of visited states to unvisited ones: under a step cost
every cell it has not seen looks as bad as those it has, so a softmax policy wanders
instead of searching (on 64 x 64 maps the deep agent rarely finds the target at all). The
tabular agent does not have this problem: an untried action keeps its initial value 0
while tried ones fall below it, which is optimism by construction. The count bonus gives
the deep agent the same pull towards the unknown (Strehl & Littman 2008, "An analysis of
model-based Interval Estimation"; Bellemare et al. 2016, "Unifying count-based
exploration and intrinsic motivation"): each agent's reward in replay gains
beta / sqrt(N(c)), N(c) the visits of the cell c it arrived in, counted over the whole run.

Counts are kept per run (lockstep trains several), per training map and per cell, and are
shared by every agent of every env of the run: the team searches as one.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict


class VisitCounts:
    """Visits of every cell of every map, one table per run, and the bonus they give.

    Args:
        runs: independent runs; env e belongs to run e // envs_per_run.
        num_maps, width, height: the engine's maps (sizes padded to the largest, cells).
        envs_per_run: envs of each run.
        bonus: beta, the bonus of a cell's first visit (reward units per agent-step).
        device: where the tables live.
        decay: the bonus is beta * decay**e after e finished episodes of the run (1: constant).
    """

    def __init__(
        self,
        runs: int,
        num_maps: int,
        width: int,
        height: int,
        envs_per_run: int,
        bonus: float,
        device: torch.device,
        decay: float = 1.0,
    ) -> None:
        self.runs = runs
        self.width, self.height = width, height
        self.cells_per_run = num_maps * width * height
        self.bonus = bonus
        self.decay = decay
        self.counts = torch.zeros(runs * self.cells_per_run, device=device)
        self._env_run = torch.arange(runs * envs_per_run, device=device) // envs_per_run
        self._run_offset = self._env_run * self.cells_per_run

    def observe(
        self, info: TensorDict, episodes: int | torch.Tensor = 0, counted: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Count the cells the agents arrived in and return their bonus [E, A].

        Args:
            info: the step's ``("next", "info")`` of the engine: ``position`` [E, A, 2]
                (x, y, cells) and ``map_index`` [E], both where the step ended (before any
                automatic reset).
            episodes: finished episodes of each run (an int, or a tensor [runs]), for the decay.
            counted: bool [E], the envs whose arrivals count (default: all; lockstep's idle
                slots step on without a run).
        """
        position = info["position"]
        local = position[..., 1] * self.width + position[..., 0]  # [E, A]
        map_offset = info["map_index"] * (self.width * self.height)
        flat = (self._run_offset + map_offset)[:, None] + local
        visits = torch.ones_like(flat, dtype=self.counts.dtype)
        if counted is not None:
            visits = visits * counted[:, None]
        self.counts.index_put_((flat.view(-1),), visits.view(-1), accumulate=True)
        # An uncounted env's cell may still be unvisited: its bonus is never used.
        bonus = self.counts[flat].clamp(min=1.0).rsqrt()
        if self.decay == 1.0:
            return self.bonus * bonus
        episodes = torch.as_tensor(episodes, device=bonus.device, dtype=torch.float64)
        scale = (self.bonus * self.decay**episodes).float().expand(self.runs)
        return scale[self._env_run, None] * bonus

    def restart(self, run: int) -> None:
        """Forget run ``run``'s visits (a new run starts in its slot)."""
        start = run * self.cells_per_run
        self.counts[start : start + self.cells_per_run] = 0.0

    def table(self, run: int = 0) -> torch.Tensor:
        """Run ``run``'s counts [maps, height, width] (row y, column x)."""
        start = run * self.cells_per_run
        return self.counts[start : start + self.cells_per_run].view(-1, self.height, self.width)

    def state_dict(self) -> dict:
        return {"counts": self.counts}

    def load_state_dict(self, state: dict) -> None:
        counts = state["counts"]
        if counts.shape != self.counts.shape:
            raise ValueError(
                f"visit counts of shape {tuple(counts.shape)} do not fit this run's maps "
                f"({tuple(self.counts.shape)} expected)"
            )
        self.counts.copy_(counts)


def make_visit_counts(config, engine, runs: int = 1) -> VisitCounts | None:
    """The run's visit counts when ``agent.exploration.count_bonus`` > 0, else None."""
    exploration = config.agent.exploration
    if exploration.count_bonus <= 0:
        return None
    return VisitCounts(
        runs,
        len(engine.maps),
        engine.width,
        engine.height,
        engine.num_envs // runs,
        exploration.count_bonus,
        engine.device,
        exploration.count_bonus_decay,
    )
