"""The TorchRL env's scenarios split over K processes (`env.processes` = K > 1): the driver and
K - 1 long-lived workers.

Why processes: the Python of the search layer and of the world between MuJoCo's calls holds the
GIL, so threads stepping the batched scenarios did not overlap (0.86x on 2 threads, as the
earlier `acsla bench train` measured). The B scenarios fall into K contiguous slices; the driver
keeps the first (a ScenarioBatch, acsla/scenario_batch.py) and each worker owns one of the
others. For every request the driver sends each worker the method's name and its slice of the
arguments, runs the method on its own slice meanwhile, then joins the results along the batch.
Replies are pickled through a socket pair: a step's observations are ~65 kB per scenario, but
pickling them is cheap next to the step (observations in shared memory were tried: no
measurable gain).

A worker is a fresh interpreter (`python -c`, as multiprocessing's spawn, so safe with torch
loaded in the driver) that imports only the search layer, with one thread for OpenMP / OpenBLAS /
MKL. multiprocessing's spawn and forkserver are not used because they re-run the driver's
__main__ in every worker: a script without an `if __name__ == "__main__"` guard would fail.
Workers end on close(), when the env is garbage collected, at interpreter exit, and by
themselves when the driver dies (their socket reads end of file). A worker that dies is reported
as an EnvWorkerError naming it; an exception inside one reaches the driver as itself.
"""
from __future__ import annotations

import os
import pickle
import signal
import socket
import subprocess
import sys
import traceback
import weakref
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from acsla.scenario_batch import ScenarioBatch

ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}  # read when the libraries load
CLOSE_TIMEOUT = 5.0  # s a worker gets to leave after "close" before it is killed
PACKAGE_ROOT = str(Path(__file__).resolve().parent.parent)  # the workers import this acsla
Layout = dict[str, tuple[tuple[int, ...], str]]  # observation key -> (shape, dtype)


class EnvWorkerError(RuntimeError):
    """A worker process died (errors raised inside a worker reach the driver as themselves, the
    worker's traceback attached as a note)."""


def serve(fd: int) -> None:
    """A worker's life (its interpreter runs `serve(fd)`): build the slice the driver sends, then
    run the driver's requests until "close" or until the driver is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the driver decides
    conn = Connection(fd)
    try:
        scenario, indices, seed = conn.recv()
        batch = ScenarioBatch(scenario, indices, seed)
        reply = ("ok", batch.observation_layout())
    except (EOFError, OSError):
        return
    except Exception as err:  # noqa: BLE001 (the driver raises it)
        conn.send(_error(err))
        return
    while True:
        try:
            conn.send(reply)
            method, args = conn.recv()
        except (EOFError, OSError):  # the driver has gone
            return
        if method == "close":
            return
        try:
            reply = ("ok", getattr(batch, method)(*args))
        except Exception as err:  # noqa: BLE001
            reply = _error(err)


def _error(err: Exception) -> tuple:
    """An error reply (called while handling it): the exception itself if it survives pickling
    (the driver raises the same type as the in-process env would), else its text."""
    try:
        pickle.loads(pickle.dumps(err))
    except Exception:  # noqa: BLE001
        err = EnvWorkerError(f"{type(err).__name__}: {err}")
    return ("error", err, traceback.format_exc())


def _start(scenario, indices: range, seed: int) -> tuple[subprocess.Popen, Connection]:
    """One worker interpreter and the driver's end of its socket, the slice already sent."""
    ours, theirs = socket.socketpair()
    path = os.pathsep.join(filter(None, (PACKAGE_ROOT, os.environ.get("PYTHONPATH"))))
    env = {**os.environ, **ONE_THREAD, "PYTHONPATH": path}
    # os._exit: nothing to save at the end, and a normal interpreter exit tears MuJoCo and
    # dm_control down for half a second
    code = f"import os, sys; from acsla.env_workers import serve; serve({theirs.fileno()}); sys.stdout.flush(); sys.stderr.flush(); os._exit(0)"
    with theirs:  # the worker holds the only other end: its death reads as end of file here
        # -P: no working folder on sys.path, so the worker imports the driver's acsla (PACKAGE_ROOT)
        process = subprocess.Popen([sys.executable, "-P", "-c", code], pass_fds=(theirs.fileno(),), env=env, stdin=subprocess.DEVNULL)
    conn = Connection(ours.detach())
    conn.send((scenario, indices, seed))
    return process, conn


