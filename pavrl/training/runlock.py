"""One process per run folder (and per study folder): a lock held while it writes there.

:class:`RunLock` takes ``<folder>/.lock`` with an exclusive ``flock``, which the kernel
releases when the holding process ends, however it ends; the file itself names the holder
(pid, host, start time). A second process that would train into, resume or write the same
folder is refused with :class:`RunLockedError`, which names the holder. A lock file whose
flock is free but which still names a holder was left by a process that died (kill -9, a
lost machine): it is taken over, and :attr:`RunLock.took_over` says from whom.

``flock`` serializes processes on one machine (and on file systems that honour it across
machines); processes on different machines writing one NFS folder must not rely on it.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path

from pavrl.files import describe

LOCK_NAME = ".lock"


class RunLockedError(RuntimeError):
    """Another live process holds the folder's lock."""


def _holder_text(holder: dict) -> str:
    started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(holder.get("started", 0))))
    return f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, started {started}"


class RunLock:
    """The lock of ``folder`` (made if missing), held from :meth:`acquire` until :meth:`release`
    or the end of the process; ``what`` names the folder's kind in messages ("run", "study")."""

    def __init__(self, folder: str | Path, what: str = "run") -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self.took_over: str | None = None
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> RunLock:
        """Take the lock; raise RunLockedError naming the holder when a live process has it."""
        if self._fd is not None:
            return self
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise describe(error, self.path) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise RunLockedError(
                f"{self.folder}: this {self.what} is in use by {_holder_text(holder)}; wait for it "
                "to finish or stop it (nothing was changed)"
            ) from None
        previous = _read_holder(fd)
        if previous:  # a clean release empties the file: this holder died with the lock
            self.took_over = _holder_text(previous)
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(me).encode(), 0)
        except OSError as error:
            os.close(fd)
            raise describe(error, self.path) from None
        self._fd = fd
        return self

    def release(self) -> None:
        """Give the lock up (the file stays, emptied: the next holder finds no dead one)."""
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)
        except OSError:
            pass  # the next holder then reports a takeover, which is harmless
        os.close(self._fd)  # closing the last descriptor releases the flock
        self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read_holder(fd: int) -> dict:
    try:
        text = os.pread(fd, 4096, 0).decode()
        return json.loads(text) if text.strip() else {}
    except (OSError, ValueError):
        return {"pid": "?", "host": "?"}
