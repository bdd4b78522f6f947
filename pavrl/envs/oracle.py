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
  largest traces) I, whose PEB bounds every completion from below.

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
import os
from dataclasses import dataclass
from pathlib import Path

import torch

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.geometry import distance_field
from pavrl.envs.maps import GridMap, map_from_spec
from pavrl.envs.radio import cell_tables

#: Dominance tests are done in chunks of this many candidates (memory: chunk x n x 3 doubles).
_CHUNK = 2048
#: The search gives up (OracleSearchTooLarge) when more partial teams than this survive the
#: bounds: open maps far bigger than the paper's (issue 6) need a smarter search.
MAX_PARTIAL_TEAMS = 5_000_000


class OracleSearchTooLarge(RuntimeError):
    """The exact search would need more partial teams than MAX_PARTIAL_TEAMS."""


@dataclass(frozen=True)
class OracleBound:
    """The oracle's answer for one map."""

    #: Fewest team steps after which some reachable configuration has PEB <= the threshold
    #: (a lower bound on every policy's steps to mission); None if none within max_steps.
    steps: int | None
    #: One best configuration at that step, (x, y) per agent.
    cells: tuple[tuple[int, int], ...]
    #: Its team PEB, metres.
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
    partial: torch.Tensor, later: list[tuple[torch.Tensor, torch.Tensor]], largest: torch.Tensor
) -> torch.Tensor:
    """A lower bound [N] on tr((J + X)^-1) over every completion X (one cell of each later
    agent) of the partial teams J = ``partial`` [N, 3]; tr(J^-1) when none are left.

    Two valid bounds, the larger kept: (i) X <= (sum of the later agents' largest traces) I;
    (ii) f(X) = tr((J + X)^-1) is convex, so f(X) >= f(X0) - <G, X - X0> with G = (J + X0)^-2,
    and max over X of <G, X> splits into a max per agent (X is a sum over agents).
    """
    if not later:
        return _peb_squared(partial)
    total = largest.sum()
    optimistic = partial.clone()
    optimistic[:, 0] += total
    optimistic[:, 2] += total
    identity_bound = _peb_squared(optimistic)
    anchor = partial.clone()  # J + X0 with X0 = half the largest traces, isotropic
    anchor[:, 0] += total / 2
    anchor[:, 2] += total / 2
    a, b, c = anchor.unbind(-1)
    det = a * c - b * b
    inv = torch.stack([c / det, -b / det, a / det], dim=-1)  # (J + X0)^-1
    ia, ib, ic = inv.unbind(-1)
    gradient = torch.stack([ia * ia + ib * ib, ib * (ia + ic), ib * ib + ic * ic], dim=-1)  # (J + X0)^-2
    weights = gradient * gradient.new_tensor([1.0, 2.0, 1.0])  # <G, J> = Gxx Jxx + 2 Gxy Jxy + Gyy Jyy
    gain = sum((weights @ info.T).amax(dim=1) for _, info in later)
    tangent_bound = (ia + ic) - gain + (gradient[:, 0] + gradient[:, 2]) * (total / 2)
    return torch.maximum(identity_bound, tangent_bound)