def _shutdown(processes: list[subprocess.Popen], conns: list[Connection]) -> None:
    """Ask every worker to leave, then kill those that do not (also run by the finalizer)."""
    for conn in conns:
        try:
            conn.send(("close", ()))
        except OSError:
            pass
    for process in processes:
        try:
            process.wait(CLOSE_TIMEOUT)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    for conn in conns:
        conn.close()


def split(num_envs: int, processes: int) -> list[range]:
    """Contiguous slices of the B scenarios, sizes differing by at most one."""
    edges = np.linspace(0, num_envs, processes + 1).round().astype(int)
    return [range(a, b) for a, b in zip(edges[:-1], edges[1:])]


class SplitBatch:
    """The `num_envs` scenarios split over `processes` processes: slice 0 in this one (the
    driver), each other slice in a worker. The driver steps its own slice while the workers step
    theirs, so the workers' messages travel while it computes, and on 2 cores no process waits
    idle for the others (measured faster than `processes` workers beside an idle driver)."""

    def __init__(self, scenario, num_envs: int, seed: int, processes: int):
        if processes < 2:
            raise ValueError(f"SplitBatch needs 2 processes or more (1 is a plain ScenarioBatch), got {processes}")
        self.slices = split(num_envs, processes)
        self.processes, self.conns = [], []
        self._finalizer = weakref.finalize(self, _shutdown, self.processes, self.conns)
        self._broken: str | None = None
        try:
            for indices in self.slices[1:]:
                process, conn = _start(scenario, indices, seed)
                self.processes.append(process)
                self.conns.append(conn)
            self.local = ScenarioBatch(scenario, self.slices[0], seed)  # while the workers build theirs
            self._gather()  # each worker's observation layout: its slice is built
        except BaseException:
            self.close()
            raise

    def observation_layout(self) -> Layout:
        """The whole batch's (B, N, ...) observation shapes and dtypes."""
        return {key: ((self.slices[-1].stop, *shape[1:]), dtype) for key, (shape, dtype) in self.local.observation_layout().items()}

    @property
    def pids(self) -> list[int]:
        """The workers' process ids."""
        return [p.pid for p in self.processes]

    def call(self, method: str, *args) -> Any:
        """ScenarioBatch.`method` on every slice: numpy arguments are split along their first axis
        (the batch), others go to every slice; array results are joined along the batch,
        dictionaries key by key, and None stays None."""
        if self._broken is not None:
            raise EnvWorkerError(self._broken)
        for k, conn in enumerate(self.conns, start=1):
            try:
                conn.send((method, self._part(k, args)))
            except OSError:
                self._died(k)
        try:
            local = getattr(self.local, method)(*self._part(0, args))
        except BaseException:
            self._drain()
            raise
        return join([local, *self._gather()])

    def _part(self, k: int, args: tuple) -> tuple:
        return part(args, self.slices[k])

    def _gather(self) -> list:
        """Every worker's reply to the last request; the first error, if any, raised after all
        have answered (so that the sockets stay in step)."""
        replies = []
        for k, conn in enumerate(self.conns, start=1):
            try:
                replies.append(conn.recv())
            except (EOFError, OSError):
                self._died(k)
        for k, reply in enumerate(replies, start=1):
            if reply[0] == "error":
                err = reply[1]
                err.add_note(f"raised in env worker {k} (scenarios {self._range(k)}):\n{reply[2]}")
                raise err
        return [reply[1] for reply in replies]

    def _drain(self) -> None:
        """The workers' replies to a request that failed in this process, dropped (a dead worker
        still marks the batch broken)."""
        try:
            self._gather()
        except Exception:  # noqa: BLE001
            pass

    def _died(self, k: int) -> None:
        process = self.processes[k - 1]
        try:
            code = process.wait(1.0)
        except subprocess.TimeoutExpired:
            code = None
        self._broken = f"env worker {k} (pid {process.pid}, scenarios {self._range(k)}) died (exit code {code}); the env cannot continue: close it"
        raise EnvWorkerError(self._broken)

    def _range(self, k: int) -> str:
        indices = self.slices[k]
        return f"{indices.start}-{indices.stop - 1}"

    def close(self) -> None:
        self._finalizer()


def part(args: tuple, indices: range) -> tuple:
    """One slice's arguments: numpy arrays cut along the batch, anything else as it is."""
    return tuple(a[indices.start:indices.stop] if isinstance(a, np.ndarray) else a for a in args)


def join(parts: list) -> Any:
    """The slices' results as one batch's (see SplitBatch.call)."""
    first = parts[0]
    if isinstance(first, dict):
        return {key: join([p[key] for p in parts]) for key in first}
    if first is None:
        return None
    return np.concatenate(parts)
