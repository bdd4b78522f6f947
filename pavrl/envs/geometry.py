"""Grid geometry shared by the maps, the radio model and the scripted policies.

Everything here works on numpy bool grids indexed ``[y, x]`` with ``y = 0`` the bottom
row; cells are 1 m squares and a cell's centre is its integer coordinate.
"""

from __future__ import annotations

import numpy as np

#: Unit moves of the five actions, as (dx, dy): 0 up (+y), 1 down (-y), 2 left (-x),
#: 3 right (+x), 4 hover.
ACTION_DELTAS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (-1, 0), (1, 0), (0, 0))
NUM_ACTIONS = len(ACTION_DELTAS)
HOVER = 4


def distance_field(passable: np.ndarray, sources: list[tuple[int, int]] | np.ndarray) -> np.ndarray:
    """Breadth-first 4-neighbour distance (steps) from the nearest source cell.

    Args:
        passable: (H, W) bool, True where an agent may stand.
        sources: (x, y) cells the distance is measured from.

    Returns:
        (H, W) int32 steps to the nearest source; -1 where unreachable or not passable.
    """
    height, width = passable.shape
    flat = passable.ravel()
    dist = np.full(height * width, -1, dtype=np.int32)
    src = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    frontier = np.unique(src[:, 1] * width + src[:, 0])
    frontier = frontier[flat[frontier]]
    dist[frontier] = 0
    level = 0
    # One numpy pass per BFS level, touching only the frontier: O(cells) in total.
    while frontier.size:
        level += 1
        x = frontier % width
        candidates = np.concatenate(
            (
                frontier[x > 0] - 1,
                frontier[x < width - 1] + 1,
                frontier[frontier >= width] - width,
                frontier[frontier < (height - 1) * width] + width,
            )
        )
        candidates = candidates[flat[candidates] & (dist[candidates] < 0)]
        frontier = np.unique(candidates)
        dist[frontier] = level
    return dist.reshape(height, width)


def line_of_sight(obstacles: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
    """Cells whose centre sees ``origin``'s centre along a straight segment.

    A segment is blocked when it passes through the interior of an obstacle cell; touching
    an obstacle only at a corner does not block it. The walk is an exact integer
    Amanatides-Woo traversal (no sampling step, no float ties), run for all cells at once
    and dropping blocked rays as it goes, so its cost is the total length of the unblocked
    parts of the rays rather than of the whole map's rays.

    Args:
        obstacles: (H, W) bool grid; True blocks the radio path.
        origin: (x, y) cell of the transmitter.

    Returns:
        (H, W) bool, True where the cell is free and in line of sight of ``origin``.
    """
    height, width = obstacles.shape
    ox, oy = origin
    ys, xs = np.nonzero(~obstacles)
    adx = np.abs(xs - ox).astype(np.int64)
    ady = np.abs(ys - oy).astype(np.int64)
    sx = np.sign(xs - ox).astype(np.int64)
    sy = np.sign(ys - oy).astype(np.int64)
    visible = np.zeros(xs.size, dtype=bool)
    flat_obstacles = obstacles.ravel()
    # Per ray: i x-boundaries and j y-boundaries crossed so far.
    ray = np.arange(xs.size)
    i = np.zeros(xs.size, dtype=np.int64)
    j = np.zeros(xs.size, dtype=np.int64)
    while ray.size:
        a, b = adx[ray], ady[ray]
        arrived = (i == a) & (j == b)
        visible[ray[arrived]] = True
        keep = ~arrived
        ray, i, j, a, b = ray[keep], i[keep], j[keep], a[keep], b[keep]
        # The next x-boundary is at t = (2i+1)/(2a), the next y-boundary at (2j+1)/(2b):
        # compare them exactly by cross-multiplying; equal means the ray goes through a
        # corner and steps diagonally without entering either side cell.
        next_x = (2 * i + 1) * b
        next_y = (2 * j + 1) * a
        step_x = (i < a) & ((j == b) | (next_x <= next_y))
        step_y = (j < b) & ((i == a) | (next_y <= next_x))
        i = i + step_x
        j = j + step_y
        cell = (oy + sy[ray] * j) * width + (ox + sx[ray] * i)
        clear = ~flat_obstacles[cell]
        ray, i, j = ray[clear], i[clear], j[clear]
    out = np.zeros((height, width), dtype=bool)
    out[ys[visible], xs[visible]] = True
    return out
