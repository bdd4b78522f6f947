"""The oracle bound: the fewest team steps in which any team could localize the target.

With full knowledge of the map and the radio model. After t steps agent i can stand only
in cells within path distance t of its start (it moves at most one cell a step and may
hover), and the team's Fisher information is the sum of the agents' (radio.py). So the
mission cannot succeed before the smallest t for which some choice of cells, one per agent
within reach, has team PEB <= the threshold. :func:`oracle_bound` finds that t exactly, by
an exhaustive branch and bound over the agents' reachable cells:

* an agent's cells whose information another reachable cell dominates (J_a - J_b positive
  semidefinite) are dropped: the PEB sqrt(tr J^-1) can only fall as information is added;
* a partial team (agents 1..k placed, information J) is dropped when even the most the
  others could add cannot reach the threshold: each agent's information is rank one (a
  range along the bearing), so J_i <= tr(J_i) I and the team's J <= J + (sum of the others'
  largest traces) I, whose PEB bounds every completion from below; and since tr(J^-1) is
  convex, so does its tangent plane at any anchor, taken at a few Frank-Wolfe anchors that
  move towards the best completion (on the generated 32 x 32 map they are what lets the
  search finish: bench/oracle_search.py);
* the search is depth first over blocks of partial teams, so its memory is bounded on any
  map, and over the steps it grows them by a quarter and then bisects (feasibility only
  grows with the steps).

Nothing is sampled, so the answer is exact for the relaxed problem in which agents may
share a cell: ``steps`` is a proven lower bound on every policy's steps to mission. It is
also played out: the team walks shortest paths to the cells found
(:class:`~pavrl.envs.policies.ShortestPathPolicy`) in the real engine, collisions included,
and ``achieved_steps`` is when that play localized the target (equal to ``steps`` when the
bound is tight, so it is the exact optimum).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.geometry import distance_field
from pavrl.envs.maps import GridMap, map_from_spec
from pavrl.envs.radio import cell_tables
from pavrl.files import atomic_write_text

#: Dominance tests are done in chunks of this many candidates (memory: chunk x n x 3 doubles).
_CHUNK = 2048
#: Seconds :func:`oracle_record` gives the exact search by default before it reports the
#: bound as not computed (with the steps it proved): its time grows steeply with the map
#: (20 s on 256 x 256, 8 minutes on 512 x 512 here).
ORACLE_TIME_LIMIT_S = 1800.0


class OracleTimeLimit(RuntimeError):
    """The exact search ran past its time limit; ``at_least``: the steps it had proven."""

    def __init__(self, message: str = "", at_least: int | None = None) -> None:
        super().__init__(message)
        self.at_least = at_least


@dataclass(frozen=True)
class OracleBound:
    """The oracle's answer for one map."""

    #: Fewest team steps after which some reachable configuration has PEB <= the threshold
    #: (a lower bound on every policy's steps to mission); None if none within max_steps.
    steps: int | None
    #: A configuration that reaches the threshold at that step, (x, y) per agent.
    cells: tuple[tuple[int, int], ...]
    #: Its team PEB, metres (<= the threshold).
    peb_m: float
    #: Steps to mission of the team walking shortest paths to ``cells`` in the engine (None:
    #: that play did not succeed within max_steps).
    achieved_steps: int | None

    @property
    def tight(self) -> bool:
        """Whether the bound is reached by a real play (so it is the exact optimum)."""
        return self.steps is not None and self.achieved_steps == self.steps


def undominated(information: torch.Tensor) -> torch.Tensor:
    """Indices of the rows of ``information`` [n, 3] (J_xx, J_xy, J_yy) that no other row
    dominates in the positive semidefinite order (of equal rows, the first is kept)."""
    # Zero rows (cells out of radio reach) are dominated by any nonzero row: dropping them
    # first shrinks the quadratic test below, often several times over.
    nonzero = information.ne(0).any(dim=-1).nonzero().squeeze(-1)
    if len(nonzero) == 0:
        return torch.zeros(min(1, information.shape[0]), dtype=torch.long)
    if len(nonzero) < information.shape[0]:
        return nonzero[undominated(information[nonzero])]
    n = information.shape[0]
    keep = torch.ones(n, dtype=torch.bool)
    index = torch.arange(n)
    for start in range(0, n, _CHUNK):
        rows = information[start : start + _CHUNK]
        d = information[None, :, :] - rows[:, None, :]  # d[r, o] = J_o - J_r
        psd = (d[..., 0] >= 0) & (d[..., 2] >= 0) & (d[..., 0] * d[..., 2] >= d[..., 1] ** 2)
        equal = (d == 0).all(dim=-1)
        # Row r is dominated by o if J_o - J_r is PSD and nonzero, or equal and o comes first.
        beaten = psd & (~equal | (index[None, :] < index[start : start + _CHUNK, None]))
        keep[start : start + _CHUNK] = ~beaten.any(dim=1)
    return keep.nonzero().squeeze(-1)


