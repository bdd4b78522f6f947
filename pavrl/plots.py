"""The study's figures, drawn from the data in a study folder.

    python -m pavrl.plots STUDY_DIR

writes into STUDY_DIR:

* ``learning_rate.png``: steps to accomplish the mission per episode for every condition,
  mean over seeds with its 95% interval (a moving mean over ``smoothing_window`` episodes),
  and the oracle's fewest team steps as a line where the summary has it (the paper's Fig.
  "Learning rate");
* ``arbitration_weight.png``: the arbitration weight w over training, for the conditions
  that arbitrate.

Every figure is titled and labelled with its units, so it reads without the code.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from pavrl.study.stats import mean_confidence_interval


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _read(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _per_condition(rows: list[dict], key: str) -> dict[str, np.ndarray]:
    """Merged metrics rows -> per condition [seeds, episodes] of column ``key``."""
    runs: dict[str, dict[str, list[float]]] = {}
    for row in rows:
        runs.setdefault(row["condition"], {}).setdefault(row["seed"], []).append(
            float(row[key]) if row.get(key) else np.nan
        )
    out = {}
    for condition, seeds in runs.items():
        length = min(len(v) for v in seeds.values())
        out[condition] = np.array([v[:length] for v in seeds.values()])
    return out


def _smooth(curves: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, curves.shape[1]))
    kernel = np.ones(window) / window
    return np.array([np.convolve(c, kernel, mode="valid") for c in curves])


def learning_rate_figure(study_dir: Path, window: int) -> Path:
    plt = _pyplot()
    metrics = _per_condition(_read(study_dir / "metrics.csv"), "episode_steps")
    summary = json.loads((study_dir / "summary.json").read_text())
    fig, ax = plt.subplots(figsize=(9, 5))
    for condition, curves in metrics.items():
        smooth = _smooth(curves, window)
        mean, low, high = mean_confidence_interval(smooth)
        x = np.arange(smooth.shape[1]) + min(window, curves.shape[1])
        (line,) = ax.plot(x, mean, label=f"{condition} ({curves.shape[0]} seeds)")
        if curves.shape[0] > 1:
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
    oracle = summary.get("oracle")
    if oracle:
        ax.axhline(
            oracle["steps"], color="black", linestyle="--", label=f"oracle bound ({oracle['steps']} steps)"
        )
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"steps to accomplish the mission ({window}-episode moving mean)")
    ax.set_yscale("log")
    ax.set_title("Learning rate: mean over seeds, band = 95% confidence interval of the mean")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    path = study_dir / "learning_rate.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def arbitration_figure(study_dir: Path) -> Path | None:
    weights = {
        c: w
        for c, w in _per_condition(_read(study_dir / "metrics.csv"), "arbitration_weight").items()
        if not np.isnan(w).all()
    }
    if not weights:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4))
    for condition, w in weights.items():
        x = np.arange(1, w.shape[1] + 1)
        (line,) = ax.plot(x, np.nanmean(w, axis=0), label=f"{condition}, mean of {w.shape[0]} seeds")
        ax.fill_between(x, np.nanmin(w, axis=0), np.nanmax(w, axis=0), color=line.get_color(), alpha=0.2)
    ax.set_xlabel("training episode")
    ax.set_ylabel("arbitration weight w (share of Q_MB in Q_hyb)")
    ax.set_ylim(0, 1)
    ax.set_title("Arbitration weight over training (band = min..max over seeds)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = study_dir / "arbitration_weight.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def study_figures(study_dir: str | Path) -> list[Path]:
    """Draw every figure of the study folder; return the paths written."""
    study_dir = Path(study_dir)
    for needed in ("metrics.csv", "summary.json", "study.yaml"):
        if not (study_dir / needed).exists():
            raise FileNotFoundError(f"{study_dir} is not a finished study folder: {needed} is missing")
    window = yaml.safe_load((study_dir / "study.yaml").read_text())["study"]["smoothing_window"]
    figures = [learning_rate_figure(study_dir, window), arbitration_figure(study_dir)]
    return [f for f in figures if f is not None]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pavrl.plots", description=__doc__.split("\n\n")[0])
    parser.add_argument("study_dir", help="a study folder (the study's out_dir)")
    args = parser.parse_args(argv)
    try:
        for path in study_figures(args.study_dir):
            print(f"wrote {path}")
    except FileNotFoundError as error:
        print(f"python -m pavrl.plots: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
