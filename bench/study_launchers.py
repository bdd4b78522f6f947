"""Wall-clock of a small study trained serially against local worker processes.

Usage: python bench/study_launchers.py [--runs 4] [--episodes 40] [--workers 2]

Trains the same study (paper_instrumental on the paper map, ``--runs`` seeds, 1 torch
thread per run) twice into temporary folders, with study.launcher serial and processes,
and prints both wall-clocks and their ratio (the target for 2 workers on this 2-core
machine: at most 0.6x the serial time). The process launcher's results equal the serial
ones (tests/test_study.py), so only time differs.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import yaml

from pavrl.study.config import load_study
from pavrl.study.runner import run_specs

ROOT = Path(__file__).resolve().parents[1]


def timed(launcher: str, folder: Path, args: argparse.Namespace) -> float:
    study = {
        "out_dir": str(folder / launcher),
        "seeds": list(range(args.runs)),
        "episodes": args.episodes,
        "eval_every": args.episodes,
        "eval_episodes": 2,
        "threads": 1,
        "launcher": launcher,
        "workers": args.workers,
        "conditions": [{"name": "instrumental", "config": str(ROOT / "configs" / "paper_instrumental.yaml")}],
    }
    path = folder / f"{launcher}.yaml"
    path.write_text(yaml.safe_dump({"study": study}))
    settings, specs = load_study(path)
    started = time.perf_counter()
    run_specs(settings, specs, figures=False, log=lambda _: None)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        serial = timed("serial", Path(folder), args)
        processes = timed("processes", Path(folder), args)
    print(
        f"{args.runs} runs x {args.episodes} episodes: serial {serial:.1f} s, "
        f"{args.workers} worker processes {processes:.1f} s ({processes / serial:.2f}x the serial time)"
    )


if __name__ == "__main__":
    main()
