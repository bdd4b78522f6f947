"""Gymnasium front end: one learning UAV, its teammates driven by a built-in policy.

Registered as ``pavrl/UAVLocalization-v0`` on ``import pavrl``, so single-agent libraries
can be run against the task as baselines.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from pavrl.config import UnknownKeyError
from pavrl.envs.actions import action_index
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.geometry import NUM_ACTIONS
from pavrl.envs.maps import GridMap, load_map
from pavrl.envs.pettingzoo_env import agent_infos, agent_observation_space
from pavrl.envs.policies import HoverPolicy, ShortestPathPolicy
from pavrl.envs.render import RENDER_MODES, EpisodeRenderer

TEAMMATE_POLICIES = ("shortest_path", "hover")


class UAVLocalizationEnv(gymnasium.Env):
    """Single-agent view of the team task.

    The learner controls agent ``agent_index``; every other agent follows
    ``teammates``: ``"shortest_path"`` (each walks a shortest path to its own cell in line
    of sight of the target, then hovers; see :class:`ShortestPathPolicy`) or ``"hover"``
    (they stay at their starts). Observation, reward and info are the learner's, as in the
    PettingZoo front end; the episode ends when the team's PEB reaches the threshold or
    at ``max_steps``.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 8}

    def __init__(
        self,
        map: GridMap | str = "paper",
        agent_index: int = 0,
        teammates: str = "shortest_path",
        render_mode: str | None = None,
        device: str = "cpu",
        **options: Any,
    ) -> None:
        if teammates not in TEAMMATE_POLICIES:
            raise ValueError(f"teammates must be one of {TEAMMATE_POLICIES}, got {teammates!r}")
        try:
            self.config = LocalizationConfig.from_options(options, "UAVLocalization-v0")
        except UnknownKeyError as error:
            # Worded as Python words any unexpected keyword, which wrappers recognize.
            raise UnknownKeyError(f"unexpected keyword argument {error.key!r}: {error}", error.key) from None
        self.grid_map = map if isinstance(map, GridMap) else load_map(map)
        if not 0 <= agent_index < self.grid_map.num_agents:
            raise ValueError(f"agent_index={agent_index} but the map has {self.grid_map.num_agents} agents")
        self.agent_index = agent_index
        self.engine = BatchedLocalization(
            self.grid_map, num_envs=1, device=device, seed=None, config=self.config, auto_reset=False
        )
        self.teammate_policy = (
            ShortestPathPolicy(self.grid_map, device=device)
            if teammates == "shortest_path"
            else HoverPolicy()
        )
        self._renderer = EpisodeRenderer(self.grid_map, render_mode)
        self.render_mode = render_mode
        self.observation_space = agent_observation_space(self.config)
        self.action_space = gymnasium.spaces.Discrete(NUM_ACTIONS)

    def _observation(self, observation: Any) -> dict[str, np.ndarray]:
        k = self.agent_index
        return {
            "patch": observation["patch"][0, k].cpu().numpy(),
            "vector": observation["vector"][0, k].cpu().numpy(),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.engine.seed(seed)
        out = self.engine.reset()
        self._renderer.start(out["info", "position"][0].cpu().numpy())
        zeros = np.zeros(self.grid_map.num_agents)
        info = agent_infos(out["info"], zeros, zeros)[self.agent_index]
        return self._observation(out["observation"]), info

    def step(self, action: int):
        index = action_index(action, f"uav_{self.agent_index}")
        team = self.teammate_policy(self.engine.cell).clone()
        team[0, self.agent_index] = index
        out = self.engine.step(team)["next"]
        instrumental = out["reward", "instrumental"][0].cpu().numpy()
        cue = out["reward", "cue"][0].cpu().numpy()
        k = self.agent_index
        reward = float(instrumental[k] + self.config.cue_reward_weight * cue[k])
        info = agent_infos(out["info"], instrumental, cue)[k]
        self._renderer.record(out["info", "position"][0].cpu().numpy())
        return (
            self._observation(out["observation"]),
            reward,
            bool(out["terminated"][0]),
            bool(out["truncated"][0]),
            info,
        )

    def render(self):
        return self._renderer.render()


def register() -> None:
    """Register ``pavrl/UAVLocalization-v0`` with Gymnasium (idempotent)."""
    env_id = "pavrl/UAVLocalization-v0"
    if env_id not in gymnasium.registry:
        gymnasium.register(
            id=env_id, entry_point="pavrl.envs.gym_env:UAVLocalizationEnv", disable_env_checker=False
        )
