"""The batched engine: every env and agent of the localization task as torch tensors.

One :class:`BatchedLocalization` steps ``num_envs`` copies of a map at once on CPU or
CUDA. The static map and all per-cell radio quantities are precomputed once and shared by
every env (gathers, never copies), so the cost of a step does not depend on the map size.
The PettingZoo, Gymnasium and torchrl front ends all drive this one engine.

Layout of what :meth:`BatchedLocalization.step` returns (a TensorDict, batch [num_envs]):

* ``("next", "observation", "patch")``: uint8 [E, A, C, P, P], the egocentric patch after
  the move, channels (obstacle or off-map, GPS-denied, gate, other agent, and with
  ``observe_visits`` visited this episode; :func:`patch_channels`); row 0 is the top (+y)
  edge, column 0 the left (-x) edge, the agent at the centre.
* ``("next", "observation", "vector")``: float32 [E, A, F], see :data:`VECTOR_FEATURES`.
* ``("next", "reward", "instrumental")`` and ``("next", "reward", "cue")``: float32 [E, A].
* ``("next", "terminated" | "truncated" | "done")``: bool [E], for the whole team.
* ``("next", "info", ...)``: ``peb`` [E] (m), ``success`` [E], ``steps`` [E],
  ``position`` [E, A, 2] true (x, y), ``los``, ``gps_denied``, ``no_fix`` (no GPS fix:
  in a GPS-denied cell or regaining the fix after one), ``collision`` [E, A],
  ``cue_events`` [E, A, 3] (entered gate, entered GPS-denied, NLOS), ``map_index`` [E]
  (which of the engine's maps the env played), ``executed_move`` [E, A] (the move each
  agent made: its action, or where the move slipped the action it slipped into, or
  hovering (4) where it was blocked; a model that sees slips learns from this).
* ``"observation"``: what to act on next: equal to the next observation, except in envs
  that finished, where (with ``auto_reset``) it is the first observation of the new
  episode.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tensordict import TensorDict

from pavrl.envs.actions import check_action_tensor
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.geometry import ACTION_DELTAS, HOVER, NUM_ACTIONS
from pavrl.envs.maps import MAX_AGENTS, GridMap, load_map, pad_map, with_target
from pavrl.envs.radio import cell_tables, peb_from_information
from pavrl.streams import CounterStreams, RunRowDraws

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


def vector_features(config: LocalizationConfig) -> tuple[str, ...]:
    """Names of the observation vector's entries under ``config`` (a battery adds one;
    ``observe_goal`` one per target site, last)."""
    battery = ("battery",) if config.battery_capacity > 0 else ()
    sites = 1 + len(config.target_sites)
    goal = tuple(f"goal_site_{k}" for k in range(sites)) if config.observe_goal else ()
    return VECTOR_FEATURES + battery + goal


#: Channels of the observation patch, in order.
PATCH_CHANNELS: tuple[str, ...] = ("obstacle", "gps_denied", "gate", "agent")


def patch_channels(config: LocalizationConfig) -> tuple[str, ...]:
    """Names of the patch's channels under ``config`` (``observe_visits`` adds one)."""
    return PATCH_CHANNELS + (("visited",) if config.observe_visits else ())


#: Cue events, in the order of ``cue_events`` and of the cue values.
CUE_EVENTS: tuple[str, ...] = ("entered_gate", "entered_gps_denied", "nlos")

#: The observation vector's columns that learners read by name (one definition for all):
#: the cue events (contiguous, in CUE_EVENTS order), the collision flag and, when
#: ``battery_capacity > 0``, the battery level (the last column).
POSITION_COLUMNS = slice(
    VECTOR_FEATURES.index("position_estimate_x"), VECTOR_FEATURES.index("position_estimate_y") + 1
)
CUE_COLUMNS = slice(VECTOR_FEATURES.index(CUE_EVENTS[0]), VECTOR_FEATURES.index(CUE_EVENTS[-1]) + 1)
COLLIDED_COLUMN = VECTOR_FEATURES.index("collided")
LOS_COLUMN = VECTOR_FEATURES.index("los")
BATTERY_COLUMN = len(VECTOR_FEATURES)
_SNR_COLUMN = VECTOR_FEATURES.index("snr")
_GPS_COLUMN = VECTOR_FEATURES.index("gps_available")
_PEB_COLUMN = VECTOR_FEATURES.index("log10_team_peb")
_TIME_COLUMN = VECTOR_FEATURES.index("time_fraction")
_AGENT_ID_COLUMNS = slice(
    VECTOR_FEATURES.index("agent_id_0"), VECTOR_FEATURES.index("agent_id_0") + MAX_AGENTS
)
assert VECTOR_FEATURES[CUE_COLUMNS] == CUE_EVENTS
assert VECTOR_FEATURES[_SNR_COLUMN : _GPS_COLUMN + 1] == ("snr", "los", "gps_available")

#: Largest per-map table of precomputed patches (4 * P * P bytes per cell); bigger maps
#: gather patches from a strided view of the map instead (same result, slower).
PATCH_TABLE_MAX_BYTES = 256 * 2**20


def _tensordict(source: dict, num_envs: int, device: torch.device) -> TensorDict:
    """A TensorDict [num_envs] built without per-entry validation.

    The hot path builds five per step; their shapes hold by construction, and the
    validating constructor costs about as much as the step's tensor math at 1024 envs.
    tensordict is pinned, so its internal constructor is stable here.
    """
    return TensorDict._new_unsafe(source, batch_size=torch.Size([num_envs]), device=device)


# Columns of the per-cell feature table. The first three are observed as they are; gate
# and GPS-denied are adjacent so that one comparison finds both "entered" events.
_SNR_OBS, _LOS, _GPS_AVAILABLE, _GATE, _GPS_DENIED, _SNR_DB, _POSITION_STD, _X, _Y = range(9)


def scheduled_site(episodes, switch_episodes: int, num_sites: int, alternate_slip: bool):
    """The target site and slipping (for :meth:`BatchedLocalization.set_site`) of a run's
    episodes once ``episodes`` have finished (an int, or a tensor of one per run): the
    target moves on to the next of ``num_sites`` sites every ``switch_episodes`` episodes
    (0: never), and with ``alternate_slip`` moves slip in every other block of them
    (blocks 1, 3, ...), else always."""
    block = episodes // switch_episodes if switch_episodes else episodes * 0
    return block % max(num_sites, 1), (block % 2 == 1) if alternate_slip else block >= 0


def _sideways(action: int) -> tuple[int, int]:
    dx, dy = ACTION_DELTAS[action]
    turned = [ACTION_DELTAS.index((-dy, dx)), ACTION_DELTAS.index((dy, -dx))]
    return turned[0], turned[1]


