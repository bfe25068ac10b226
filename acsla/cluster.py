"""`acsla evaluate --backend ray [--address auto|HOST:PORT]`: the episodes on a Ray cluster.

Each of the `--workers` workers is a Ray actor: one long-lived process that keeps one MuJoCo world
per configuration (acsla.evaluate's per-process cache, as in a worker of the local pool), so a
world is built once per worker and configuration. The driver (the `acsla evaluate` process) hands
each episode to an idle actor and writes the row that comes back to episodes.csv itself, as with
the local pool, so a run stays resumable and a killed driver loses no finished episode. An actor
whose process dies is restarted by Ray (max_restarts) and its episode re-run on it
(max_task_retries); the seeded episode gives the same row again.

Without --address a local Ray instance of `--workers` CPUs is started (and stopped at the end);
`--address auto` joins the cluster this node belongs to (`ray start --head` / `ray start
--address`), HOST:PORT names a head node. Every node must have this checkout's acsla (and its
models/ and assets/ folders) importable by its workers: this is checked before anything runs.
docs/cluster.md has the steps.
"""
from __future__ import annotations

import os
import socket
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from typing import Any, Callable

from acsla.config import ConfigError

RAY_REQUIREMENT = "ray[default]>=2.60,<2.61"  # the releases tested (pyproject.toml's [ray] extra)
INSTALL = 'pip install -e ".[ray]"'
# Every worker: one thread for the numerics (the episodes are the parallelism), EGL off-screen.
RUNTIME_ENV: dict[str, Any] = {"env_vars": {"OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}}
# The driver: gRPC's fork support, so that a process that holds a Ray connection can still fork
# (the local pool beside Ray in `acsla bench ray` and a sweep, env workers): without it the
# driver's next call to Ray's GCS can hang for ever (grpc/grpc#31885; Ray sets the same for its
# own workers, and ray-project/ray#65984 for drivers). gRPC reads them when it first loads.
GRPC_FORK_SAFE = {"GRPC_ENABLE_FORK_SUPPORT": "1", "GRPC_POLL_STRATEGY": "poll"}
PACKAGE = "acsla"  # what the workers must import
TASK_RETRIES = 3  # an episode whose worker died is run up to this many more times
CONNECT_TIMEOUT = 5.0  # s: a head node that does not accept a TCP connection by then is unreachable
READY_TIMEOUT = 300.0  # s for the workers to start (a new node may first have to build a runtime env)
POLL = 0.2  # s between looks for new episodes to wait on


def fork_safe_grpc() -> None:
    """GRPC_FORK_SAFE into the environment, where not set already."""
    for name, value in GRPC_FORK_SAFE.items():
        os.environ.setdefault(name, value)


def import_ray():
    """Ray (its gRPC fork-safe where it loads first here), or the one-line error that says how to
    install the extra."""
    fork_safe_grpc()
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend", f"ray is not installed: {INSTALL} (or pip install '{RAY_REQUIREMENT}')") from None
    return ray


def executor(backend: str, address: str | None, workers: int, quiet: bool = False) -> RayExecutor | None:
    """The executor `acsla evaluate --backend` names: None for the local process pool, or Ray
    workers that are up and run this checkout's acsla. A bad backend, address or cluster is a
    ConfigError, raised before anything is written."""
    if backend == "local":
        if address is not None:
            raise ConfigError("--address", "only with --backend ray")
        return None
    if backend != "ray":
        raise ConfigError("--backend", f"unknown backend {backend!r} (local or ray)")
    ray = import_ray()
    start = time.perf_counter()
    owner = not ray.is_initialized()
    if owner:
        _connect(ray, address, workers)
    try:
        ex = _start(ray, workers, owner)
    except BaseException:
        if owner:
            ray.shutdown()
        raise
    if not quiet:
        where = "a local Ray instance" if owner and address is None else f"the Ray cluster at {ray.get_runtime_context().gcs_address}"
        print(f"ray: {workers} workers on {where} ready in {time.perf_counter() - start:.1f} s")
    return ex


def _connect(ray, address: str | None, workers: int) -> None:
    import logging

    if address is None:  # a local instance just for this run
        ray.init(address="local", num_cpus=workers, include_dashboard=False, logging_level=logging.ERROR)
        return
    target = _bootstrap_address(address)
    hint = "start one with `ray start --head` (docs/cluster.md), or leave --address out for a local instance"
    if target is None:
        raise ConfigError("--address", f"no running Ray cluster found for {address!r}: {hint}")
    host, _, port = target.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT).close()
    except (OSError, ValueError) as err:  # Ray itself would retry for minutes
        where = address if target == address else f"{address} ({target})"
        raise ConfigError("--address", f"no Ray cluster answers at {where}: {err}; {hint}") from None
    with _stderr_captured() as captured:  # Ray's core logs every failed attempt there itself
        try:
            ray.init(address=address, logging_level=logging.ERROR)  # as given: only `auto` lets Ray send this node's token
            error = None
        except (ConnectionError, RuntimeError, ValueError) as err:
            error = " ".join(str(err).split())
            said = [line.split(": ", 1)[-1] for line in captured() if "error" in line.lower()]
    if error is not None:
        cause = f"{error}: {said[-1]}" if said else error
        auth = "; a cluster with token authentication (Ray's default) also needs RAY_AUTH_MODE=token and its token (~/.ray/auth_token or RAY_AUTH_TOKEN)" if address != "auto" else ""
        raise ConfigError("--address", f"cannot join the Ray cluster at {address} ({cause}){auth}")


@contextmanager
def _stderr_captured() -> Iterator[Callable[[], list[str]]]:
    """Send file descriptor 2 (where Ray's C++ core logs) to a temporary file for a while; yields
    a function that returns the lines it caught."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as f:
        os.dup2(f.fileno(), 2)

        def lines() -> list[str]:
            f.seek(0)
            return f.read().decode(errors="replace").splitlines()

        try:
            yield lines
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)


def _bootstrap_address(address: str) -> str | None:
    """HOST:PORT of the head node `address` names (`auto`: the cluster running on this node)."""
    if address.startswith("ray://"):  # Ray Client: its server's host and port
        return address.removeprefix("ray://")
    try:
        from ray._private.services import canonicalize_bootstrap_address
    except ImportError:  # a Ray without it: take the address as given
        return None if address == "auto" else address
    try:
        return canonicalize_bootstrap_address(address)
    except ConnectionError:
        return None
    except ValueError as err:
        raise ConfigError("--address", f"{err}: give auto or HOST:PORT") from None


def _start(ray, workers: int, owner: bool) -> RayExecutor:
    cpus = ray.cluster_resources().get("CPU", 0)
    if cpus < workers:
        raise ConfigError("--workers", f"the Ray cluster has {cpus:g} CPUs, {workers} workers need one each: use --workers {int(cpus)} or add nodes")
    Worker = ray.remote(_worker_class()).options(num_cpus=1, max_restarts=-1, max_task_retries=TASK_RETRIES, runtime_env=RUNTIME_ENV)
    actors = [Worker.remote() for _ in range(workers)]
    probe = _package_probe()
    try:
        answers = ray.get([a.call.remote(probe, PACKAGE) for a in actors], timeout=READY_TIMEOUT)
    except ray.exceptions.GetTimeoutError:
        _kill(ray, actors)
        raise ConfigError("--workers", f"the Ray workers did not start within {READY_TIMEOUT:.0f} s (see `ray status`)") from None
    except ray.exceptions.RayError as err:
        _kill(ray, actors)
        raise ConfigError("--address", f"the Ray workers failed to start: {_last_line(err)}") from None
    # Every worker must run the driver's acsla, with the same code and data: else its rows
    # would differ from the local pool's, or it could not run an episode at all.
    mine = probe(PACKAGE)
    for node, digest, where, _ in answers:
        problem = None
        if digest is None:
            problem = f"the Ray workers on {node} cannot import {PACKAGE} ({where}): install this checkout on every node ({INSTALL}), see docs/cluster.md"
        elif digest != mine[1]:
            problem = f"the Ray workers on {node} run another {PACKAGE} ({where}) than this driver ({mine[2]}): install this checkout on every node, see docs/cluster.md"
        if problem:
            _kill(ray, actors)
            raise ConfigError("--address", problem)
    return RayExecutor(ray, actors, [pid for *_, pid in answers], owner)


def _kill(ray, actors: list) -> None:
    for actor in actors:
        ray.kill(actor, no_restart=True)


def _last_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return lines[-1] if lines else type(err).__name__


def _package_probe() -> Callable[[str], tuple[str, str | None, str, int]]:
    """A function that tells (node, fingerprint of the package's code and data or None, where it
    is or why it does not import, process id). It is made locally, so Ray ships it by value: it
    runs on a worker that cannot import acsla, or has another version of it."""

    def probe(name: str):
        import hashlib
        import importlib
        import os
        import platform
        from pathlib import Path

        try:
            module = importlib.import_module(name)
        except Exception as err:  # noqa: BLE001 (ImportError, or whatever the package's import raised)
            return platform.node(), None, " ".join(f"{type(err).__name__}: {err}".split()), os.getpid()
        package = Path(module.__file__).resolve().parent
        digest = hashlib.sha256()
        files = [*package.rglob("*.py"), *package.rglob("*.yaml")]
        for folder in ("models", "assets"):  # the hulls, arena and heightmaps beside the package
            files += [p for p in (package.parent / folder).rglob("*") if p.is_file()]
        for path in sorted(p for p in files if "__pycache__" not in p.parts):
            digest.update(path.relative_to(package.parent).as_posix().encode() + b"\0" + path.read_bytes())
        return platform.node(), digest.hexdigest(), str(package), os.getpid()

    return probe


def _worker_class() -> type:
    """The Ray actor class, made locally so that Ray ships it by value: a worker starts (and
    reports) even on a node where acsla does not import."""

    class EpisodeWorker:
        """Runs the episodes it is handed; acsla.evaluate keeps its worlds between them."""

        def __init__(self) -> None:
            import os

            os.environ.setdefault("OMP_NUM_THREADS", "1")  # a torch imported later (checkpoints) takes one thread

        def call(self, fn: Callable, *args, **kwargs):
            return fn(*args, **kwargs)

    return EpisodeWorker


class RayExecutor(Executor):
    """A concurrent.futures executor over Ray actors: each episode goes to an idle actor (at most
    one in flight per actor, so a slow episode never holds up a queue behind it); a background
    thread waits on the episodes in flight and hands the next one out. Re-running the episode
    of a dead actor is Ray's (max_restarts, max_task_retries), not this class's."""

    def __init__(self, ray, actors: list, pids: list[int], owns_session: bool) -> None:
        self._ray = ray
        self.actors = actors
        self.pids = pids  # the actors' first processes (a test kills them)
        self._owns = owns_session
        self._idle = deque(actors)
        self._queue: deque = deque()  # (future, fn, args, kwargs) waiting for an idle actor
        self._running: dict = {}  # ObjectRef -> (actor, future)
        self._lock = threading.RLock()
        self._wake = threading.Event()
        self._stopping = False
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name="ray-episodes", daemon=True)
        self._thread.start()

    @property
    def ray(self):
        """The ray module these actors run under (for callers that talk to `actors` directly)."""
        return self._ray

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        future: Future = Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot submit to a RayExecutor after shutdown")
            self._queue.append((future, fn, args, kwargs))
            self._dispatch()
        self._wake.set()
        return future

    def in_flight(self) -> int:
        """Episodes handed to a worker and not back yet."""
        with self._lock:
            return len(self._running)

    def _dispatch(self) -> None:  # under the lock
        while self._idle and self._queue and not self._stopping:
            future, fn, args, kwargs = self._queue.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            actor = self._idle.popleft()
            self._running[actor.call.remote(fn, *args, **kwargs)] = (actor, future)

    def _loop(self) -> None:
        ray = self._ray
        while not self._stopping:
            with self._lock:
                refs = list(self._running)
            if not refs:
                self._wake.wait(POLL)
                self._wake.clear()
                continue
            ready, _ = ray.wait(refs, num_returns=1, timeout=POLL)
            for ref in ready:
                try:
                    value, error = ray.get(ref), None
                except Exception as err:  # noqa: BLE001 (the episode's error, or its actor's death beyond the retries)
                    value, error = None, err
                with self._lock:
                    actor, future = self._running.pop(ref)
                    self._idle.append(actor)
                    self._dispatch()
                if error is None:
                    future.set_result(value)
                else:
                    future.set_exception(error)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            if self._closed and self._stopping:
                return
            self._closed = True
            if cancel_futures:
                for future, *_ in self._queue:
                    future.cancel()
                self._queue.clear()
            pending = [f for f, *_ in self._queue] + [f for _, f in self._running.values()]
        if wait:
            for future in pending:
                try:
                    future.exception()
                except BaseException:  # noqa: BLE001 (cancelled)
                    pass
        with self._lock:
            self._stopping = True
            running = [f for _, f in self._running.values()]
        self._wake.set()
        self._thread.join()
        for actor in self.actors:  # ends the episodes in flight too
            self._ray.kill(actor, no_restart=True)
        for future in running:
            if not future.done():
                future.set_exception(RuntimeError("the Ray workers were stopped"))
        if self._owns:
            self._ray.shutdown()



# --- the figures of docs/cluster.md --------------------------------------------------------------
def bench(scenario, policies: list[str], targets: list[int], num_auvs: list[int], episodes: int, repeats: int = 2, out=print) -> dict[str, dict[str, float]]:
    """The same evaluation on the local pool and on Ray workers of a local Ray instance (2 CPUs),
    1 and 2 workers each, at `episodes` and 2 x `episodes` per cell. A run's wall time counts its
    workers' start (the pool's fork and imports, the actors' start) and its episodes; the
    difference of the two sizes gives the cost per episode (start-up cancels) and the rest the
    start. Best of `repeats`, the runs taking turns. Checks that every run wrote the same rows."""
    import csv
    import logging
    import shutil
    from pathlib import Path

    from acsla.bench import _interleaved
    from acsla.evaluate import evaluate

    ray = import_ray()
    work = Path(tempfile.mkdtemp(prefix="acsla-bench-ray-"))
    cells = len(policies) * len(targets) * len(num_auvs)
    rows: dict[str, set] = {}

    def round_of(backend: str, workers: int, size: int) -> Callable[[], float]:
        def run() -> float:
            folder = work / f"{backend}{workers}_{size}"
            shutil.rmtree(folder, ignore_errors=True)
            begin = time.perf_counter()
            evaluate(scenario, policies, targets, num_auvs, size, 0, folder, workers=workers, progress=False, executor=executor(backend, None, workers, quiet=True))
            wall = time.perf_counter() - begin
            with (folder / "episodes.csv").open() as f:
                rows[f"{backend}{workers}_{size}"] = {tuple(r.values()) for r in csv.DictReader(f)}
            return wall

        return run

    begin = time.perf_counter()
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level=logging.ERROR)
    init = time.perf_counter() - begin
    configs = [(b, w) for w in (1, 2) for b in ("local", "ray")]
    try:
        best = _interleaved({(b, w, n): round_of(b, w, n) for b, w in configs for n in (episodes, 2 * episodes)}, repeats)
        trip = _round_trips(scenario.to_dict())
    finally:
        ray.shutdown()
        shutil.rmtree(work, ignore_errors=True)
    same = all(rows[f"{b}{w}_{n}"] == rows[f"local1_{n}"] for b, w in configs for n in (episodes, 2 * episodes))
    figures = {}
    for b, w in configs:
        per = (best[(b, w, 2 * episodes)] - best[(b, w, episodes)]) / (cells * episodes)
        figures[f"{b} {w}"] = {"per_episode": per, "start": best[(b, w, episodes)] - per * cells * episodes, "wall": best[(b, w, 2 * episodes)]}
    out(f"{cells} cells ({', '.join(policies)}; targets {targets}; AUVs {num_auvs}; k_max {scenario.episode.k_max}) x {episodes} and {2 * episodes} episodes, best of {repeats}; the same rows from every run: {same}")
    out(f"round trip of an empty call carrying a job's scenario (median of 200, one worker): local pool {1000 * trip['local']:.1f} ms, Ray {1000 * trip['ray']:.1f} ms")
    out(f"ray.init (a local instance of 2 CPUs, once per cluster): {init:.1f} s; load average now {', '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    out("| backend | workers | wall s, 2 x episodes | start s | s per episode | throughput vs local pool | overhead per episode (ms) |\n|---|---|---|---|---|---|---|")
    for name, f in figures.items():
        b, w = name.split()
        pool = figures[f"local {w}"]["per_episode"]
        out(f"| {b} | {w} | {f['wall']:.1f} | {f['start']:.1f} | {f['per_episode']:.3f} | {pool / f['per_episode']:.2f} | {1000 * (f['per_episode'] - pool):+.0f} |")
    return {**figures, "init": {"s": init}, "same": {"rows": float(same)}}


def _round_trips(payload: dict, calls: int = 200) -> dict[str, float]:
    """Median seconds from submit() to result() of `len(payload)` on one worker of each backend:
    the cost of handing an episode over and taking its result back, without the episode."""
    from acsla.evaluate import local_pool

    def median(ex) -> float:
        ex.submit(len, payload).result()  # warm
        times = []
        for _ in range(calls):
            begin = time.perf_counter()
            ex.submit(len, payload).result()
            times.append(time.perf_counter() - begin)
        ex.shutdown()
        return sorted(times)[calls // 2]

    return {"local": median(local_pool(1)), "ray": median(executor("ray", None, 1, quiet=True))}


def main(argv: list[str] | None = None) -> int:
    import argparse

    from acsla.scenario import load_scenario

    parser = argparse.ArgumentParser(prog="python -m acsla.cluster", description="bench: the local process pool against local Ray workers, 1 and 2 of each")
    parser.add_argument("what", choices=["bench"])
    parser.add_argument("--scenario", default="small")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--policy", nargs="+", default=["greedy", "lawnmower"])
    parser.add_argument("--targets", nargs="+", type=int, default=[2, 3])
    parser.add_argument("--num-auvs", nargs="+", type=int, default=[2])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    from acsla.config import parse_assignment

    try:
        scenario = load_scenario(args.scenario, dict(parse_assignment(a) for a in args.overrides))
        bench(scenario, args.policy, args.targets, args.num_auvs, args.episodes, args.repeats)
    except ConfigError as err:
        print(f"acsla: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
