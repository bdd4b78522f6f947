"""Checkpoints: one ``.pt`` file of plain data, written atomically, loaded with weights_only.

A checkpoint is a dict of tensors, numbers, strings, lists and dicts only (no pickled
objects), so ``torch.load(path, weights_only=True)`` reads it without running code:

* ``format``, ``version``, ``library`` (versions of pavrl, torch, torchrl, tensordict);
* ``config``: the resolved run config as plain data;
* ``best_score``: the highest evaluation score of the run up to this checkpoint (``best.pt``'s);
* ``served_network``: the network whose policy :func:`~pavrl.training.evaluate.load_agent`
  serves by default ("online" or "target": ``train.eval_network``, or for "better" the one
  the checkpoint's evaluation scored higher);
* ``agent``: the networks that evaluate and serve (network, target network, update count,
  the model and arbitrator), or the paper's tables;
* ``stacked``: a deep run's learner (:class:`~pavrl.training.stacked_learner.StackedLearner`
  with one slot: its networks, optimizer, arbitration state, streams);
* ``cues``: the cue learner; ``counters``; ``rng`` (the tables' torch streams);
  ``engine`` and ``collector`` state (envs mid-episode, the n-step window, per-episode
  accumulators); optionally ``replay``.

Writes go to a temporary file in the same folder, then ``os.replace``: a crash mid-write
leaves the previous checkpoint intact, and a failed write (a full disk) removes its partial
file and raises :class:`~pavrl.files.WriteError`. :class:`CheckpointManager` keeps
the last few and the best.

Integrity (version 3): ``digest`` is a SHA-256 over the rest of the checkpoint's content
(:func:`content_digest`), verified on every load; and the learned state (``agent``,
``cues``) must be finite. A checkpoint that fails either is refused with a
:class:`CheckpointError` naming what is wrong, so neither a corrupted file nor diverged
weights (NaN) are evaluated, resumed or served.

Versions: 4 holds a deep run's learner as the stacked learner's (``stacked``; the
single-run checkpoints of 3 and earlier, whose ``agent`` held torch's Adam, still evaluate
but do not resume); 3 adds the digest (versions 1 and 2 load without one); 2 names the networks'
parameters as torchrl's ``MLP`` and ``ConvNet`` do when agents share them
(``encoder.conv.0.weight``); version 1 held them as the multi-agent modules did
(``encoder.conv.params.0.weight``) and is read by renaming (the tensors are the same).
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import struct
import sys
from pathlib import Path
from typing import Any

import tensordict
import torch
import torchrl

from pavrl.files import atomic_write_bytes, describe, remove_quietly
from pavrl.version import __version__

FORMAT = "pavrl-checkpoint"
VERSION = 5
#: Versions that still load (older ones have no digest).
READABLE_VERSIONS = (1, 2, 3, 4, 5)
#: The first version whose deep agent's V_P predicts the cue outcomes after a state (before
#: it, V_P(s) counted the cue of arriving in s too): a run of an earlier one cannot continue
#: where V_P reaches its behaviour.
PAVLOVIAN_TARGET_VERSION = 5
#: The parts of a checkpoint that hold learned values, which must be finite.
LEARNED_STATE = ("agent", "cues", "stacked")

#: The network submodules that were torchrl multi-agent modules in version 1.
_MULTI_AGENT_MODULES = ("conv", "mlp", "value", "advantage", "pavlovian")
_V1_PARAMETER_NAME = re.compile(rf"(^|\.)({'|'.join(_MULTI_AGENT_MODULES)})\.params\.")


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or does not fit."""


class UnreadableCheckpoint(CheckpointError):
    """A checkpoint file torch cannot read at all (truncated, not a checkpoint's format)."""


def library_versions() -> dict[str, str]:
    return {
        "pavrl": str(__version__),
        "torch": str(torch.__version__),
        "torchrl": str(torchrl.__version__),
        "tensordict": str(tensordict.__version__),
    }


def content_digest(data: Any) -> str:
    """SHA-256 (hex) of plain checkpoint data: dicts (by sorted key), lists, tensors (dtype,
    shape, bytes), strings, numbers, booleans and None, each tagged with its type."""
    digest = hashlib.sha256()

    def feed(tag: bytes, payload: bytes) -> None:
        digest.update(tag + struct.pack("<Q", len(payload)) + payload)

    def walk(value: Any) -> None:
        if isinstance(value, dict):
            feed(b"d", str(len(value)).encode())
            for key in sorted(value, key=repr):
                feed(b"k", repr(key).encode())
                walk(value[key])
        elif isinstance(value, (list, tuple)):
            feed(b"l", str(len(value)).encode())
            for item in value:
                walk(item)
        elif isinstance(value, torch.Tensor):
            flat = value.detach().cpu().contiguous().reshape(-1)
            feed(b"t", f"{value.dtype} {tuple(value.shape)}".encode())
            feed(b"b", flat.view(torch.uint8).numpy().tobytes() if flat.numel() else b"")
        else:  # str, int, float, bool, None
            feed(type(value).__name__.encode(), repr(value).encode())

    walk(data)
    return digest.hexdigest()


