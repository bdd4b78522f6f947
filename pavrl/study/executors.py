"""Where a study's runs are trained: in this process one after another, in local worker
processes side by side, or as Ray tasks (a local Ray, or a cluster at ``ray_address``).

Each job trains one run into its own folder, so a lost worker costs that run only and a
rerun of the study skips what finished; runs are deterministic, so the results do not
depend on the executor (tested)."""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

_PR_SET_PDEATHSIG = 1  # prctl's option (linux/prctl.h)


class SerialExecutor:
    """Every job in this process, in order."""

    def run(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, fn(job)) for each job."""
        for job in jobs:
            yield job, fn(job)


def end_with_parent(parent: int) -> None:
    """Worker initializer: end this worker (SIGTERM) when the study's process ``parent`` ends,
    however it ends. A study killed by a signal runs no cleanup, and its workers would go on
    training into its folders, holding their shards' locks; each shard resumes from its last
    checkpoint when the study is run again. Linux only (elsewhere workers outlive a killed
    study, as before)."""
    if not sys.platform.startswith("linux"):
        return
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the parent ended before the request took effect
        os._exit(1)


class ProcessExecutor:
    """Jobs in ``workers`` fresh local processes (spawned, so no torch state is inherited),
    which end with the study's process."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, fn(job)) as jobs finish; ``fn`` must be importable (a module-level function)."""
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=self.workers, mp_context=context, initializer=end_with_parent, initargs=(os.getpid(),)
        ) as pool:
            futures = {pool.submit(fn, job): job for job in jobs}
            for future in as_completed(futures):
                yield futures[future], future.result()


class RayExecutor:
    """Jobs as Ray tasks with retries: a lost worker reruns its job elsewhere (Ray is an
    optional extra: ``pip install 'pavrl[ray]'``)."""

    def __init__(self, address: str, workers: int, retries: int) -> None:
        self.address, self.workers, self.retries = address, workers, retries

    def run(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, fn(job)) as tasks finish."""
        try:
            import ray
        except ImportError:
            raise RuntimeError("study.launcher = ray needs Ray: pip install 'pavrl[ray]'") from None
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False)
        task = ray.remote(num_cpus=1, max_retries=self.retries)(fn)
        refs = {task.remote(job): job for job in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield refs[done[0]], ray.get(done[0])


def make_executor(
    launcher: str, workers: int, ray_address: str = "", retries: int = 2
) -> SerialExecutor | ProcessExecutor | RayExecutor:
    """The executor of ``study.launcher``."""
    if launcher == "processes":
        return ProcessExecutor(workers)
    if launcher == "ray":
        return RayExecutor(ray_address, workers, retries)
    return SerialExecutor()
