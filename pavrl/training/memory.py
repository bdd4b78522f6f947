"""How much memory a run will need, estimated before anything is allocated.

The replay buffers (torchrl's ``LazyTensorStorage``) allocate their whole capacity at the
first transition, and the networks at construction: a config whose buffers or networks
cannot fit would fail minutes into the run, after its folder exists. :func:`check_memory`
refuses it first, saying what it needs against what the machine has. :func:`reuse_freed_memory`
sets how the process's C allocator serves the large tensors a training step makes.
"""

from __future__ import annotations

import ctypes
import math
import os
import platform
import sys
from pathlib import Path

import torch

from pavrl.agents.agent import PavlovianAgent
from pavrl.envs.engine import BatchedLocalization
from pavrl.training.config import Config, ConfigError

#: Floats per agent of a stored transition besides its observations: rewards (n-step and
#: first-step), cue counts, discounts, action, flags (an upper bound of what NStepWindow
#: emits).
_SCALARS_PER_AGENT = 16


#: The largest block (bytes) that glibc's malloc serves from memory the process already holds.
_HEAP_BLOCK_LIMIT = 1 << 30
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def reuse_freed_memory() -> bool:
    """Let glibc's malloc serve blocks of up to 1 GiB from memory the process has freed,
    and keep up to 1 GiB of free heap, instead of mapping fresh pages for each large block
    and unmapping them on free (its default for blocks of 32 MiB or more). A tensor that
    size then costs a page fault per 4 KiB every time it is made, and a lockstep shard of
    many runs makes several per step (its replayed batches' encoder inputs; BENCHMARKS.md).
    Returns whether the settings took effect (Linux with glibc; elsewhere the C library
    keeps its own policy)."""
    if not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        return False
    mallopt = ctypes.CDLL(None).mallopt  # the running process's C library
    return bool(mallopt(_M_MMAP_THRESHOLD, _HEAP_BLOCK_LIMIT)) and bool(
        mallopt(_M_TRIM_THRESHOLD, _HEAP_BLOCK_LIMIT)
    )


def transition_bytes(observation_shapes: dict[str, list[int]]) -> int:
    """Bytes of one stored team transition: its observation and next observation (float32),
    the first step's next vector, and per-agent scalars."""
    patch, vector = observation_shapes["patch"], observation_shapes["vector"]
    agents = patch[0]
    observation = math.prod(patch) + math.prod(vector)
    return 4 * (2 * observation + math.prod(vector) + _SCALARS_PER_AGENT * agents)


def available_bytes(device: torch.device) -> int | None:
    """Memory free for a new allocation on ``device`` (None: unknown)."""
    if device.type == "cuda":
        free, _ = torch.cuda.mem_get_info(device)
        return int(free)
    meminfo = Path("/proc/meminfo")
    if meminfo.exists():
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1000
    raise AssertionError("unreachable")


def memory_needs(
    config: Config, observation_shapes: dict[str, list[int]], learner: torch.nn.Module
) -> list[tuple[str, object, int]]:
    """Estimated bytes of each large part of a deep run, as (the config key that sizes it, its
    value, bytes): the replay buffers, and ``learner``'s parameters with their gradients and
    Adam moments (``learner`` may live on the meta device, where nothing is allocated)."""
    per_transition = transition_bytes(observation_shapes)
    needs = [("train.buffer_size", config.train.buffer_size, config.train.buffer_size * per_transition)]
    if config.agent.dyna.enabled:
        size = config.agent.dyna.buffer_size
        needs.append(("agent.dyna.buffer_size", size, size * per_transition))
    model = getattr(learner, "model", None)
    in_model = {id(p) for p in model.parameters()} if model is not None else set()
    networks = [p for p in learner.parameters() if id(p) not in in_model]
    members = list(model.parameters()) if model is not None else []
    for key, value, parameters in (
        ("agent.network.hidden", config.agent.network.hidden, networks),
        ("agent.model.hidden", config.agent.model.hidden, members),
    ):
        if parameters:
            stored = sum(p.numel() for p in parameters)
            trained = sum(p.numel() for p in parameters if p.requires_grad)
            needs.append((key, value, 4 * (stored + 3 * trained)))  # + gradient and two Adam moments
    return needs


def check_memory(needs: list[tuple[str, object, int]], device: torch.device) -> None:
    """Raise ConfigError when the parts in ``needs`` (from :func:`memory_needs`) together need
    more memory than ``device`` has free, naming the largest and its key."""
    free = available_bytes(device)
    total = sum(size for _, _, size in needs)
    if free is None or total <= free:
        return
    key, value, size = max(needs, key=lambda need: need[2])
    raise ConfigError(
        f"this config needs about {_size(total)} of memory, {_size(size)} of it for {key} = {value}, "
        f"but {device} has {_size(free)} free: lower {key} (nothing was created)"
    )


def check_deep_run_memory(config: Config, engine: BatchedLocalization, runs: int = 1) -> None:
    """Refuse (ConfigError) a deep config whose ``runs`` runs' replay buffers and networks
    cannot fit on ``config.train.device``, before any of them is allocated."""
    with torch.device("meta"):  # the networks' sizes, without their memory
        learner = PavlovianAgent.for_engine(engine, config.agent)
    needs = memory_needs(config, engine.observation_shapes, learner)
    check_memory([(key, value, runs * size) for key, value, size in needs], torch.device(config.train.device))
