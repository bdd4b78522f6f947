"""The batched engine: every env and agent of the localization task as torch tensors.

One :class:`BatchedLocalization` steps ``num_envs`` copies of a map at once on CPU or
CUDA. The static map and all per-cell radio quantities are precomputed once and shared by
every env (gathers, never copies), so the cost of a step does not depend on the map size.
The PettingZoo, Gymnasium and torchrl front ends all drive this one engine.

Layout of what :meth:`BatchedLocalization.step` returns (a TensorDict, batch [num_envs]):

* ``("next", "observation", "patch")``: uint8 [E, A, 4, P, P], the egocentric patch after
  the move, channels (obstacle or off-map, GPS-denied, gate, other agent); row 0 is the
  top (+y) edge, column 0 the left (-x) edge, the agent at the centre.
* ``("next", "observation", "vector")``: float32 [E, A, F], see :data:`VECTOR_FEATURES`.
* ``("next", "reward", "instrumental")`` and ``("next", "reward", "cue")``: float32 [E, A].
* ``("next", "terminated" | "truncated" | "done")``: bool [E], for the whole team.
* ``("next", "info", ...)``: ``peb`` [E] (m), ``success`` [E], ``steps`` [E],
  ``position`` [E, A, 2] true (x, y), ``los``, ``gps_denied``, ``collision`` [E, A],
  ``cue_events`` [E, A, 3] (entered gate, entered GPS-denied, NLOS).
* ``"observation"``: what to act on next: equal to the next observation, except in envs
  that finished, where (with ``auto_reset``) it is the first observation of the new
  episode.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.geometry import ACTION_DELTAS, HOVER, NUM_ACTIONS
from pavrl.envs.maps import MAX_AGENTS, GridMap, load_map
from pavrl.envs.radio import cell_tables, peb_from_fisher

#: Names of the entries of the observation vector, in order.
VECTOR_FEATURES: tuple[str, ...] = (
    "position_estimate_x",  # own x estimate / map width (noisy where GPS-denied)
    "position_estimate_y",  # own y estimate / map height
    "snr",  # beacon SNR (dB) / snr_norm_db
    "los",  # 1 in line of sight of the target
    "gps_available",  # 0 in a GPS-denied cell
    "entered_gate",  # cue events of the last step
    "entered_gps_denied",
    "nlos",
    "collided",  # the last move collided
    "log10_team_peb",  # log10(team PEB in m) / 3
    "time_fraction",  # steps / max_steps
    *(f"agent_id_{k}" for k in range(MAX_AGENTS)),  # one-hot
)
#: Channels of the observation patch, in order.
PATCH_CHANNELS: tuple[str, ...] = ("obstacle", "gps_denied", "gate", "agent")
#: Cue events, in the order of ``cue_events`` and of the cue values.
CUE_EVENTS: tuple[str, ...] = ("entered_gate", "entered_gps_denied", "nlos")

# Bits of the per-cell code.
_OBSTACLE, _GPS_DENIED, _GATE, _LOS = 1, 2, 4, 8


class BatchedLocalization:
    """``num_envs`` copies of the UAV localization task, stepped together.

    Args:
        grid_map: a GridMap, or a map name or path for :func:`load_map`.
        num_envs: number of envs stepped at once.
        device: torch device of every tensor (``"cpu"``, ``"cuda"``, ...).
        seed: seed of the engine's random stream (GPS-denied position noise).
        config: task options; defaults to :class:`LocalizationConfig` ().
        auto_reset: reset finished envs inside :meth:`step` (see the module docstring).
    """

    def __init__(self, grid_map: GridMap | str, num_envs: int = 1, device: str | torch.device = "cpu",
                 seed: int | None = 0, config: LocalizationConfig | None = None,
                 auto_reset: bool = True) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.map = grid_map if isinstance(grid_map, GridMap) else load_map(grid_map)
        self.config = config or LocalizationConfig()
        self.device = torch.device(device)
        self.num_envs = int(num_envs)
        self.num_agents = self.map.num_agents
        self.auto_reset = auto_reset
        self.patch_size = self.config.patch_size
        self.num_vector_features = len(VECTOR_FEATURES)
        self._build_static_tables()
        self.generator = torch.Generator(device=self.device)
        self.seed(seed)
        shape = (self.num_envs, self.num_agents)
        self.cell = torch.zeros(shape, dtype=torch.long, device=self.device)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._contribution = torch.zeros(shape, dtype=torch.float32, device=self.device)
        self.reset()

    # ------------------------------------------------------------------ static tables
    def _build_static_tables(self) -> None:
        m, cfg, dev = self.map, self.config, self.device
        tables = cell_tables(m, cfg.radio)
        code = (m.obstacles * _OBSTACLE + m.gps_denied * _GPS_DENIED + m.gates * _GATE
                + m.los * _LOS).astype("uint8")
        self._code = torch.from_numpy(code.ravel()).to(dev)
        self._fisher = torch.from_numpy(tables.fisher.reshape(-1, 3)).to(dev)
        self._snr_db = torch.from_numpy(tables.snr_db.ravel()).float().to(dev)
        self._position_std = torch.from_numpy(tables.position_var_m2.ravel() ** 0.5).float().to(dev)
        # Map codes padded by the patch radius so patches never index off the map;
        # off-map reads as obstacle.
        r = self.patch_size // 2
        padded = torch.full((m.height + 2 * r, m.width + 2 * r), _OBSTACLE, dtype=torch.uint8)
        padded[r:r + m.height, r:r + m.width] = torch.from_numpy(code)
        self._padded_code = padded.ravel().to(dev)
        self._padded_width = m.width + 2 * r
        rows = torch.arange(self.patch_size, device=dev)
        dy = r - rows[:, None]  # patch row 0 is the top (+y)
        dx = rows[None, :] - r
        self._patch_offsets = (dy * self._padded_width + dx).ravel()
        self._patch_shifts = torch.tensor([0, 1, 2], dtype=torch.uint8, device=dev)[:, None]
        self._delta_x = torch.tensor([d[0] for d in ACTION_DELTAS], device=dev)
        self._delta_y = torch.tensor([d[1] for d in ACTION_DELTAS], device=dev)
        self._start_cells = torch.tensor([y * m.width + x for x, y in m.starts], device=dev)
        self._cue_values = torch.tensor(
            [cfg.gate_cue_value, cfg.gps_denied_cue_value, cfg.nlos_cue_value], device=dev)
        eye = torch.eye(self.num_agents, dtype=torch.bool, device=dev)
        self._not_self = ~eye
        self._agent_one_hot = torch.zeros(self.num_agents, MAX_AGENTS, device=dev)
        self._agent_one_hot[torch.arange(self.num_agents), torch.arange(self.num_agents)] = 1.0

    # ------------------------------------------------------------------ public API
    def seed(self, seed: int | None) -> None:
        """Reseed the engine's random stream (``None``: a fresh nondeterministic seed)."""
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(int(seed))

    def reset(self, env_mask: torch.Tensor | None = None) -> TensorDict:
        """Put the envs in ``env_mask`` (bool [E]; all if None) back at the map's starts.

        Returns:
            TensorDict [E] with ``observation`` and ``info`` of every env.
        """
        if env_mask is None:
            env_mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        self._reset_state(env_mask.to(self.device).reshape(self.num_envs))
        rows = torch.arange(self.num_envs, device=self.device)
        return TensorDict(
            {"observation": self._first_observation(rows),
             "info": self._info(self.cell, *self._no_events(self.num_envs), self._peb(self.cell)[0])},
            batch_size=[self.num_envs], device=self.device)

    def _reset_state(self, env_mask: torch.Tensor) -> None:
        self.cell = torch.where(env_mask[:, None], self._start_cells, self.cell)
        self.steps = torch.where(env_mask, torch.zeros_like(self.steps), self.steps)
        peb, peb_without = self._peb(self.cell)
        self._contribution = torch.where(env_mask[:, None], self._contribution_of(peb, peb_without),
                                         self._contribution)

    def _no_events(self, num_envs: int) -> tuple[torch.Tensor, torch.Tensor]:
        events = torch.zeros(num_envs, self.num_agents, 3, dtype=torch.bool, device=self.device)
        return events[..., 0], events

    def _first_observation(self, rows: torch.Tensor) -> TensorDict:
        """Observation of envs ``rows`` right after their reset."""
        cell = self.cell[rows]
        return self._observe(cell, *self._no_events(rows.numel()), self._peb(cell)[0],
                             self.steps[rows])

    def step(self, actions: torch.Tensor) -> TensorDict:
        """Move every agent of every env by ``actions`` (LongTensor [E, A], values 0..4).

        Returns:
            TensorDict [E]; see the module docstring for its keys.
        """
        cfg = self.config
        actions = torch.as_tensor(actions, device=self.device)
        if actions.shape != (self.num_envs, self.num_agents):
            raise ValueError(f"actions must have shape {(self.num_envs, self.num_agents)}, "
                             f"got {tuple(actions.shape)}")
        actions = actions.long()
        if bool(((actions < 0) | (actions >= NUM_ACTIONS)).any()):
            raise ValueError(f"actions must lie in 0..{NUM_ACTIONS - 1}")
        prev_cell = self.cell
        cell, collided = self._move(prev_cell, actions)
        self.cell = cell
        self.steps = self.steps + 1

        code, prev_code = self._code[cell], self._code[prev_cell]
        entered_gate = ((code & _GATE) > 0) & ((prev_code & _GATE) == 0)
        entered_gps_denied = ((code & _GPS_DENIED) > 0) & ((prev_code & _GPS_DENIED) == 0)
        nlos = (code & _LOS) == 0
        events = torch.stack([entered_gate, entered_gps_denied, nlos], dim=-1)
        cue_reward = events.float() @ self._cue_values

        peb, peb_without = self._peb(cell)
        contribution = self._contribution_of(peb, peb_without)
        success = peb <= cfg.peb_threshold_m
        instrumental = (
            cfg.snr_progress_weight * (self._snr_db[cell] - self._snr_db[prev_cell]) / 10.0
            + cfg.contribution_weight * (contribution - self._contribution)
            + cfg.success_bonus * success[:, None].float()
            - cfg.collision_penalty * collided.float()
            - cfg.step_penalty
        )
        self._contribution = contribution
        terminated = success
        truncated = (self.steps >= cfg.max_steps) & ~terminated
        done = terminated | truncated

        next_observation = self._observe(cell, collided, events, peb, self.steps)
        result = TensorDict(
            {
                "next": {
                    "observation": next_observation,
                    "reward": {"instrumental": instrumental, "cue": cue_reward},
                    "terminated": terminated,
                    "truncated": truncated,
                    "done": done,
                    "info": self._info(cell, collided, events, peb),
                },
                "observation": next_observation,
            },
            batch_size=[self.num_envs],
            device=self.device,
        )
        if self.auto_reset and bool(done.any()):
            # Only the finished envs change: reset them and splice their first observation
            # into a copy of the next observation.
            self._reset_state(done)
            rows = done.nonzero().squeeze(-1)
            acting = next_observation.clone()
            acting[rows] = self._first_observation(rows)
            result["observation"] = acting
        return result

    @property
    def positions(self) -> torch.Tensor:
        """True (x, y) of every agent, LongTensor [E, A, 2]."""
        return torch.stack([self.cell % self.map.width, self.cell // self.map.width], dim=-1)

    # ------------------------------------------------------------------ dynamics
    def _move(self, cell: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Resolve moves: walls and the map edge block; conflicting agents stay.

        Returns the new cells [E, A] and which agents collided [E, A].
        """
        width, height = self.map.width, self.map.height
        x, y = cell % width, cell // width
        nx, ny = x + self._delta_x[actions], y + self._delta_y[actions]
        inside = (nx >= 0) & (nx < width) & (ny >= 0) & (ny < height)
        wanted = ny.clamp(0, height - 1) * width + nx.clamp(0, width - 1)
        blocked = ~inside | ((self._code[wanted] & _OBSTACLE) > 0)
        moving = (actions != HOVER) & ~blocked
        collided = blocked.clone()
        target = torch.where(moving, wanted, cell)
        # Two agents wanting one cell (a staying agent "wants" its own), or two agents
        # swapping, both stay. A stop can block the agent behind, so repeat: at most one
        # round per agent, usually none.
        for _ in range(self.num_agents):
            same = (target[:, :, None] == target[:, None, :]) & self._not_self
            swap = ((target[:, :, None] == cell[:, None, :])
                    & (target[:, None, :] == cell[:, :, None]) & self._not_self)
            conflict = moving & (same | swap).any(dim=-1)
            if not bool(conflict.any()):
                break
            moving = moving & ~conflict
            collided = collided | conflict
            target = torch.where(moving, target, cell)
        return target, collided

    def _peb(self, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Team PEB [E] and the PEB without each agent [E, A], metres."""
        per_agent = self._fisher[cell]  # [E, A, 3], float64
        team = per_agent.sum(dim=1)
        max_peb = self.config.radio.max_peb_m
        peb = peb_from_fisher(team, max_peb)
        peb_without = peb_from_fisher(team[:, None, :] - per_agent, max_peb)
        return peb.float(), peb_without.float()

    def _contribution_of(self, peb: torch.Tensor, peb_without: torch.Tensor) -> torch.Tensor:
        share = torch.log(peb_without) - torch.log(peb)[:, None]
        return share.clamp(0.0, self.config.contribution_clip)

    # ------------------------------------------------------------------ observations
    def _observe(self, cell: torch.Tensor, collided: torch.Tensor, events: torch.Tensor,
                 peb: torch.Tensor, steps: torch.Tensor) -> TensorDict:
        width, height = self.map.width, self.map.height
        num_envs, num_agents = cell.shape
        p, r = self.patch_size, self.patch_size // 2
        x, y = cell % width, cell // width
        centre = (y + r) * self._padded_width + (x + r)
        codes = self._padded_code[centre[..., None] + self._patch_offsets]  # [E, A, P*P]
        static = (codes[:, :, None, :] >> self._patch_shifts) & 1  # [E, A, 3, P*P]
        # Other agents: offsets of agent j seen from agent i, scattered into i's patch.
        dx = x[:, None, :] - x[:, :, None]
        dy = y[:, None, :] - y[:, :, None]
        seen = (dx.abs() <= r) & (dy.abs() <= r) & self._not_self
        index = ((r - dy) * p + (dx + r)).clamp(0, p * p - 1)
        agents = torch.zeros(num_envs, num_agents, p * p, dtype=torch.uint8, device=self.device)
        agents.scatter_add_(2, index, seen.to(torch.uint8))
        patch = torch.cat([static, agents[:, :, None, :]], dim=2).view(num_envs, num_agents, 4, p, p)

        std = self._position_std[cell]
        noise = torch.randn(num_envs, num_agents, 2, generator=self.generator, device=self.device)
        code = self._code[cell]
        vector = torch.cat(
            [
                ((x.float() + noise[..., 0] * std) / width)[..., None],
                ((y.float() + noise[..., 1] * std) / height)[..., None],
                (self._snr_db[cell] / self.config.snr_norm_db)[..., None],
                ((code & _LOS) > 0).float()[..., None],
                ((code & _GPS_DENIED) == 0).float()[..., None],
                events.float(),
                collided.float()[..., None],
                (torch.log10(peb) / 3.0)[:, None, None].expand(num_envs, num_agents, 1),
                (steps.float() / self.config.max_steps)[:, None, None].expand(num_envs, num_agents, 1),
                self._agent_one_hot.expand(num_envs, num_agents, MAX_AGENTS),
            ],
            dim=-1,
        )
        return TensorDict({"patch": patch, "vector": vector}, batch_size=[num_envs],
                          device=self.device)

    def _info(self, cell: torch.Tensor, collided: torch.Tensor, events: torch.Tensor,
              peb: torch.Tensor) -> TensorDict:
        code = self._code[cell]
        return TensorDict(
            {
                "peb": peb,
                "success": peb <= self.config.peb_threshold_m,
                "steps": self.steps.clone(),
                "position": torch.stack([cell % self.map.width, cell // self.map.width], dim=-1),
                "los": (code & _LOS) > 0,
                "gps_denied": (code & _GPS_DENIED) > 0,
                "collision": collided,
                "cue_events": events,
            },
            batch_size=[self.num_envs],
            device=self.device,
        )