def non_finite_tensor(data: Any, prefix: str = "") -> str | None:
    """The dotted name of the first floating tensor in ``data`` holding a NaN or an infinity."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, (list, tuple)):
        items = enumerate(data)
    elif isinstance(data, torch.Tensor):
        if data.is_floating_point() and not bool(torch.isfinite(data).all()):
            return prefix
        return None
    else:
        return None
    for key, value in items:
        found = non_finite_tensor(value, f"{prefix}.{key}" if prefix else str(key))
        if found is not None:
            return found
    return None


def save_checkpoint(payload: dict[str, Any], path: str | Path) -> Path:
    """Write ``payload`` (plain data) atomically to ``path``, with its content digest.

    Raises :class:`~pavrl.files.WriteError` (no partial file left) when the write
    fails, and FloatingPointError (nothing written) when the learned state is not finite: a
    diverged run stops with its last good checkpoint.
    """
    path = Path(path)
    for part in LEARNED_STATE:
        bad = non_finite_tensor(payload.get(part), part)
        if bad is not None:
            raise FloatingPointError(f"{bad} holds non-finite values (NaN or infinity); not checkpointed")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, "version": VERSION, "library": library_versions(), **payload}
    data["digest"] = content_digest(data)
    # Serialized in memory and written by plain file I/O, so a full disk is an OSError with
    # its errno (torch.save on a path reports it as "unexpected pos").
    buffer = io.BytesIO()
    torch.save(data, buffer)
    return atomic_write_bytes(path, buffer.getbuffer())


def _load_failure(error: Exception) -> str:
    """What torch.load's ``error`` says of the file, in one line. Its refusal of a file that
    weights-only loading cannot read ends in advice to load with ``weights_only=False``: that
    would run whatever code the file holds, so the advice is left out and only the cause kept."""
    text = str(error)
    marker = "WeightsUnpickler error:"
    if marker in text:
        cause = " ".join(text.split(marker, 1)[1].strip().split("\n\n")[0].split())
        return f"torch.load's weights-only unpickler refused it: {cause or 'no cause given'}"
    return f"{type(error).__name__}: {' '.join(text.split()) or 'no message'}"


def run_checkpoints(run_dir: Path) -> list[Path]:
    """A run folder's checkpoints, newest first: ``last.pt`` (a link to the newest), then the
    numbered ``ckpt_<episodes>.pt`` from the highest episode down (the same file once)."""
    folder = run_dir / "checkpoints" if (run_dir / "checkpoints").is_dir() else run_dir
    numbered = sorted(
        (p for p in folder.glob("ckpt_*.pt") if re.fullmatch(r"ckpt_\d+\.pt", p.name)), reverse=True
    )
    last = folder / "last.pt"
    found = [last] if last.is_file() else []
    for path in numbered:
        if not any(os.path.samefile(path, other) for other in found):
            found.append(path)
    return found


def held_by_run(run_dir: Path) -> list[str]:
    """What a run folder holds that a fresh run there would overwrite: its checkpoints and
    the rows of its tables (empty: nothing; the folder may be made or reused)."""
    held = []
    checkpoints = sorted((run_dir / "checkpoints").glob("*.pt")) if (run_dir / "checkpoints").is_dir() else []
    if checkpoints:
        held.append(f"{len(checkpoints)} checkpoint files ({', '.join(p.name for p in checkpoints[:3])}...)")
    for table in ("metrics.csv", "evaluations.csv"):
        rows = held_rows(run_dir / table)
        if rows:
            held.append(f"{table} with {rows} rows")
    return held


def held_rows(path: Path) -> int | None:
    """The rows (lines past the header) of the table at ``path``; None: no such file."""
    if not path.is_file():
        return None
    with path.open("rb") as handle:
        return max(0, sum(1 for line in handle if line.strip()) - 1)


def check_counters(counters: dict, source: str | Path) -> None:
    """Refuse (CheckpointError) a checkpoint whose episode or step counts are not whole
    numbers >= 0 (one per run, or one for a run)."""
    for key in ("episodes", "env_steps"):
        value = counters.get(key)
        values = value.tolist() if isinstance(value, torch.Tensor) else [value]
        if isinstance(value, torch.Tensor) and value.is_floating_point():
            values = [None]
        if not values or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in values):
            raise CheckpointError(f"{source}: counters.{key} = {value!r} is not a whole number >= 0")


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint safely; raise CheckpointError saying what is wrong (unreadable, not
    a checkpoint, incomplete, altered since it was written, or non-finite learned values).

    ``path`` a run folder: its newest intact checkpoint (:func:`run_checkpoints`, ``last.pt``
    a convenience, not the only way in); where a newer file cannot be read at all (truncated,
    :class:`UnreadableCheckpoint`), the line on stderr says which and why, and the one used.
    A readable checkpoint whose content is wrong (altered, non-finite, incomplete) is refused,
    not passed over."""
    path = Path(path)
    if path.is_dir():
        candidates = run_checkpoints(path)
        if not candidates:
            raise CheckpointError(
                f"{path}: no checkpoint found (looked for checkpoints/last.pt and ckpt_*.pt)"
            )
        refused = []
        for candidate in candidates:
            try:
                data = load_checkpoint(candidate, map_location)
            except UnreadableCheckpoint as error:
                refused.append(str(error))
                continue
            if refused:
                print(
                    f"pavrl: {'; '.join(refused)}: using {candidate}, the newest intact checkpoint",
                    file=sys.stderr,
                )
            return data
        raise CheckpointError(f"{path}: no intact checkpoint: {'; '.join(refused)}")
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as error:  # noqa: BLE001 - any unreadable file is reported the same way
        raise UnreadableCheckpoint(f"{path}: not a readable checkpoint ({_load_failure(error)})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a pavrl checkpoint")
    if data.get("version") not in READABLE_VERSIONS:
        raise CheckpointError(
            f"{path}: checkpoint version {data.get('version')} is not one of {list(READABLE_VERSIONS)}"
        )
    for key in ("config", "agent", "observation_shapes"):
        if key not in data:
            raise CheckpointError(f"{path}: checkpoint is incomplete (no {key!r})")
    stored = data.pop("digest", None)
    if data["version"] >= 3:
        if stored != content_digest(data):
            raise CheckpointError(
                f"{path}: the content does not match its digest (the file was altered or "
                "damaged after it was written)"
            )
    for part in LEARNED_STATE:
        bad = non_finite_tensor(data.get(part), part)
        if bad is not None:
            raise CheckpointError(f"{path}: {bad} holds non-finite values (NaN or infinity)")
    if "counters" in data:
        check_counters(data["counters"], path)
    if data["version"] == 1:
        data = _upgrade_from_version_1(data)
    data["path"] = str(path)
    return data