def best_configuration(
    candidates: list[torch.Tensor], fisher: torch.Tensor, peb_threshold_m: float
) -> tuple[float, torch.Tensor] | None:
    """A configuration (one cell per agent from ``candidates``, cell indices) with team PEB
    <= ``peb_threshold_m`` and the smallest PEB among those the search completes, or None
    if provably none exists. ``fisher``: per-cell information [cells, 3], 1/m^2."""
    limit = peb_threshold_m**2
    sets = []
    for cells in candidates:
        info = fisher[cells]
        keep = undominated(info)
        sets.append((cells[keep], info[keep]))
    # The most information each agent could add, as a multiple of the identity, and the
    # isotropic guess X0 at which the tangent bound is taken.
    largest = torch.stack([info[:, 0].add(info[:, 2]).max() for _, info in sets])
    total = torch.zeros(1, 3, dtype=fisher.dtype)
    chosen = torch.zeros(1, 0, dtype=torch.long)
    for k, (cells, info) in enumerate(sets):
        later = sets[k + 1 :]
        grown, picked = [], []
        # Chunks of partial teams keep the product's memory bounded.
        step = max(1, 2**21 // max(1, len(cells)))
        for start in range(0, total.shape[0], step):
            part = (total[start : start + step, None, :] + info[None, :, :]).reshape(-1, 3)
            alive = _completion_bound(part, later, largest[k + 1 :]) <= limit
            grown.append(part[alive])
            if sum(len(g) for g in grown) > MAX_PARTIAL_TEAMS:
                raise OracleSearchTooLarge(
                    f"more than {MAX_PARTIAL_TEAMS:,} partial teams of {k + 1} agents survive the bounds"
                )
            rows = chosen[start : start + step].repeat_interleave(len(cells), dim=0)[alive]
            picked.append(torch.cat([rows, cells.repeat(min(step, total.shape[0] - start))[alive, None]], 1))
        total, chosen = torch.cat(grown), torch.cat(picked)
        if total.shape[0] == 0:
            return None
        if k < len(sets) - 1 and total.shape[0] <= 4 * _CHUNK:
            keep = undominated(total)
            total, chosen = total[keep], chosen[keep]
    best = int(torch.argmin(_peb_squared(total)))
    return float(_peb_squared(total[best]).sqrt()), chosen[best]


def oracle_bound(
    grid_map: GridMap, config: LocalizationConfig | None = None, max_steps: int | None = None
) -> OracleBound:
    """Fewest team steps to PEB <= ``config.peb_threshold_m`` from the starts (see module doc)."""
    from pavrl.envs.engine import BatchedLocalization
    from pavrl.envs.policies import ShortestPathPolicy

    config = config or LocalizationConfig()
    max_steps = config.max_steps if max_steps is None else max_steps
    fisher = torch.from_numpy(cell_tables(grid_map, config.radio).fisher.reshape(-1, 3))
    distances = [torch.from_numpy(distance_field(grid_map.free, [s]).ravel()) for s in grid_map.starts]
    width = grid_map.width
    for steps in range(1, max_steps + 1):
        reachable = [((d >= 0) & (d <= steps)).nonzero().squeeze(-1) for d in distances]
        found = best_configuration(reachable, fisher, config.peb_threshold_m)
        if found is not None:
            peb, cells = found
            break
    else:
        return OracleBound(None, (), float("nan"), None)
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
    return OracleBound(steps, tuple(goals), peb, achieved)


def oracle_record(
    map_spec: str, config: LocalizationConfig, cache_file: str | os.PathLike | None = None
) -> dict:
    """:func:`oracle_bound` of map ``map_spec`` under ``config`` as a JSON-ready dict:
    ``steps`` (None, with a ``note``, where the exact search is too large), and else
    ``achieved_steps``, ``tight``, ``cells`` and ``peb_m``.

    With ``cache_file`` the answer is read from that JSON file when it holds one for this
    map's layout and this task, and added to it otherwise: on a 37 x 25 map the search
    takes about a minute, and studies ask for the same bounds again at every aggregation.
    """
    grid_map = map_from_spec(map_spec)
    digest = hashlib.sha1((grid_map.to_text() + repr(config)).encode()).hexdigest()[:16]
    key = f"{map_spec} {digest}"
    cache: dict = {}
    if cache_file is not None and Path(cache_file).is_file():
        try:
            cache = json.loads(Path(cache_file).read_text())
        except json.JSONDecodeError:
            cache = {}  # a damaged cache is recomputed, never trusted
        if key in cache:
            return cache[key]
    try:
        bound = oracle_bound(grid_map, config)
    except OracleSearchTooLarge as error:
        record = {"map": map_spec, "steps": None, "note": f"not computed: {error}"}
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
        Path(cache_file).write_text(json.dumps(cache, indent=1) + "\n")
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
