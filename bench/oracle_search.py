"""Wall-clock of the oracle bound's exact search by map, against its ablations in the same run.

Usage: python bench/oracle_search.py [--maps paper generated:64x64:0 ...] [--time-limit 600]
           [--baseline FILE] [--searches search one_anchor step_scan baseline]

Per map, searches that must all agree on the steps (pavrl.envs.oracle):
  search       the oracle as shipped: tangent bounds at 3 Frank-Wolfe anchors, steps grown
               by a quarter then bisected;
  one anchor   the same with the tangent taken at the isotropic anchor alone (the bound
               before the Frank-Wolfe anchors);
  step scan    the shipped bounds, every step tried from 1 up (the step search before the
               bisection).
  baseline     with --baseline FILE, the oracle_bound of that file, an earlier
               pavrl/envs/oracle.py (git show COMMIT:pavrl/envs/oracle.py > FILE).
Each is stopped at --time-limit seconds and then reported as "> limit". One torch thread.
"""

from __future__ import annotations

import argparse
import importlib.util
import signal
import sys
import time
from pathlib import Path

import torch

from pavrl.envs import oracle
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.maps import map_from_spec


def step_scan(grid_map, config: LocalizationConfig, time_limit_s: float) -> int | None:
    """The fewest steps by trying every step from 1 up (the oracle's bounds, no bisection)."""
    probe = oracle.step_probe(grid_map, config, first=True, deadline=time.monotonic() + time_limit_s)
    return next((steps for steps in range(1, config.max_steps + 1) if probe(steps)), None)


def shipped(grid_map, config: LocalizationConfig, time_limit_s: float, anchors: int) -> int | None:
    """:func:`pavrl.envs.oracle.oracle_bound`'s steps with ``anchors`` tangent anchors."""
    shipped_anchors = oracle._TANGENT_ANCHORS
    oracle._TANGENT_ANCHORS = anchors
    try:
        return oracle.oracle_bound(grid_map, config, time_limit_s=time_limit_s).steps
    finally:
        oracle._TANGENT_ANCHORS = shipped_anchors


#: Steps reported by a baseline whose search gave up on its own (its partial-team limit).
GAVE_UP = -2


def baseline_search(path: Path):
    """A function (grid_map, config, time_limit_s) -> steps running the oracle_bound of the
    module file ``path``, stopped by an alarm at the time limit (it may have none of its own)."""
    spec = importlib.util.spec_from_file_location("baseline_oracle", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)

    def stop(signum, frame):
        raise oracle.OracleTimeLimit

    def search(grid_map, config: LocalizationConfig, time_limit_s: float) -> int | None:
        previous = signal.signal(signal.SIGALRM, stop)
        signal.alarm(max(1, round(time_limit_s)))
        try:
            return module.oracle_bound(grid_map, config).steps
        except getattr(module, "OracleSearchTooLarge", ()):
            return GAVE_UP
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)

    return search


def timed(search, *args) -> tuple[int | None, float]:
    """(steps, seconds) of ``search(*args)``; steps -1 where it ran past its time limit."""
    start = time.perf_counter()
    try:
        steps = search(*args)
    except oracle.OracleTimeLimit:
        steps = -1
    return steps, time.perf_counter() - start


MAPS = ["paper", "generated:32x32:0", "generated:64x64:0", "generated:128x128:0", "generated:256x256:0"]


#: Column titles of the searches, by --searches name.
TITLES = {"search": "search", "one_anchor": "one anchor", "step_scan": "step scan", "baseline": "baseline"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=MAPS)
    parser.add_argument("--time-limit", type=float, default=600.0, help="seconds per search")
    parser.add_argument("--baseline", type=Path, help="an earlier pavrl/envs/oracle.py to time too")
    parser.add_argument(
        "--searches",
        nargs="+",
        choices=list(TITLES),
        help="which to time (default: all; baseline: --baseline)",
    )
    args = parser.parse_args()
    names = args.searches or [n for n in TITLES if n != "baseline" or args.baseline]
    if "baseline" in names and not args.baseline:
        parser.error("--searches baseline needs --baseline FILE")
    torch.set_num_threads(1)
    config = LocalizationConfig(max_steps=100_000)
    limit = args.time_limit
    searches = {
        "search": lambda grid_map: shipped(grid_map, config, limit, oracle._TANGENT_ANCHORS),
        "one_anchor": lambda grid_map: shipped(grid_map, config, limit, 1),
        "step_scan": lambda grid_map: step_scan(grid_map, config, limit),
    }
    if args.baseline:
        baseline = baseline_search(args.baseline)
        searches["baseline"] = lambda grid_map: baseline(grid_map, config, limit)
    print("| map | steps | " + " | ".join(f"{TITLES[n]} (s)" for n in names) + " |")
    print("|---|---:|" + "---:|" * len(names))
    for spec in args.maps:
        grid_map = map_from_spec(spec)
        results = [timed(searches[name], grid_map) for name in names]
        answers = {steps for steps, _ in results if steps not in (-1, GAVE_UP)}
        if len(answers) > 1:
            raise SystemExit(f"{spec}: the searches disagree: {results}")
        cells = [
            f"> {limit:.0f}" if steps == -1 else "gave up" if steps == GAVE_UP else f"{seconds:.1f}"
            for steps, seconds in results
        ]
        shown = next(iter(answers)) if answers else "not found in time"
        print(f"| {spec} | {shown} | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