def _upgrade_from_version_1(data: dict[str, Any]) -> dict[str, Any]:
    """Version 1's parameter names, as version 2 names them (see the module's docstring)."""
    network = data["config"].get("agent", {}).get("network", {})
    if not network.get("share_parameters", True):
        return {**data, "version": 2}  # per-agent parameters: still multi-agent modules

    def rename(value: Any) -> Any:
        if not isinstance(value, dict):
            return value
        renamed = {}
        for key, item in value.items():
            if isinstance(key, str):
                key = _V1_PARAMETER_NAME.sub(r"\1\2.", key)  # a state_dict's flat name
            if key in _MULTI_AGENT_MODULES and isinstance(item, dict) and list(item) == ["params"]:
                item = item["params"]  # a nested TensorDict's (the lockstep shard's stacked state)
            renamed[key] = rename(item)
        return renamed

    return {**data, "agent": rename(data["agent"]), "version": 2}


class CheckpointManager:
    """``checkpoints/ckpt_<episodes>.pt`` rotated to the last ``keep``, plus ``best.pt`` and ``last.pt``."""

    def __init__(self, folder: str | Path, keep: int) -> None:
        self.folder = Path(folder)
        self.keep = keep
        self.best_score: float | None = None

    def save(self, payload: dict[str, Any], episodes: int, score: float | None) -> Path:
        """Write checkpoint ``episodes`` (its evaluation ``score``: None, not evaluated); it
        becomes ``best.pt`` when its score is the highest so far. The checkpoint records the
        best score (``best_score``), so that a resumed run keeps comparing against it."""
        is_best = score is not None and (self.best_score is None or score >= self.best_score)
        if is_best:
            self.best_score = score
        path = save_checkpoint(
            {**payload, "best_score": self.best_score}, self.folder / f"ckpt_{episodes:07d}.pt"
        )
        self._link(path, "last.pt")
        if is_best:
            self._link(path, "best.pt")
        numbered = sorted(p for p in self.folder.glob("ckpt_*.pt") if re.fullmatch(r"ckpt_\d+\.pt", p.name))
        for old in numbered[: -self.keep]:
            try:
                old.unlink()
            except OSError as error:
                raise describe(error, old) from None
        return path

    def snapshot(self, path: Path, episodes: int) -> Path:
        """Keep the checkpoint at ``path`` as ``snapshot_<episodes>.pt``, outside the rotation."""
        name = f"snapshot_{episodes:07d}.pt"
        self._link(path, name)
        return self.folder / name

    def _link(self, path: Path, name: str) -> None:
        """Point ``name`` at ``path``'s data (a hard link, swapped in atomically); a failure
        leaves ``name`` as it was and raises WriteError."""
        temporary = self.folder / f".{name}.tmp"
        try:
            temporary.unlink(missing_ok=True)
            os.link(path, temporary)
            os.replace(temporary, self.folder / name)
        except OSError as error:
            remove_quietly(temporary)
            raise describe(error, self.folder / name) from None