#: What a slipping move becomes (a row per action): hovering or one of its two sideways
#: moves (hovering stays hovering).
_SLIPS = torch.tensor([[HOVER, *_sideways(a)] if a != HOVER else [HOVER] * 3 for a in range(NUM_ACTIONS)])


#: The largest seed a user gives pavrl (the front ends' resets, train.seed, study seeds):
#: 2^31 - 1, so that a run's derived seeds (seed + 1, + 2, + 3) and its 32-bit counter-based
#: stream keys stay distinct for distinct seeds. (The engine itself takes any seed torch's
#: generator does: the derived ones too.)
MAX_SEED = 2**31 - 1


def check_seed(seed, where: str = "seed", maximum: int = MAX_SEED) -> int:
    """``seed`` as an int, if it is an integer (not a bool) in [0, ``maximum``]; else
    ValueError naming ``where`` and the range."""
    if (
        isinstance(seed, bool)
        or not isinstance(seed, (int, np.integer, torch.Tensor))
        or (isinstance(seed, torch.Tensor) and (seed.numel() != 1 or seed.is_floating_point()))
    ):
        raise ValueError(f"{where} must be an integer in [0, {maximum}], got {seed!r}")
    value = int(seed)
    if not 0 <= value <= maximum:
        raise ValueError(f"{where} must be an integer in [0, {maximum}], got {value}")
    return value


