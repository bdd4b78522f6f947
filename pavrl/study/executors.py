"""Where a study's runs are trained: in this process one after another, or in local worker
processes side by side. Each job trains one run into its own folder, so a lost worker costs
that run only and a rerun of the study skips what finished; runs are deterministic, so the
results do not depend on the executor (tested)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any


class SerialExecutor:
    """Every job in this process, in order."""

    def run(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, fn(job)) for each job."""
        for job in jobs:
            yield job, fn(job)


class ProcessExecutor:
    """Jobs in ``workers`` fresh local processes (spawned, so no torch state is inherited)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, fn(job)) as jobs finish; ``fn`` must be importable (a module-level function)."""
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=context) as pool:
            futures = {pool.submit(fn, job): job for job in jobs}
            for future in as_completed(futures):
                yield futures[future], future.result()


def make_executor(launcher: str, workers: int) -> SerialExecutor | ProcessExecutor:
    """The executor of ``study.launcher``."""
    if launcher == "processes":
        return ProcessExecutor(workers)
    return SerialExecutor()
