"""Wall-clock of a small study trained serially against local worker processes.

Usage: python bench/study_launchers.py [--runs 4] [--episodes 40] [--workers 2]
                                      [--launchers serial processes ray]

Trains the same study (paper_instrumental on the paper map, ``--runs`` seeds, 1 torch
thread per job) once per launcher into temporary folders and prints each wall-clock and
its ratio to the serial one (the target for 2 workers on this 2-core machine: at most 0.6x
the serial time). Ray is started locally with ``--workers`` CPUs before its timing starts.
With ``--lockstep`` (the study default) the runs form ``--workers`` lockstep shards, one
job each; ``--no-lockstep`` makes every run a job. The launchers' results are equal
(tests/test_study.py), so only time differs.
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
        "lockstep": args.lockstep,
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
    parser.add_argument("--launchers", nargs="+", default=["serial", "processes"])
    parser.add_argument(
        "--lockstep",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="study.lockstep: the runs as --workers lockstep shards (default), or one job per run",
    )
    args = parser.parse_args()
    if "ray" in args.launchers:
        import ray

        ray.init(num_cpus=args.workers, include_dashboard=False)
    with tempfile.TemporaryDirectory() as folder:
        launchers = dict.fromkeys(["serial", *args.launchers])
        seconds = {launcher: timed(launcher, Path(folder), args) for launcher in launchers}
    for launcher, value in seconds.items():
        print(
            f"{args.runs} runs x {args.episodes} episodes, {launcher}: {value:.1f} s "
            f"({value / seconds['serial']:.2f}x the serial time)"
        )
    if "ray" in args.launchers:
        # Scheduling overhead: the round trip of an empty task, against a run's mean time.
        noop = ray.remote(num_cpus=1)(lambda: None)
        ray.get([noop.remote() for _ in range(10)])  # warm the workers
        started = time.perf_counter()
        ray.get([noop.remote() for _ in range(200)])
        per_task = (time.perf_counter() - started) / 200
        run_time = seconds["serial"] / args.runs
        print(
            f"Ray scheduling overhead: {per_task * 1e3:.2f} ms per task, "
            f"{100 * per_task / run_time:.4f}% of a run's {run_time:.1f} s"
        )


if __name__ == "__main__":
    main()
