"""Counter-based random streams: many independent, reproducible streams drawn in one batch.

A torch.Generator is one sequential stream: when K runs (or K x E envs) draw from one
generator, what run k gets depends on how many draws the others made before it. Here every
stream has a 32-bit key and a counter; draw number c of stream s is a hash of
(key_s, c, element), so a stream's numbers depend on nothing but its own key and how often
it drew. That makes a run trained in lockstep with others (pavrl.training.lockstep) draw
exactly what it draws alone, in any slot, while every draw of all streams is one batched op.

The hash is Chris Wellons' "lowbias32" (two xorshift-multiply rounds; bias ~0.17 of the
best known), computed in int64 with 32-bit masking so that no product overflows.
"""

from __future__ import annotations

import torch

_MASK = 0xFFFFFFFF


def _mul32(x: torch.Tensor, constant: int) -> torch.Tensor:
    """x * constant mod 2^32 for x in [0, 2^32), without int64 overflow (16-bit halves)."""
    low = x * (constant & 0xFFFF)
    high = ((x * (constant >> 16)) & 0xFFFF) << 16
    return (low + high) & _MASK


def hash32(x: torch.Tensor) -> torch.Tensor:
    """lowbias32 of int64 values taken mod 2^32; result in [0, 2^32), int64."""
    x = x & _MASK
    x = x ^ (x >> 16)
    x = _mul32(x, 0x7FEB352D)
    x = x ^ (x >> 15)
    x = _mul32(x, 0x846CA68B)
    return x ^ (x >> 16)


def stream_key(*parts: int) -> int:
    """One 32-bit key from integers (a seed, a purpose, an env index...)."""
    key = torch.zeros((), dtype=torch.int64)
    for part in parts:
        key = hash32(key ^ hash32(torch.tensor(int(part) & _MASK, dtype=torch.int64)) + 0x9E3779B9)
    return int(key)


#: Stream purposes, the second part of a stream key (stream_key(seed, purpose, ...)): a
#: run's action draws, replay draws, position noise of its envs and planning draws, and
#: an evaluation's position noise and softmax draws.
ACTIONS, REPLAY, NOISE, PLANNING, EVALUATION_NOISE, EVALUATION_ACTIONS = 1, 2, 3, 4, 5, 6


class CounterStreams:
    """N independent streams; each draw of a set of streams advances only their counters.

    Args:
        keys: int64 [N], one key per stream (see :func:`stream_key`).
    """

    def __init__(self, keys: torch.Tensor) -> None:
        self.keys = keys.to(torch.int64).clone()
        self.counters = torch.zeros_like(self.keys)
        self._element_hashes: dict[int, torch.Tensor] = {}  # draw size: its elements' hashes

    @property
    def device(self) -> torch.device:
        return self.keys.device

    def assign(self, streams: torch.Tensor, keys: torch.Tensor) -> None:
        """Give ``streams`` (indices) new ``keys`` and restart their counters."""
        self.keys[streams] = keys.to(self.keys)
        self.counters[streams] = 0

    def _bits(self, streams: torch.Tensor | None, shape: tuple[int, ...]) -> torch.Tensor:
        """32-bit hashes [len(streams), *shape] of the next draw of ``streams`` (all if None)."""
        rows = slice(None) if streams is None else streams
        keys, counters = self.keys[rows], self.counters[rows]
        size = 1
        for dim in shape:
            size *= dim
        element = self._element_hashes.get(size)
        if element is None:  # the same for every draw of this size
            element = hash32(torch.arange(size, device=self.device, dtype=torch.int64) + 0x2545F491)
            self._element_hashes[size] = element
        seed = hash32(keys ^ hash32(counters + 0x632BE5AB))  # [S]
        bits = hash32(seed[:, None] ^ element[None, :])
        self.counters[rows] += 1
        return bits.view(-1, *shape)

    def uniform(self, shape: tuple[int, ...], streams: torch.Tensor | None = None) -> torch.Tensor:
        """float64 [S, *shape] in [0, 1), one draw of each of ``streams`` (all if None)."""
        return self._bits(streams, shape).double() * (1.0 / 2**32)

    def normal(self, shape: tuple[int, ...], streams: torch.Tensor | None = None) -> torch.Tensor:
        """float32 [S, *shape] standard normal (Box-Muller on pairs of uniforms)."""
        size = 1
        for dim in shape:
            size *= dim
        bits = self._bits(streams, (2, size)).double()
        u1 = (bits[:, 0] + 1.0) * (1.0 / 2**32)  # (0, 1]: log is finite
        u2 = bits[:, 1] * (1.0 / 2**32)
        z = torch.sqrt(-2.0 * torch.log(u1)) * torch.cos(2.0 * torch.pi * u2)
        return z.float().view(-1, *shape)

    def state_dict(self) -> dict:
        return {"keys": self.keys.clone(), "counters": self.counters.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.keys.copy_(state["keys"])
        self.counters.copy_(state["counters"])


def sample_categorical(probs: torch.Tensor, uniform: torch.Tensor) -> torch.Tensor:
    """Indices [...] drawn from ``probs`` [..., n] by inverting the CDF at ``uniform`` [...]."""
    cdf = probs.double().cumsum(dim=-1)
    index = (cdf < (uniform * cdf[..., -1])[..., None]).sum(dim=-1)
    return index.clamp_(max=probs.shape[-1] - 1)


class RunRowDraws:
    """The draws of ``rows_per_run`` rows for each of the runs ``runs`` (indices [R]) from
    those runs' own ``streams``: row r * N + i is run r's (what a simulator stepping R runs'
    imagined states, N each, draws from; see
    :meth:`~pavrl.envs.engine.BatchedLocalization.simulate`)."""

    def __init__(self, streams: CounterStreams, runs: torch.Tensor, rows_per_run: int) -> None:
        self.streams, self.runs, self.rows_per_run = streams, runs, rows_per_run

    def uniform(self, shape: tuple[int, ...]) -> torch.Tensor:
        """float64 [R x N, *shape] in [0, 1)."""
        return self.streams.uniform((self.rows_per_run, *shape), self.runs).reshape(-1, *shape)

    def normal(self, shape: tuple[int, ...]) -> torch.Tensor:
        """float32 [R x N, *shape] standard normal."""
        return self.streams.normal((self.rows_per_run, *shape), self.runs).reshape(-1, *shape)
