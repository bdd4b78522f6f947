"""Draw a map to a PNG and play one scripted episode on it.

Usage::

    python -m pavrl.envs.show --map paper --out scenario.png [--policy shortest_path]

Prints the number of steps the scripted team took and its final PEB, and draws the map
(obstacles black, GPS-denied grey, gates yellow, target red) with each agent's trail.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import GridMap, map_from_spec
from pavrl.envs.policies import HoverPolicy, RandomPolicy, ShortestPathPolicy
from pavrl.envs.render import AGENT_RGB, render_rgb

POLICIES = ("shortest_path", "random", "hover", "none")


def play_episode(
    grid_map: GridMap, policy: str, seed: int = 0, max_steps: int | None = None
) -> tuple[list[np.ndarray], dict]:
    """Run one episode of a scripted team; return its (A, 2) positions per step and a summary."""
    config = LocalizationConfig() if max_steps is None else LocalizationConfig(max_steps=max_steps)
    engine = BatchedLocalization(grid_map, num_envs=1, seed=seed, config=config, auto_reset=False)
    act = {
        "shortest_path": lambda: ShortestPathPolicy(grid_map),
        "random": lambda: RandomPolicy(seed),
        "hover": HoverPolicy,
    }[policy]()
    out = engine.reset()
    trail = [out["info", "position"][0].numpy().copy()]
    peb, steps, success, collisions = float(out["info", "peb"][0]), 0, False, 0
    while True:
        out = engine.step(act(engine.cell))["next"]
        trail.append(out["info", "position"][0].numpy().copy())
        steps += 1
        collisions += int(out["info", "collision"][0].sum())
        peb = float(out["info", "peb"][0])
        if bool(out["done"][0]):
            success = bool(out["terminated"][0])
            break
    return trail, {"steps": steps, "final_peb_m": peb, "success": success, "collisions": collisions}


def draw_map(ax, grid_map: GridMap, trail: list[np.ndarray] | None = None, legend: bool = True) -> None:
    """Draw the map (and a team's trail: (x, y) per agent and step) on matplotlib axes, in metres."""
    from matplotlib.patches import Patch

    img = render_rgb(grid_map, positions=None, cell_px=1)
    ax.imshow(img, extent=(-0.5, grid_map.width - 0.5, -0.5, grid_map.height - 0.5), interpolation="nearest")
    for k, start in enumerate(grid_map.starts):
        colour = np.array(AGENT_RGB[k % len(AGENT_RGB)]) / 255
        if trail is not None:
            path_xy = np.array([step[k] for step in trail])
            ax.plot(path_xy[:, 0], path_xy[:, 1], "-o", color=colour, markersize=2.5, linewidth=1.5)
        ax.plot(*start, "s", color=colour, markersize=8, markeredgecolor="black")
        ax.annotate(f"#{k + 1}", start, textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.plot(*grid_map.target, "*", color="red", markersize=14, markeredgecolor="black")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if legend:
        handles = [
            Patch(facecolor="black", label="obstacle"),
            Patch(facecolor="#aaaaaa", label="GPS-denied"),
            Patch(facecolor="#ffd700", label="gate"),
            Patch(facecolor="#dc1414", label="target"),
        ]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)


def save_figure(
    grid_map: GridMap, path: str | Path, trail: list[np.ndarray] | None = None, title: str | None = None
) -> None:
    """Write the map (and a team's trail) as a labelled PNG with axes in metres."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6.0, grid_map.width / 4.5), max(4.0, grid_map.height / 4.5)))
    draw_map(ax, grid_map, trail)
    ax.set_title(title or f"map '{grid_map.name}': {grid_map.width} x {grid_map.height} cells of 1 m")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pavrl.envs.show",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--map",
        default="paper",
        help="map name (configs/maps/NAME.txt), map file path, or 'generated:WxH:SEED'",
    )
    parser.add_argument("--out", default="scenario.png", help="PNG to write")
    parser.add_argument(
        "--policy",
        choices=POLICIES,
        default="shortest_path",
        help="scripted team to play one episode with ('none': just draw the map)",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        grid_map = map_from_spec(args.map)
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    out = Path(args.out)
    if not out.parent.is_dir():
        parser.error(f"--out: folder {out.parent} does not exist")
    trail = None
    if args.policy != "none":
        trail, summary = play_episode(grid_map, args.policy, seed=args.seed)
        print(
            f"{args.policy} team on '{grid_map.name}': {summary['steps']} steps, "
            f"final PEB {summary['final_peb_m']:.3f} m, "
            f"{'success' if summary['success'] else 'no success'}, {summary['collisions']} collisions"
        )
    save_figure(grid_map, out, trail)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
