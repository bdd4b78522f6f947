"""Drawing maps and teams: RGB arrays as in the paper's figure, and ANSI text."""

from __future__ import annotations

import numpy as np

from pavrl.envs.maps import GridMap

RENDER_MODES = ("rgb_array", "ansi")

FREE_RGB = (255, 255, 255)
OBSTACLE_RGB = (0, 0, 0)
GPS_DENIED_RGB = (170, 170, 170)
GATE_RGB = (255, 215, 0)
TARGET_RGB = (220, 20, 20)
LOS_RGB = (225, 240, 255)
#: One colour per agent (the paper's MATLAB order, then more).
AGENT_RGB = (
    (0, 114, 189),
    (217, 83, 25),
    (119, 172, 48),
    (126, 47, 142),
    (77, 190, 238),
    (162, 20, 47),
    (46, 139, 87),
    (218, 112, 214),
    (0, 0, 255),
)


def map_rgb(grid_map: GridMap, show_los: bool = False) -> np.ndarray:
    """(H, W, 3) uint8 image of the map, row 0 = the top (highest y)."""
    img = np.empty((grid_map.height, grid_map.width, 3), dtype=np.uint8)
    img[:] = FREE_RGB
    if show_los:
        img[grid_map.los] = LOS_RGB
    img[grid_map.gps_denied] = GPS_DENIED_RGB
    img[grid_map.gates] = GATE_RGB
    img[grid_map.obstacles] = OBSTACLE_RGB
    img[grid_map.target[1], grid_map.target[0]] = TARGET_RGB
    return img[::-1]


def render_rgb(
    grid_map: GridMap,
    positions: np.ndarray | None = None,
    trails: list[np.ndarray] | None = None,
    cell_px: int = 12,
    show_los: bool = False,
) -> np.ndarray:
    """Draw the map, each agent's trail (small squares) and position (large squares).

    Args:
        grid_map: the map.
        positions: (A, 2) agent (x, y), or None for the bare map.
        trails: earlier (A, 2) positions, oldest first.
        cell_px: pixels per cell side.
        show_los: tint free cells in line of sight of the target.

    Returns:
        (H * cell_px, W * cell_px, 3) uint8.
    """
    img = np.repeat(np.repeat(map_rgb(grid_map, show_los), cell_px, axis=0), cell_px, axis=1)
    top = grid_map.height - 1

    def paint(x: int, y: int, rgb: tuple[int, int, int], margin: int) -> None:
        r0, c0 = (top - y) * cell_px + margin, x * cell_px + margin
        size = cell_px - 2 * margin
        img[r0 : r0 + size, c0 : c0 + size] = rgb

    for step in trails or []:
        for k, (x, y) in enumerate(np.asarray(step).reshape(-1, 2)):
            paint(int(x), int(y), AGENT_RGB[k % len(AGENT_RGB)], max(1, cell_px * 3 // 8))
    if positions is not None:
        for k, (x, y) in enumerate(np.asarray(positions).reshape(-1, 2)):
            paint(int(x), int(y), AGENT_RGB[k % len(AGENT_RGB)], max(0, cell_px // 8))
    return img


def render_ansi(grid_map: GridMap, positions: np.ndarray | None = None) -> str:
    """The map in its text legend, agents shown by their digit at ``positions``."""
    rows = [list(line) for line in grid_map.to_text().splitlines()]
    for line in rows:  # the starts are not where the agents are now
        for col, ch in enumerate(line):
            if ch.isdigit():
                line[col] = "."
    if positions is not None:
        for k, (x, y) in enumerate(np.asarray(positions).reshape(-1, 2)):
            rows[grid_map.height - 1 - int(y)][int(x)] = str(k + 1)
    return "\n".join("".join(line) for line in rows) + "\n"


class EpisodeRenderer:
    """The ``render()`` of a one-env front end: the team now, and its trail this episode."""

    def __init__(self, grid_map: GridMap, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.grid_map = grid_map
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []

    def start(self, positions: np.ndarray) -> None:
        """A new episode begins with the team at ``positions`` (A, 2)."""
        self._trail = [positions]

    def record(self, positions: np.ndarray) -> None:
        """The team moved to ``positions`` (kept only when rendering)."""
        if self.render_mode is not None:
            self._trail.append(positions)

    def render(self) -> np.ndarray | str | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode")
            return None
        positions = self._trail[-1]
        if self.render_mode == "ansi":
            return render_ansi(self.grid_map, positions)
        return render_rgb(self.grid_map, positions, trails=self._trail[:-1])