def _peb_squared(information: torch.Tensor) -> torch.Tensor:
    """tr(J^-1) of [..., 3] packed (J_xx, J_xy, J_yy); inf where J is singular."""
    a, b, c = information.unbind(-1)
    det = a * c - b * b
    return torch.where(det > 1e-12 * (a + c) ** 2, (a + c) / det.clamp_min(1e-300), torch.inf)


def _completion_bound(
    partial: torch.Tensor,
    later: list[tuple[torch.Tensor, torch.Tensor]],
    largest: torch.Tensor,
    limit: float = math.inf,
) -> torch.Tensor:
    """A lower bound [N] on tr((J + X)^-1) over every completion X (one cell of each later
    agent) of the partial teams J = ``partial`` [N, 3]; tr(J^-1) when none are left.

    The largest of several valid bounds: (i) X <= (sum of the later agents' largest traces) I;
    (ii) f(X) = tr((J + X)^-1) is convex, so f(X) >= f(X0) - <G, X - X0> with G = (J + X0)^-2
    for any anchor X0, and max over X of <G, X> splits into a max per agent (X is a sum over
    agents). The first anchor is isotropic (half the largest traces); each next one moves
    towards the completion that maximized <G, X> (Frank-Wolfe steps), so the tangent bound
    approaches the minimum of f over the completions' convex hull. Rows whose cheap bound
    (i) already exceeds ``limit`` skip the tangents.
    """
    if not later:
        return _peb_squared(partial)
    total = largest.sum()
    optimistic = partial.clone()
    optimistic[:, 0] += total
    optimistic[:, 2] += total
    bound = _peb_squared(optimistic)
    open_rows = (bound <= limit).nonzero().squeeze(-1)
    # Rows per block: the products with each later agent's cells stay near 2^22 doubles.
    for block in open_rows.split(max(1, 2**22 // max(len(info) for _, info in later))):
        bound[block] = torch.maximum(bound[block], _tangent_bound(partial[block], later, total))
    return bound


#: Anchors of the tangent bound per partial team (module doc of _completion_bound).
_TANGENT_ANCHORS = 3


def _tangent_bound(
    partial: torch.Tensor, later: list[tuple[torch.Tensor, torch.Tensor]], total
) -> torch.Tensor:
    """The best tangent bound (ii) of :func:`_completion_bound` over its anchors."""
    anchor = torch.zeros_like(partial)  # X0, packed like J
    anchor[:, 0] = total / 2
    anchor[:, 2] = total / 2
    scale = partial.new_tensor([1.0, 2.0, 1.0])  # <G, J> = Gxx Jxx + 2 Gxy Jxy + Gyy Jyy
    best = torch.full((partial.shape[0],), -torch.inf, dtype=partial.dtype)
    for iteration in range(_TANGENT_ANCHORS):
        a, b, c = (partial + anchor).unbind(-1)
        det = a * c - b * b
        ia, ib, ic = c / det, -b / det, a / det  # (J + X0)^-1
        gradient = torch.stack([ia * ia + ib * ib, ib * (ia + ic), ib * ib + ic * ic], dim=-1)
        weights = gradient * scale
        gains = [(weights @ info.T).max(dim=1) for _, info in later]
        gain = sum(g.values for g in gains)
        tangent = (ia + ic) - gain + (weights * anchor).sum(-1)
        best = torch.maximum(best, torch.nan_to_num(tangent, nan=-torch.inf))
        if iteration + 1 < _TANGENT_ANCHORS:
            maximizer = sum(info[g.indices] for (_, info), g in zip(later, gains, strict=True))
            step = 2.0 / (iteration + 3)
            anchor = anchor + step * (maximizer - anchor)
    return best


def best_configuration(
    candidates: list[torch.Tensor],
    fisher: torch.Tensor,
    peb_threshold_m: float,
    first: bool = False,
    deadline: float = math.inf,
) -> tuple[float, torch.Tensor] | None:
    """A configuration (one cell per agent from ``candidates``, cell indices) with team PEB
    <= ``peb_threshold_m``: the one of smallest PEB, or with ``first`` the first one found;
    None if provably none exists. ``fisher``: per-cell information [cells, 3], 1/m^2.

    A depth-first branch and bound over the agents, in blocks of partial teams (so memory is
    bounded whatever the map), most promising blocks first; the best PEB found so far
    tightens the bound. Raises :class:`OracleTimeLimit` past ``deadline``
    (``time.monotonic()`` seconds).
    """
    sets = []
    for cells in candidates:
        info = fisher[cells]
        keep = undominated(info)
        sets.append((cells[keep], info[keep]))
    # The most information each agent could add, as a multiple of the identity.
    largest = torch.stack([info[:, 0].add(info[:, 2]).max() for _, info in sets])
    incumbent: dict = {"limit": peb_threshold_m**2, "chosen": None}

    def search(k: int, total: torch.Tensor, chosen: torch.Tensor) -> bool:
        """Complete the partial teams ``total`` [N, 3] (cells ``chosen`` [N, k]) from agent
        k on; True once a configuration is found and ``first`` asks for no more."""
        cells, info = sets[k]
        later = sets[k + 1 :]
        step = max(1, 2**21 // len(cells))  # partial teams per block: 2^21 rows once grown
        for start in range(0, total.shape[0], step):
            if time.monotonic() > deadline:
                raise OracleTimeLimit
            part = (total[start : start + step, None, :] + info[None, :, :]).reshape(-1, 3)
            bound = _completion_bound(part, later, largest[k + 1 :], incumbent["limit"])
            alive = (bound <= incumbent["limit"]).nonzero().squeeze(-1)
            if len(alive) == 0:
                continue
            rows = torch.cat([chosen[start + alive // len(cells)], cells[alive % len(cells), None]], dim=1)
            part = part[alive]
            if not later:
                peb_squared = _peb_squared(part)
                best = int(torch.argmin(peb_squared))
                if peb_squared[best] <= incumbent["limit"]:
                    incumbent.update(limit=float(peb_squared[best]), chosen=rows[best])
                    if first:
                        return True
                continue
            if len(part) <= 4 * _CHUNK:
                keep = undominated(part)
                part, rows, bound = part[keep], rows[keep], bound[alive][keep]
            else:
                bound = bound[alive]
            # Most promising first, so the incumbent falls sooner; a search for the first
            # configuration descends in small blocks to reach one soon.
            order = torch.argsort(bound)
            for block in order.split(64 if first else 4 * _CHUNK):
                if search(k + 1, part[block], rows[block]):
                    return True
        return False

    search(0, torch.zeros(1, 3, dtype=fisher.dtype), torch.zeros(1, 0, dtype=torch.long))
    if incumbent["chosen"] is None:
        return None
    return math.sqrt(incumbent["limit"]), incumbent["chosen"]


def step_probe(
    grid_map: GridMap, config: LocalizationConfig, first: bool = True, deadline: float = math.inf
) -> Callable[[int], tuple[float, torch.Tensor] | None]:
    """A function of the steps t: :func:`best_configuration` over the cells each agent can
    reach from its start within t steps (None: no team localizes the target within t)."""
    fisher = torch.from_numpy(cell_tables(grid_map, config.radio).fisher.reshape(-1, 3))
    distances = [torch.from_numpy(distance_field(grid_map.free, [s]).ravel()) for s in grid_map.starts]

    def probe(steps: int) -> tuple[float, torch.Tensor] | None:
        reachable = [((d >= 0) & (d <= steps)).nonzero().squeeze(-1) for d in distances]
        return best_configuration(reachable, fisher, config.peb_threshold_m, first=first, deadline=deadline)

    return probe


def oracle_bound(
    grid_map: GridMap,
    config: LocalizationConfig | None = None,
    max_steps: int | None = None,
    time_limit_s: float = math.inf,
) -> OracleBound:
    """Fewest team steps to PEB <= ``config.peb_threshold_m`` from the starts (see module doc).

    Feasibility only grows with the steps, so the steps are searched by growing them a
    quarter at a time until a configuration is found, then by bisection. ``cells`` is the
    first configuration the search finds at the answer (the most promising by its bounds),
    not the one of least PEB: on some maps millions of configurations reach the threshold
    there, and ranking them all took longer than the rest of the search. Raises
    :class:`OracleTimeLimit`, with the steps proven so far, when the search takes more than
    ``time_limit_s`` seconds.
    """
    from pavrl.envs.engine import BatchedLocalization
    from pavrl.envs.policies import ShortestPathPolicy

    config = config or LocalizationConfig()
    max_steps = config.max_steps if max_steps is None else max_steps
    configuration = step_probe(grid_map, config, first=True, deadline=time.monotonic() + time_limit_s)
    width = grid_map.width
    infeasible, feasible = 0, None  # largest steps proven infeasible; smallest found feasible
    try:
        probe = 1
        while feasible is None and infeasible < max_steps:
            found = configuration(probe)
            if found is None:
                infeasible = probe
                probe = min(max_steps, max(probe + 1, probe * 5 // 4))
            else:
                feasible, (peb, cells) = probe, found
        if feasible is None:
            return OracleBound(None, (), float("nan"), None)
        while feasible - infeasible > 1:
            probe = (infeasible + feasible) // 2
            found = configuration(probe)
            if found is None:
                infeasible = probe
            else:
                feasible, (peb, cells) = probe, found
    except OracleTimeLimit:
        raise OracleTimeLimit(
            f"the exact search took more than {time_limit_s:g} s; it proved that no team "
            f"localizes the target in fewer than {infeasible + 1} steps",
            at_least=infeasible + 1,
        ) from None
    goals = [(int(c) % width, int(c) // width) for c in cells]
    achieved = None
    if len(set(goals)) == len(goals):
        engine = BatchedLocalization(grid_map, num_envs=1, config=config, auto_reset=False)
        engine.reset()
        policy = ShortestPathPolicy(grid_map, goals=goals)
        for t in range(1, max_steps + 1):
            out = engine.step(policy(engine.cell))
            if bool(out["next", "terminated"][0]):
                achieved = t
                break
            if bool(out["next", "truncated"][0]):
                break
    return OracleBound(feasible, tuple(goals), peb, achieved)


#: The task options a bound and its play depend on; rewards and observations change neither.
BOUND_OPTIONS = ("radio", "peb_threshold_m", "max_steps", "battery_capacity", "battery_hover_drain")


def bound_options(config: LocalizationConfig) -> dict:
    """The options of ``config`` that :func:`oracle_bound` reads (:data:`BOUND_OPTIONS`, and
    ``gps_reacquire_steps``, which slows the play, where it is on: absent at 0, so that the
    bounds cached before the option keep their keys)."""
    options = {name: getattr(config, name) for name in BOUND_OPTIONS}
    if config.gps_reacquire_steps:
        options["gps_reacquire_steps"] = config.gps_reacquire_steps
    return options


def oracle_record(
    map_spec: str,
    config: LocalizationConfig,
    cache_file: str | os.PathLike | None = None,
    time_limit_s: float = ORACLE_TIME_LIMIT_S,
) -> dict:
    """:func:`oracle_bound` of map ``map_spec`` under ``config`` as a JSON-ready dict:
    ``steps``, ``achieved_steps``, ``tight``, ``cells`` and ``peb_m``; or, where the exact
    search ran past ``time_limit_s`` seconds, ``steps`` None, a ``note`` and ``at_least``
    (the steps it had proven: no team localizes the target in fewer).

    With ``cache_file`` the answer is read from that JSON file when it holds one for this
    map's layout and this task's :func:`bound_options` (and, for a search that was
    stopped, a time limit at least as long), and added to it otherwise: studies ask for
    the same bounds at every aggregation.
    """
    grid_map = map_from_spec(map_spec)
    # Caches written before 2026-12-17 are keyed by the whole task, as its repr read before
    # the visit options existed.
    earlier_task = repr(config).replace(", observe_visits=False, new_cell_reward=0.0", "")
    key, earlier_key = (
        f"{map_spec} {hashlib.sha1((grid_map.to_text() + task).encode()).hexdigest()[:16]}"
        for task in (repr(bound_options(config)), earlier_task)
    )
    cache: dict = {}
    if cache_file is not None and Path(cache_file).is_file():
        try:
            cache = json.loads(Path(cache_file).read_text())
        except json.JSONDecodeError:
            cache = {}  # a damaged cache is recomputed, never trusted
        cached = cache.get(key, cache.get(earlier_key))
        if cached is not None and (
            cached["steps"] is not None or cached.get("time_limit_s", 0) >= time_limit_s
        ):
            return cached
    try:
        bound = oracle_bound(grid_map, config, time_limit_s=time_limit_s)
    except OracleTimeLimit as error:
        record = {
            "map": map_spec,
            "steps": None,
            "at_least": error.at_least,
            "time_limit_s": time_limit_s,
            "note": f"not computed: {error}",
        }
    else:
        record = {
            "map": map_spec,
            "steps": bound.steps,
            "achieved_steps": bound.achieved_steps,
            "tight": bound.tight,
            "cells": [list(c) for c in bound.cells],
            "peb_m": bound.peb_m,
        }
    if cache_file is not None:
        cache[key] = record
        Path(cache_file).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(cache_file, json.dumps(cache, indent=1) + "\n")
    return record


def paper_trajectories() -> dict[str, list[list[tuple[int, int]]]] | None:
    """The paper's final greedy trajectories on its map, per condition ("instrumental_only",
    "pavlovian"): (x, y) per agent and step (configs/maps/paper_trajectories.json)."""
    import json

    from pavrl.envs.maps import maps_dir

    path = maps_dir() / "paper_trajectories.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text())["trajectories_xy"]
    return {name: [[tuple(p) for p in agent] for agent in team] for name, team in data.items()}