class BatchedLocalization:
    """``num_envs`` copies of the UAV localization task, stepped together.

    Args:
        grid_map: a GridMap, or a map name or path for :func:`load_map`; or a list of them
            (one agent count; sizes may differ): then every env draws one of the maps at each
            reset, so that each episode may be on another map (training on a distribution).
        num_envs: number of envs stepped at once.
        device: torch device of every tensor (``"cpu"``, ``"cuda"``, ...).
        seed: seed of the engine's random stream (GPS-denied position noise).
        config: task options; defaults to :class:`LocalizationConfig` ().
        auto_reset: reset finished envs inside :meth:`step` (see the module docstring).
        noise_streams: optional :class:`pavrl.streams.CounterStreams` with one stream per env;
            the position noise is then drawn per env from it instead of from ``seed``'s one
            stream, so an env's noise does not depend on the other envs (lockstep training).

    A step costs a fixed number of batched tensor ops (about a hundred), whatever the
    number of envs and the map size: every per-cell quantity is read from a precomputed
    table with one gather.
    """

    def __init__(
        self,
        grid_map: GridMap | str | list[GridMap | str],
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        seed: int | None = 0,
        config: LocalizationConfig | None = None,
        auto_reset: bool = True,
        noise_streams: CounterStreams | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        sources = list(grid_map) if isinstance(grid_map, (list, tuple)) else [grid_map]
        if not sources:
            raise ValueError("grid_map: the list of maps is empty")
        self.maps = [m if isinstance(m, GridMap) else load_map(m) for m in sources]
        sites = (config or LocalizationConfig()).target_sites
        if sites:
            # The nonstationary regime: one map per target site, which set_site chooses.
            if len(self.maps) > 1:
                raise ValueError("target_sites moves the target of one map; the engine was given several")
            self.maps += [with_target(self.maps[0], site) for site in sites]
        #: Target sites (maps chosen by set_site, not drawn): 1 + len(target_sites), or 0.
        self.num_sites = len(self.maps) if sites else 0
        self.map = self.maps[0]
        for other in self.maps[1:]:
            if other.num_agents != self.map.num_agents:
                raise ValueError(
                    f"maps of one engine must share the agent count: {self.map.name} has "
                    f"{self.map.num_agents} agents, {other.name} has {other.num_agents}"
                )
        #: Size of the engine's cell grid, cells: the largest map's; smaller maps are
        #: padded with obstacles beyond their right and top edges (:func:`pad_map`), so a
        #: cell index is ``map * cells_per_map + y * width + x`` on every map.
        self.width = max(m.width for m in self.maps)
        self.height = max(m.height for m in self.maps)
        self.config = config or LocalizationConfig()
        self.device = torch.device(device)
        self.num_envs = int(num_envs)
        self.num_agents = self.map.num_agents
        self.auto_reset = auto_reset
        self.patch_size = self.config.patch_size
        self.num_vector_features = len(vector_features(self.config))
        #: The told goal's one-hot columns (``observe_goal``), the vector's last; None without.
        self._goal_columns = (
            slice(self.num_vector_features - 1 - len(self.config.target_sites), self.num_vector_features)
            if self.config.observe_goal
            else None
        )
        self.num_patch_channels = len(patch_channels(self.config))
        self.has_battery = self.config.battery_capacity > 0
        #: With ``gps_reacquire_steps``: long [E, A], each agent's GPS-loss counter, K + 1 in
        #: a GPS-denied cell, then one less per step outside until 0; the agent's position
        #: error is a GPS-denied cell's while it is > 0. None without (the error is the cell's).
        self.gps_lost: torch.Tensor | None = None
        self._build_static_tables()
        self.generator = torch.Generator(device=self.device)
        self.seed(seed)
        if noise_streams is not None and noise_streams.keys.shape != (self.num_envs,):
            raise ValueError(
                f"noise_streams must hold one stream per env ({self.num_envs}), "
                f"got {tuple(noise_streams.keys.shape)}"
            )
        self.noise_streams = noise_streams
        shape = (self.num_envs, self.num_agents)
        self.cell = torch.zeros(shape, dtype=torch.long, device=self.device)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._features = torch.zeros(*shape, 9, device=self.device)
        self._contribution = torch.zeros(shape, device=self.device)
        self.battery = torch.ones(shape, device=self.device)  # level, 1 full .. 0 empty
        if self.config.gps_reacquire_steps > 0:
            self.gps_lost = torch.zeros(shape, dtype=torch.long, device=self.device)
        self.env_map = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        #: The target site each env's next episode plays, and whether its moves will slip
        #: (set_site); whether they slip in the running episode.
        self.next_site = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self.next_slipping = torch.full(
            (self.num_envs,), self.config.slip_probability > 0, dtype=torch.bool, device=self.device
        )
        self.slipping = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        #: With ``observe_visits``: uint8 [E, visit grid], 1 where an agent of the env's team
        #: has stood this episode, over the map padded like the patch source (see
        #: ``_visit_cell``); None without.
        self.visited = (
            torch.zeros(self.num_envs, self._visit_grid_size, dtype=torch.uint8, device=self.device)
            if self.config.observe_visits
            else None
        )
        # State only: drawing no noise here makes (seed, reset) reproduce what
        # constructing with that seed and resetting gives.
        self._reset_state(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))

    # ------------------------------------------------------------------ static tables
    def _build_static_tables(self) -> None:
        # With several maps, a cell index is global: map * cells_per_map + y * width + x, and
        # every per-cell table is the maps' tables one after another.
        cfg, dev = self.config, self.device
        grids = [pad_map(each, self.width, self.height) for each in self.maps]
        m = grids[0]
        num_cells = m.height * m.width
        self.cells_per_map = num_cells
        ys, xs = np.mgrid[0 : m.height, 0 : m.width]
        features, fisher, successor, blocked = [], [], [], []
        for index, each in enumerate(grids):
            tables = cell_tables(each, cfg.radio)
            features.append(
                np.stack(
                    [
                        tables.snr_db / cfg.snr_norm_db,
                        each.los,
                        ~each.gps_denied,
                        each.gates,
                        each.gps_denied,
                        tables.snr_db,
                        np.sqrt(tables.position_var_m2),
                        xs,
                        ys,
                    ],
                    axis=-1,
                ).reshape(num_cells, 9)
            )
            fisher.append(tables.fisher.reshape(-1, 3))
            # Successor of every (cell, action), the cell itself where the move is blocked by
            # an obstacle or the map edge; and whether it was blocked.
            moves = np.empty((num_cells, NUM_ACTIONS), dtype=np.int64)
            stuck = np.zeros((num_cells, NUM_ACTIONS), dtype=bool)
            for a, (dx, dy) in enumerate(ACTION_DELTAS):
                nx, ny = xs + dx, ys + dy
                ok = (nx >= 0) & (nx < m.width) & (ny >= 0) & (ny < m.height)
                ok &= ~each.obstacles[ny.clip(0, m.height - 1), nx.clip(0, m.width - 1)]
                moves[:, a] = np.where(ok, ny * m.width + nx, ys * m.width + xs).ravel()
                stuck[:, a] = ~ok.ravel()
            successor.append(moves + index * num_cells)
            blocked.append(stuck)
        self._cell_features = torch.from_numpy(np.concatenate(features)).float().to(dev)
        # Components first, (J_xx, J_xy, J_yy) x cells, so sums over agents are contiguous.
        self._fisher = torch.from_numpy(np.concatenate(fisher).T.copy()).to(dev)
        if cfg.gps_reacquire_steps > 0:
            # An agent without its fix: every cell's information with the GPS-denied error.
            no_fix = dataclasses.replace(cfg.radio, gps_position_var_m2=cfg.radio.gps_denied_position_var_m2)
            self._fisher_no_fix = torch.from_numpy(
                np.concatenate([cell_tables(each, no_fix).fisher.reshape(-1, 3) for each in grids]).T.copy()
            ).to(dev)
            self._no_fix_std = float(np.sqrt(cfg.radio.gps_denied_position_var_m2))
        self._successor = torch.from_numpy(np.concatenate(successor).ravel()).to(dev)
        self._slips = _SLIPS.to(dev)
        self._blocked = torch.from_numpy(np.concatenate(blocked).ravel()).to(dev)
        # Patch source: the static channels (obstacle, GPS-denied, gate) and an all-zero
        # channel for the agents, each padded by the patch radius (off-map reads as
        # obstacle) and stored top row first, the maps one below the other. A strided view
        # then holds every possible patch, indexed by its top-left cell.
        r, p = self.patch_size // 2, self.patch_size
        hp, wp = m.height + 2 * r, m.width + 2 * r
        rows = hp * len(grids)
        source = torch.zeros(4, rows, wp, dtype=torch.uint8)
        source[0] = 1
        for index, each in enumerate(grids):
            top = index * hp + r
            for channel, layer in enumerate((each.obstacles, each.gps_denied, each.gates)):
                source[channel, top : top + m.height, r : r + m.width] = torch.from_numpy(layer[::-1].copy())
        self._patch_view = source.to(dev).as_strided(
            (rows * wp - (p - 1) * (wp + 1), 4, p, p), (1, rows * wp, wp, 1)
        )
        cells = torch.arange(num_cells * len(self.maps))
        local = cells % num_cells
        block = cells // num_cells
        self._patch_top_left = ((block * hp + m.height - 1 - local // m.width) * wp + local % m.width).to(dev)
        # The visit grid of an env has the layout of one map's patch source (every map of
        # the engine shares it): a cell's patch window starts at its patch's top-left offset
        # within its map, and the cell itself lies r rows and r columns further on.
        self._visit_grid_size = hp * wp
        self._visit_top_left = self._patch_top_left - (block * hp * wp).to(dev)
        self._visit_cell = self._visit_top_left + r * wp + r
        self._visit_window = (torch.arange(p)[:, None] * wp + torch.arange(p)[None, :]).reshape(-1).to(dev)
        # Where it fits, copy every cell's patch into one contiguous table: gathering
        # contiguous rows is ~10x faster than gathering from the strided view.
        table_bytes = cells.numel() * 4 * p * p
        self._patch_table = (
            self._patch_view[self._patch_top_left].contiguous()
            if table_bytes <= PATCH_TABLE_MAX_BYTES
            else None
        )
        self._start_cells = torch.tensor(
            [[i * num_cells + y * m.width + x for x, y in each.starts] for i, each in enumerate(self.maps)],
            device=dev,
        )  # [maps, A]
        self._cue_values = torch.tensor(
            [cfg.gate_cue_value, cfg.gps_denied_cue_value, cfg.nlos_cue_value], device=dev
        )
        # The position is observed relative to its own map's size: [2], or [maps, 2] when
        # the maps' sizes differ (then gathered per cell).
        sizes = torch.tensor([[each.width, each.height] for each in self.maps], dtype=torch.float32)
        self._map_size = (sizes[0] if bool((sizes == sizes[0]).all()) else sizes).to(dev)
        self._agent_one_hot = torch.zeros(self.num_agents, MAX_AGENTS, device=dev)
        self._agent_one_hot[torch.arange(self.num_agents), torch.arange(self.num_agents)] = 1.0
        # Ordered agent pairs (i, j), i != j, grouped by i; pair tensors are laid out
        # [pair, env] so that gathering a pair is a contiguous row copy.
        a = self.num_agents
        pairs = [(i, j) for i in range(a) for j in range(a) if i != j]
        self._pair_i = torch.tensor([i for i, _ in pairs], dtype=torch.long, device=dev)
        self._pair_j = torch.tensor([j for _, j in pairs], dtype=torch.long, device=dev)
        # Every agent observes: [1, A]; with its agent channel's centre in a batch of the
        # engine's E envs' patches, [E, A, 1] (flat index ((e * A + i) * 4 + 3) * P^2 + r * P + r).
        self._every_agent = torch.arange(a, device=dev)[None, :]
        self._every_agent_centres = self._channel_centres(self.num_envs, a)

    def _channel_centres(self, rows: int, observers: int) -> torch.Tensor:
        """Flat index, in a batch of ``rows`` x ``observers`` patches, of each patch's agent
        channel centre: [rows, observers, 1]."""
        p, r = self.patch_size, self.patch_size // 2
        patches = torch.arange(rows * observers, device=self.device).view(rows, observers, 1)
        return patches * (4 * p * p) + (3 * p * p + r * p + r)

    # ------------------------------------------------------------------ public API
    def seed(self, seed: int | None) -> None:
        """Reseed the engine's random stream (``None``: a fresh nondeterministic seed; else a
        non-negative integer torch's generator takes, below 2^63; the front ends take seeds up
        to :data:`MAX_SEED`)."""
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(check_seed(seed, maximum=2**63 - 1))

    def set_site(
        self,
        site: int | torch.Tensor,
        slipping: bool | torch.Tensor = False,
        rows: torch.Tensor | None = None,
    ) -> None:
        """From their next episode on, envs ``rows`` (LongTensor; all if None) play target
        site ``site`` (0: the map's own target, k: ``target_sites[k - 1]``), their moves
        slipping with ``slip_probability`` where ``slipping``; ints or tensors [len(rows)].
        Until it is called every env plays site 0, slipping where ``slip_probability`` > 0."""
        if isinstance(site, int) and not 0 <= site < max(self.num_sites, 1):
            raise ValueError(f"site {site}: the engine has {max(self.num_sites, 1)} target sites")
        rows = slice(None) if rows is None else rows
        self.next_site[rows] = torch.as_tensor(site, device=self.device)
        self.next_slipping[rows] = torch.as_tensor(slipping, device=self.device)

    def reset(self, env_mask: torch.Tensor | None = None) -> TensorDict:
        """Put the envs in ``env_mask`` (bool [E]; all if None) back at the map's starts.

        Returns:
            TensorDict [E] with ``observation`` and ``info`` of every env.
        """
        if env_mask is None:
            env_mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        self._reset_state(env_mask.to(self.device).reshape(self.num_envs))
        rows = torch.arange(self.num_envs, device=self.device)
        observation, peb = self._first_observation(rows)
        collided, events = self._no_events(self.num_envs)
        return TensorDict(
            {"observation": observation, "info": self._info(self._features, collided, events, peb, None)},
            batch_size=[self.num_envs],
            device=self.device,
        )

    def reset_rows(self, rows: torch.Tensor) -> TensorDict:
        """Put envs ``rows`` (LongTensor of indices) back at the map's starts; return their
        first observations [len(rows)]. Other envs are untouched and draw no noise."""
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[rows] = True
        self._reset_state(mask)
        return self._first_observation(rows.to(self.device))[0]

    def step(self, actions: torch.Tensor) -> TensorDict:
        """Move every agent of every env by ``actions`` (integer tensor [E, A], values 0..4;
        anything else is a ValueError).

        Returns:
            TensorDict [E]; see the module docstring for its keys.
        """
        actions = check_action_tensor(actions, (self.num_envs, self.num_agents)).to(self.device)
        t = self._transition(
            self.cell,
            self._features,
            self._contribution,
            self.steps,
            self.battery,
            actions.long(),
            visited=self.visited,
            gps_lost=self.gps_lost,
            slipping=self.slipping,
        )
        self.cell, self._features, self._contribution = t["cell"], t["features"], t["contribution"]
        self.steps, self.battery, self.gps_lost = t["steps"], t["battery"], t["gps_lost"]
        done = t["terminated"] | t["truncated"]
        next_observation = t["observation"]
        n, dev = self.num_envs, self.device
        reward = _tensordict({"instrumental": t["instrumental"], "cue": t["cue"]}, n, dev)
        outcome = _tensordict(
            {
                "observation": next_observation,
                "reward": reward,
                "terminated": t["terminated"],
                "truncated": t["truncated"],
                "done": done,
                "info": self._info(t["features"], t["collided"], t["events"], t["peb"], t["executed"]),
            },
            n,
            dev,
        )
        result = _tensordict({"next": outcome, "observation": next_observation}, n, dev)
        if self.auto_reset and bool(done.any()):
            # Only the finished envs change: reset them and splice their first observation
            # into a copy of the next observation.
            self._reset_state(done)
            rows = done.nonzero().squeeze(-1)
            acting = next_observation.clone()
            acting[rows] = self._first_observation(rows)[0]
            result["observation"] = acting
        return result

    @property
    def observation_shapes(self) -> dict[str, list[int]]:
        """One env's observation shapes: ``patch`` [A, C, P, P] and ``vector`` [A, F]."""
        a, p = self.num_agents, self.patch_size
        return {"patch": [a, self.num_patch_channels, p, p], "vector": [a, self.num_vector_features]}

    @property
    def successor_table(self) -> torch.Tensor:
        """LongTensor [cells, 5]: the cell each action leads to from each cell, ignoring other
        agents (a wall or the map edge: the cell itself)."""
        return self._successor.view(-1, NUM_ACTIONS)

    def state(self) -> TensorDict:
        """The envs' true state, TensorDict [E]: ``cell`` [E, A] (flat index y * width + x),
        ``steps`` [E], ``battery`` [E, A], with ``observe_visits`` ``visited`` [E, G] (the
        visit grid), with ``gps_reacquire_steps`` ``gps_lost`` [E, A] (the GPS-loss
        counters) and with ``slip_probability`` ``slipping`` [E]; what :meth:`simulate`
        starts from."""
        state = {"cell": self.cell, "steps": self.steps, "battery": self.battery}
        if self.visited is not None:
            state["visited"] = self.visited
        if self.gps_lost is not None:
            state["gps_lost"] = self.gps_lost
        if self.config.slip_probability > 0:
            state["slipping"] = self.slipping
        return _tensordict(state, self.num_envs, self.device)

    def observe(self, state: TensorDict) -> TensorDict:
        """Noise-free observations [N] of arbitrary states [N] (see :meth:`state`), as right
        after a reset there (no cue events, no collision; with ``observe_visits`` and no
        ``visited`` in ``state``, only the agents' own cells visited; with
        ``gps_reacquire_steps`` and no ``gps_lost``, a fix everywhere but in GPS-denied
        cells); the envs are not touched."""
        cell = state["cell"]
        lost = self._gps_lost_of(state)
        features = self._features_at(cell, lost)
        peb = self._peb_and_contribution(cell, lost)[0]
        collided, events = self._no_events(cell.shape[0])
        visited = state.get("visited") if self.visited is not None else None
        observation = self._observe(
            cell,
            features,
            collided,
            events,
            peb,
            state["steps"],
            noise=False,
            battery=state["battery"],
            visited=visited,
        )
        if self.visited is not None and visited is None:
            # As right after a reset there: the visited cells are the agents' own, which is
            # the agent channel (the others) with the centre (the agent itself).
            patch, r = observation["patch"], self.patch_size // 2
            fresh = patch[:, :, 3:4].clone()
            fresh[..., r, r] = 1
            observation["patch"] = torch.cat([patch, fresh], dim=2)
        return observation

    def simulate(
        self,
        state: TensorDict,
        actions: torch.Tensor,
        generator: torch.Generator | RunRowDraws | None = None,
    ) -> TensorDict:
        """The exact outcome of ``actions`` [N, A] from ``state`` [N] (see :meth:`state`),
        any N, without touching the envs: the same transition code as :meth:`step`.

        Slips and position noise are drawn from ``generator`` (a torch generator, or the
        :class:`~pavrl.streams.RunRowDraws` of the runs the N rows belong to; default: a
        fresh unseeded generator), never from the engine's own stream. Returns TensorDict [N]
        with ``observation``, ``reward`` (``instrumental``, ``cue``), ``terminated``,
        ``truncated`` and the next ``state``.
        """
        cell, steps, battery = state["cell"], state["steps"], state["battery"]
        n = cell.shape[0]
        lost = self._gps_lost_of(state)
        features = self._features_at(cell, lost)
        contribution = self._peb_and_contribution(cell, lost)[1]
        if generator is None:
            generator = torch.Generator(device=self.device)
        visited = state["visited"].clone() if self.visited is not None else None
        slipping = state.get("slipping") if self.config.slip_probability > 0 else None
        t = self._transition(
            cell, features, contribution, steps, battery, actions.long(), generator, visited, lost, slipping
        )
        dev = self.device
        next_state = {"cell": t["cell"], "steps": t["steps"], "battery": t["battery"]}
        if visited is not None:
            next_state["visited"] = visited
        if lost is not None:
            next_state["gps_lost"] = t["gps_lost"]
        if slipping is not None:
            next_state["slipping"] = slipping
        return _tensordict(
            {
                "observation": t["observation"],
                "reward": _tensordict({"instrumental": t["instrumental"], "cue": t["cue"]}, n, dev),
                "terminated": t["terminated"],
                "truncated": t["truncated"],
                "state": _tensordict(next_state, n, dev),
            },
            n,
            dev,
        )

    @property
    def positions(self) -> torch.Tensor:
        """True (x, y) of every agent, LongTensor [E, A, 2]."""
        local = self.cell % self.cells_per_map
        return torch.stack([local % self.width, local // self.width], dim=-1)

    def successor_observations(self) -> TensorDict:
        """What each agent would observe after each of its actions, the others staying.

        The one-step model of known kinematics: agent k's successor cell under action a is
        exact (a blocked move stays, like hovering), and its observation there is rendered
        from the map, with the arrival's cue events, the team PEB with k moved (and, with
        ``gps_reacquire_steps``, every agent's GPS-loss counter one step on), and the mean
        position estimate (no noise is drawn, so the env's random stream is untouched).

        Returns:
            TensorDict [E, 5, A]: entry (e, a, k) is agent k's observation after action a.
        """
        e, a, n = self.num_envs, self.num_agents, NUM_ACTIONS
        cell = self.cell
        successor = self._successor.view(-1, n)[cell]  # [E, A, 5]
        # Worlds (e, action, k): env e with agent k moved by the action: [E, 5, A(k), A].
        worlds = cell[:, None, None, :].expand(e, n, a, a).clone()
        mover = torch.arange(a, device=self.device)
        worlds[:, :, mover, mover] = successor.permute(0, 2, 1)
        flat = worlds.reshape(-1, a)
        features = self._gather_rows(self._cell_features, flat)
        lost = None
        if self.gps_lost is not None:
            # A step passes for every agent: the others' counters step on as they hover.
            now = self.gps_lost[:, None, None, :].expand(e, n, a, a).reshape(-1, a)
            lost = self._gps_lost_after(features, now)
            self._lose_fix_(features, lost)
        # Agent k's own features in its world, [E, 5, A].
        own = features.view(e, n, a, a, -1)[:, :, mover, mover]
        now = self._features[:, None, :, :]
        entered = own[..., _GATE : _GPS_DENIED + 1] > now[..., _GATE : _GPS_DENIED + 1]
        events = torch.cat([entered, own[..., _LOS : _LOS + 1] < 0.5], dim=-1)  # [E, 5, A, 3]
        # Only the mover observes its world; a blocked move leaves it where hovering does,
        # with the same observation.
        observer = mover.repeat(e * n)[:, None]  # [E*5*A, 1]
        observation = self._observe(
            flat,
            features,
            torch.zeros(e * n * a, 1, dtype=torch.bool, device=self.device),
            events.view(-1, 1, 3),
            self._peb_and_contribution(flat, lost)[0],
            (self.steps + 1).repeat_interleave(n * a),
            noise=False,
            battery=self.battery[:, None, :].expand(e, n, a).reshape(-1, 1),
            visited=self.visited,
            visit_rows=None
            if self.visited is None
            else torch.arange(e, device=self.device).repeat_interleave(n * a),
            observer=observer,
        )
        picked = {key: value.view(e, n, a, *value.shape[2:]) for key, value in observation.items()}
        if self.visited is not None:
            # The arrival: the mover's own cell, the patch centre, is visited once it is there.
            r = self.patch_size // 2
            picked["patch"][..., -1, r, r] = 1
        return TensorDict(picked, batch_size=[e, n, a], device=self.device)

    def state_dict(self) -> dict:
        """The engine's dynamic state (positions, counters, random stream)."""
        return {
            "cell": self.cell,
            "steps": self.steps,
            "features": self._features,
            "contribution": self._contribution,
            "battery": self.battery,
            "env_map": self.env_map,
            "next_site": self.next_site,
            "next_slipping": self.next_slipping,
            "slipping": self.slipping,
            **({"visited": self.visited} if self.visited is not None else {}),
            **({"gps_lost": self.gps_lost} if self.gps_lost is not None else {}),
            "generator": self.generator.get_state(),
            **({"noise_streams": self.noise_streams.state_dict()} if self.noise_streams else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s state; ValueError naming the entry when a saved tensor
        is not one of this engine's (its shape and dtype, fixed by the map, the env count and
        the options), before anything is changed."""
        current = self.state_dict()
        for key, value in state.items():
            mine = current.get(key)
            if isinstance(mine, torch.Tensor) and key != "generator":
                if (
                    not isinstance(value, torch.Tensor)
                    or value.shape != mine.shape
                    or value.dtype != mine.dtype
                ):
                    saved = (
                        f"{tuple(value.shape)} {value.dtype}"
                        if isinstance(value, torch.Tensor)
                        else repr(value)
                    )
                    raise ValueError(
                        f"the saved env state's {key} is {saved}, "
                        f"this engine's {tuple(mine.shape)} {mine.dtype}"
                    )
        self.cell = state["cell"].to(self.device)
        self.steps = state["steps"].to(self.device)
        self._features = state["features"].to(self.device)
        self._contribution = state["contribution"].to(self.device)
        self.battery = state["battery"].to(self.device)
        self.env_map = state.get("env_map", torch.zeros_like(self.env_map)).to(self.device)
        for key in ("next_site", "next_slipping", "slipping"):  # absent before the option
            setattr(self, key, state.get(key, torch.zeros_like(getattr(self, key))).to(self.device))
        for key, what, option in (
            ("visited", "visited cells", "observe_visits"),
            ("gps_lost", "GPS-loss counters", "gps_reacquire_steps"),
        ):
            if getattr(self, key) is None:
                continue
            if key not in state:
                raise ValueError(
                    f"the saved env state has no {what}: it was saved without env.task.{option}, "
                    "which this engine has"
                )
            setattr(self, key, state[key].to(self.device))
        self.generator.set_state(state["generator"])
        if self.noise_streams is not None:
            self.noise_streams.load_state_dict(state["noise_streams"])

    # ------------------------------------------------------------------ state
    @staticmethod
    def _gather_rows(table: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """``table[cell]`` for a (cells, k) table, as one contiguous-row gather."""
        return torch.index_select(table, 0, cell.reshape(-1)).view(*cell.shape, table.shape[-1])

    def _gps_lost_after(self, features: torch.Tensor, lost: torch.Tensor) -> torch.Tensor:
        """GPS-loss counters [N, A] of agents arriving where their cell ``features``
        [N, A, 9] are, from counters ``lost``: K + 1 in a GPS-denied cell, else one less."""
        denied = features[..., _GPS_DENIED] > 0.5
        return torch.where(denied, self.config.gps_reacquire_steps + 1, (lost - 1).clamp(min=0))

    def _lose_fix_(self, features: torch.Tensor, lost: torch.Tensor) -> None:
        """In place: the agents whose counter ``lost`` is > 0 observe no GPS and carry the
        GPS-denied position error (their cell's own values where it is GPS-denied)."""
        no_fix = lost > 0
        features[..., _GPS_AVAILABLE].masked_fill_(no_fix, 0.0)
        features[..., _POSITION_STD].masked_fill_(no_fix, self._no_fix_std)

    def _features_at(self, cell: torch.Tensor, lost: torch.Tensor | None) -> torch.Tensor:
        """Features [N, A, 9] of agents in ``cell`` [N, A] with GPS-loss counters ``lost``
        (None: without ``gps_reacquire_steps``)."""
        features = self._gather_rows(self._cell_features, cell)
        if lost is not None:
            self._lose_fix_(features, lost)
        return features

    def _gps_lost_of(self, state: TensorDict) -> torch.Tensor | None:
        """The GPS-loss counters of ``state`` (as right after a reset where it has none;
        None without ``gps_reacquire_steps``)."""
        if self.gps_lost is None:
            return None
        lost = state.get("gps_lost")
        if lost is None:
            cell = state["cell"]
            lost = self._gps_lost_after(self._gather_rows(self._cell_features, cell), torch.zeros_like(cell))
        return lost

    def _reset_state(self, env_mask: torch.Tensor) -> None:
        # Each env that restarts slips or not as set for it, and plays the site set for it.
        self.slipping = torch.where(env_mask, self.next_slipping, self.slipping)
        if self.num_sites:
            self.env_map = torch.where(env_mask, self.next_site, self.env_map)
        elif len(self.maps) > 1:
            # Each env that restarts draws its next map (from its own stream where it has one).
            rows = env_mask.nonzero().squeeze(-1)
            if self.noise_streams is not None:
                draw = (self.noise_streams.uniform((1,), rows)[:, 0] * len(self.maps)).long()
            else:
                draw = torch.randint(
                    len(self.maps), (rows.numel(),), generator=self.generator, device=self.device
                )
            self.env_map = self.env_map.index_put((rows,), draw)
        self.battery = torch.where(env_mask[:, None], torch.ones_like(self.battery), self.battery)
        self.cell = torch.where(env_mask[:, None], self._start_cells[self.env_map], self.cell)
        self.steps = torch.where(env_mask, torch.zeros_like(self.steps), self.steps)
        self._features = self._gather_rows(self._cell_features, self.cell)
        if self.gps_lost is not None:
            fresh = self._gps_lost_after(self._features, torch.zeros_like(self.gps_lost))
            self.gps_lost = torch.where(env_mask[:, None], fresh, self.gps_lost)
            self._lose_fix_(self._features, self.gps_lost)
        contribution = self._peb_and_contribution(self.cell, self.gps_lost)[1]
        self._contribution = torch.where(env_mask[:, None], contribution, self._contribution)
        if self.visited is not None:
            # Forget the finished episodes' visits; the start cells are visited.
            rows = env_mask.nonzero().squeeze(-1)
            self.visited[rows] = 0
            self.visited[rows[:, None], self._visit_cell[self.cell[rows]]] = 1

    def _no_events(self, num_envs: int) -> tuple[torch.Tensor, torch.Tensor]:
        events = torch.zeros(num_envs, self.num_agents, 3, dtype=torch.bool, device=self.device)
        return events[..., 0], events

    def _first_observation(self, rows: torch.Tensor) -> tuple[TensorDict, torch.Tensor]:
        """Observation and PEB of envs ``rows`` right after their reset."""
        cell = self.cell[rows]
        peb = self._peb_and_contribution(cell, None if self.gps_lost is None else self.gps_lost[rows])[0]
        observation = self._observe(
            cell,
            self._features[rows],
            *self._no_events(rows.numel()),
            peb,
            self.steps[rows],
            battery=self.battery[rows],
            rows=rows,
            visited=self.visited,
            visit_rows=rows,
        )
        return observation, peb

    # ------------------------------------------------------------------ dynamics
    def _transition(
        self,
        cell: torch.Tensor,
        prev_features: torch.Tensor,
        prev_contribution: torch.Tensor,
        steps: torch.Tensor,
        battery: torch.Tensor,
        actions: torch.Tensor,
        generator: torch.Generator | None = None,
        visited: torch.Tensor | None = None,
        gps_lost: torch.Tensor | None = None,
        slipping: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """One step of N envs from the given state (no env state is read or written, except
        ``visited``, the N envs' visit grids, which are updated in place; ``gps_lost``: the
        GPS-loss counters [N, A], None without ``gps_reacquire_steps``; ``slipping`` [N]:
        whose moves may slip): moves, battery, cue events, rewards, termination and the
        next observation."""
        cfg = self.config
        if self.has_battery:
            # An empty battery only allows hovering; every step drains it.
            actions = torch.where(battery > 0, actions, torch.full_like(actions, HOVER))
            drain = torch.where(actions == HOVER, cfg.battery_hover_drain, 1.0)
            battery = (battery - drain / cfg.battery_capacity).clamp_(min=0.0)
        if slipping is not None and self.config.slip_probability > 0:
            actions = self._slip(actions, slipping, generator)
        cell, collided = self._move(cell, actions)
        # The move that happened: the action after a slip, or hovering where it was blocked.
        executed = torch.where(collided, torch.full_like(actions, HOVER), actions)
        features = self._gather_rows(self._cell_features, cell)  # [N, A, 9]
        if gps_lost is not None:
            gps_lost = self._gps_lost_after(features, gps_lost)
            self._lose_fix_(features, gps_lost)
        steps = steps + 1
        new_cell = None
        if visited is not None:
            # Agents stand in distinct cells, so no two of a team enter one cell at once.
            where = self._visit_cell[cell]  # [N, A]
            new_cell = visited.gather(1, where) == 0
            visited.scatter_(1, where, 1)

        # Flags are 0/1, so "entered" is new > old.
        entered = features[..., _GATE : _GPS_DENIED + 1] > prev_features[..., _GATE : _GPS_DENIED + 1]
        events = torch.cat([entered, features[..., _LOS : _LOS + 1] < 0.5], dim=-1)
        cue_reward = events.float() @ self._cue_values

        peb, contribution = self._peb_and_contribution(cell, gps_lost)
        success = peb <= cfg.peb_threshold_m
        instrumental = (
            (cfg.snr_progress_weight / 10.0) * (features[..., _SNR_DB] - prev_features[..., _SNR_DB])
            + cfg.contribution_weight * (contribution - prev_contribution)
            - cfg.collision_penalty * collided.float()
            + (cfg.success_bonus * success.float() - cfg.step_penalty)[:, None]
        )
        if new_cell is not None and cfg.new_cell_reward:
            instrumental = instrumental + cfg.new_cell_reward * new_cell.float()
        if cfg.no_fix_step_cost:
            instrumental = instrumental - cfg.no_fix_step_cost * (features[..., _GPS_AVAILABLE] < 0.5).float()
        terminated = success
        truncated = (steps >= cfg.max_steps) & ~terminated
        observation = self._observe(
            cell,
            features,
            collided,
            events,
            peb,
            steps,
            battery=battery,
            generator=generator,
            visited=visited,
        )
        return {
            "cell": cell,
            "features": features,
            "contribution": contribution,
            "steps": steps,
            "battery": battery,
            "gps_lost": gps_lost,
            "collided": collided,
            "executed": executed,
            "events": events,
            "peb": peb,
            "instrumental": instrumental,
            "cue": cue_reward,
            "terminated": terminated,
            "truncated": truncated,
            "observation": observation,
        }

    def _slip(
        self, actions: torch.Tensor, slipping: torch.Tensor, generator: torch.Generator | None
    ) -> torch.Tensor:
        """``actions`` [N, A] after slips: in the envs of ``slipping`` [N], with probability
        ``slip_probability`` a move becomes one of its two sideways moves or hovering."""
        n, a = actions.shape
        if isinstance(generator, RunRowDraws):
            draw = generator.uniform((a,)).float()
        elif generator is None and self.noise_streams is not None and n == self.num_envs:
            draw = self.noise_streams.uniform((a,)).float()
        else:
            draw = torch.rand(n, a, generator=generator or self.generator, device=self.device)
        p = self.config.slip_probability
        slips = slipping[:, None] & (draw < p) & (actions != HOVER)
        choice = (draw / p * 3).long().clamp_(max=2)  # uniform over the 3 outcomes where it slips
        return torch.where(slips, self._slips[actions, choice], actions)

    def _move(self, cell: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Resolve moves: walls and the map edge block; conflicting agents stay.

        Returns the new cells [E, A] and which agents collided [E, A].
        """
        index = (cell * NUM_ACTIONS + actions).view(-1)
        target = torch.index_select(self._successor, 0, index).view_as(cell)
        collided = torch.index_select(self._blocked, 0, index).view_as(cell)
        moving = target != cell
        # Two agents wanting one cell (a staying agent "wants" its own), or two agents
        # swapping, both stay. A stop can block the agent behind, so repeat: at most one
        # round per agent, usually none. Pairs are rows of [A*(A-1), E] tensors.
        pi, pj = self._pair_i, self._pair_j
        cell_t = cell.T.contiguous()
        cell_i, cell_j = cell_t.index_select(0, pi), cell_t.index_select(0, pj)
        num_envs = cell.shape[0]
        for _ in range(self.num_agents):
            target_t = target.T.contiguous()
            target_i, target_j = target_t.index_select(0, pi), target_t.index_select(0, pj)
            clash = (target_i == target_j) | ((target_i == cell_j) & (target_j == cell_i))
            conflict = moving & clash.view(self.num_agents, self.num_agents - 1, num_envs).any(1).T
            if not bool(conflict.any()):
                break
            moving = moving & ~conflict
            collided = collided | conflict
            target = torch.where(moving, target, cell)
        return target, collided

    def _peb_and_contribution(
        self, cell: torch.Tensor, gps_lost: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Team PEB [E] in metres and each agent's contribution c_i [E, A], of agents in
        ``cell`` [E, A] (an agent whose GPS-loss counter in ``gps_lost`` is > 0 ranges with
        the GPS-denied position error).

        c_i = clip(log PEB_without_i - log PEB, 0, contribution_clip).
        """
        flat = cell.reshape(-1)
        per_agent = torch.index_select(self._fisher, 1, flat).view(3, *cell.shape)
        if gps_lost is not None:
            no_fix = torch.index_select(self._fisher_no_fix, 1, flat).view(3, *cell.shape)
            per_agent = torch.where(gps_lost > 0, no_fix, per_agent)
        team = per_agent.sum(dim=-1, keepdim=True)  # [3, E, 1], float64
        # Column 0: the team; column 1 + i: the team without agent i.
        fisher = torch.cat([team, team - per_agent], dim=-1)  # [3, E, 1 + A]
        peb = peb_from_information(fisher[0], fisher[1], fisher[2], self.config.radio.max_peb_m)
        log_peb = torch.log(peb).float()
        contribution = (log_peb[:, 1:] - log_peb[:, :1]).clamp_(0.0, self.config.contribution_clip)
        return peb[:, 0].float(), contribution

    # ------------------------------------------------------------------ observations
    def _observe(
        self,
        cell: torch.Tensor,
        features: torch.Tensor,
        collided: torch.Tensor,
        events: torch.Tensor,
        peb: torch.Tensor,
        steps: torch.Tensor,
        noise: bool = True,
        battery: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        rows: torch.Tensor | None = None,
        visited: torch.Tensor | None = None,
        visit_rows: torch.Tensor | None = None,
        observer: torch.Tensor | None = None,
    ) -> TensorDict:
        """Observations of N envs whose agents stand in ``cell`` [N, A] (``features`` [N, A, 9]).

        ``observer`` [N, O] (long): which agents of each env observe (all if None, O = A);
        ``collided`` [N, O], ``events`` [N, O, 3] and ``battery`` [N, O] are theirs, and the
        result is [N, O]. ``rows``: which of the engine's envs they are (all if None), for
        per-env noise streams; ``visited``: visit grids [V, G] (with ``observe_visits``), the N
        envs' own or, where ``visit_rows`` [N] is given, row ``visit_rows[n]`` of them."""
        num_envs = cell.shape[0]
        p, r = self.patch_size, self.patch_size // 2
        every_agent = observer is None
        if every_agent:
            observer, own_cell, own = self._every_agent, cell, features
            one_hot = self._agent_one_hot
        else:
            own_cell = cell.gather(1, observer)
            own = features.gather(1, observer[..., None].expand(-1, -1, features.shape[-1]))
            one_hot = self._agent_one_hot[observer]
        num_observers = own_cell.shape[1]
        flat = own_cell.reshape(-1)
        if self._patch_table is not None:
            patch = torch.index_select(self._patch_table, 0, flat)  # [N*O, 4, P, P]
        else:
            patch = torch.index_select(self._patch_view, 0, self._patch_top_left[flat])
        # Other agents: agent j at offset (dx, dy) from observer o is a one in o's agent
        # channel (patch row r - dy, column r + dx); agents stand in distinct cells, so
        # plain assignment is exact. Offsets [N, O, A, 2].
        offset = features[:, None, :, _X : _Y + 1].long() - own[:, :, None, _X : _Y + 1].long()
        others = observer[..., None] != self._every_agent  # [N or 1, O, A]
        seen = (offset.abs().amax(dim=-1) <= r) & others
        if every_agent and num_envs <= self.num_envs:
            centres = self._every_agent_centres[:num_envs]
        else:
            centres = self._channel_centres(num_envs, num_observers)
        where = centres - offset[..., 1] * p + offset[..., 0]
        patch.view(-1)[where[seen]] = 1
        patch = patch.view(num_envs, num_observers, 4, p, p)
        if visited is not None:
            if visit_rows is None:
                visit_rows = torch.arange(num_envs, device=self.device)
            corner = self._visit_top_left[own_cell] + (visit_rows * visited.shape[1])[:, None]  # [N, O]
            # The window operand first, and index_select rather than advanced indexing: on the
            # CPU each is about 10x faster for these shapes (bench/env_throughput.py --successors).
            window = self._visit_window + corner[..., None]  # [N, O, P*P], flat in visited
            seen_cells = torch.index_select(visited.reshape(-1), 0, window.view(-1))
            patch = torch.cat([patch, seen_cells.view(num_envs, num_observers, 1, p, p)], dim=2)

        position = own[..., _X : _Y + 1]
        if noise:
            if isinstance(generator, RunRowDraws):
                draw = generator.normal((num_observers, 2))
            elif generator is None and self.noise_streams is not None:
                draw = self.noise_streams.normal((num_observers, 2), rows)
            else:
                draw = torch.randn(
                    num_envs, num_observers, 2, generator=generator or self.generator, device=self.device
                )
            position = position + draw * own[..., _POSITION_STD, None]
        # Written column block by column block into one buffer (cheaper than a cat).
        vector = torch.empty(num_envs, num_observers, self.num_vector_features, device=self.device)
        size = self._map_size if self._map_size.dim() == 1 else self._map_size[own_cell // self.cells_per_map]
        torch.div(position, size, out=vector[..., POSITION_COLUMNS])
        vector[..., _SNR_COLUMN : _GPS_COLUMN + 1] = own[..., : _GPS_AVAILABLE + 1]  # SNR, LOS, GPS
        vector[..., CUE_COLUMNS] = events
        vector[..., COLLIDED_COLUMN] = collided
        vector[..., _PEB_COLUMN] = (torch.log10(peb) / 3.0)[:, None]
        vector[..., _TIME_COLUMN] = (steps.float() / self.config.max_steps)[:, None]
        vector[..., _AGENT_ID_COLUMNS] = one_hot
        if self.has_battery:
            vector[..., BATTERY_COLUMN] = battery
        if self._goal_columns is not None:  # the site played: the map of the agent's cell
            site = own_cell // self.cells_per_map
            vector[..., self._goal_columns] = torch.nn.functional.one_hot(site, self.num_sites).float()
        return _tensordict({"patch": patch, "vector": vector}, num_envs, self.device)

    def _info(
        self,
        features: torch.Tensor,
        collided: torch.Tensor,
        events: torch.Tensor,
        peb: torch.Tensor,
        executed: torch.Tensor | None,
    ) -> TensorDict:
        """The info of envs after a step (``executed``: the moves made) or a reset (None:
        every agent hovered into its start)."""
        if executed is None:
            executed = torch.full_like(collided, HOVER, dtype=torch.long)
        # self.steps is replaced, never modified in place, so it needs no copy.
        return _tensordict(
            {
                "peb": peb,
                "success": peb <= self.config.peb_threshold_m,
                "steps": self.steps,
                "position": features[..., _X : _Y + 1].long(),
                "los": features[..., _LOS] > 0.5,
                "gps_denied": features[..., _GPS_DENIED] > 0.5,
                "no_fix": features[..., _GPS_AVAILABLE] < 0.5,
                "collision": collided,
                "executed_move": executed,
                "cue_events": events,
                "map_index": self.env_map,
            },
            self.num_envs,
            self.device,
        )
