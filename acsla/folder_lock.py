"""One run per output folder: an exclusive lock on `<folder>/.acsla.lock` for the run's lifetime.

The lock is flock(2) on the file, so the kernel drops it when the holder exits in any way (a
SIGKILLed run leaves the folder free to resume); the file itself only names the last holder
(pid, host, start time) for the error a second run prints. Forked children (the evaluator's worker
processes) close their copy, so a worker that outlives a killed parent does not keep the lock.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from acsla.config import ConfigError

LOCK_NAME = ".acsla.lock"
_held: set[int] = set()  # descriptors this process holds locks through


def _close_inherited() -> None:
    for fd in _held:
        with contextlib.suppress(OSError):
            os.close(fd)
    _held.clear()


os.register_at_fork(after_in_child=_close_inherited)


def _holder_text() -> str:
    started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    return f"pid {os.getpid()} on {socket.gethostname()}, started {started}"


@contextlib.contextmanager
def hold(folder: Path, option: str = "--out") -> Iterator[Path]:
    """Hold `folder` for this run, or raise ConfigError (naming `option` and the holder) if
    another run holds it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 4096).decode("utf-8", "replace").strip() or "unknown holder"
        os.close(fd)
        raise ConfigError(option, f"{folder} is in use by another run ({holder}); wait for it to end or use another folder") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, (_holder_text() + "\n").encode())
        _held.add(fd)
        yield path
    finally:
        _held.discard(fd)
        os.close(fd)  # closing the last descriptor releases the lock
