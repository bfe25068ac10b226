"""`acsla evaluate --backend ray`: the same rows as the local pool, written as they finish,
resumable, a dead worker's episode re-run once; the bad-input errors. One local Ray instance
(2 CPUs) serves the whole test session; without ray installed these tests are skipped."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from acsla import cluster
from acsla.cli import main
from acsla.evaluate import evaluate
from acsla.scenario import load_scenario

# Small and quick: 2 AUVs on 16 m x 16 m, 25 decision steps, 2 policies x 2 target counts x 3 seeds
K_MAX = 25
POLICIES, TARGETS, EPISODES = ["greedy", "random"], [2, 3], 3
ARGS = ["--scenario", "small", "--set", f"episode.k_max={K_MAX}", "--policy", *POLICIES, "--targets", *map(str, TARGETS), "--num-auvs", "2", "--episodes", str(EPISODES), "--workers", "2", "--no-progress"]
WALL = ("wall",)  # columns that time a run rather than describe it (none yet) are left out of comparisons


def scenario():
    return load_scenario("small", **{"episode.k_max": K_MAX})


def rows_of(out: Path) -> list[dict[str, str]]:
    """episodes.csv as written (text), sorted by episode, without timing columns."""
    with (out / "episodes.csv").open() as f:
        rows = [{k: v for k, v in r.items() if not k.startswith(WALL)} for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: (r["policy"], int(r["targets"]), int(r["num_auvs"]), int(r["seed"])))


def curves_of(out: Path) -> dict[str, bytes]:
    """Every stored curve and map of a results folder (its curves.npz), as bytes by key."""
    from acsla.curves import _stored

    stored = {key: value.tobytes() for key, value in sorted(_stored(out).items())}
    assert stored, f"no curves stored in {out}"
    return stored


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The local process pool's results for ARGS."""
    out = tmp_path_factory.mktemp("pool")
    assert main(["evaluate", *ARGS, "--out", str(out)]) == 0
    assert len(rows_of(out)) == len(POLICIES) * len(TARGETS) * EPISODES
    return out


def test_ray_backend_gives_the_local_pools_rows(ray_session, reference, tmp_path, capsys):
    out = tmp_path / "ray"
    assert main(["evaluate", *ARGS, "--backend", "ray", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ray: 2 workers on the Ray cluster at" in printed and "for 12 episodes (2 workers)" in printed
    assert rows_of(out) == rows_of(reference)
    assert curves_of(out) == curves_of(reference)  # entropy curves and final maps, byte for byte
    assert (out / "table1.md").read_text() == (reference / "table1.md").read_text()
    assert ray_session.available_resources().get("CPU") == 2  # the workers are gone


def test_ray_workers_keep_their_worlds(ray_session):
    """A worker builds one world per configuration and reuses it for every episode."""
    from acsla.evaluate import Job

    def worlds(job):  # runs on the worker (Ray ships this local function by value)
        from acsla import evaluate as ev

        ev.run_episode(job)
        return len(ev._ENVS), id(next(iter(ev._ENVS.values())))

    data = scenario().to_dict()
    ex = cluster.executor("ray", None, 1)
    with ex:
        answers = [ex.submit(worlds, Job(data, "greedy", 2, 2, seed)).result() for seed in range(3)]
    assert [n for n, _ in answers] == [1, 1, 1] and len({world for _, world in answers}) == 1


def test_killed_ray_workers_have_their_episodes_rerun(ray_session, reference, tmp_path):
    """SIGKILL both workers while their episodes run: Ray restarts them and re-runs those
    episodes; no row is lost and none is written twice."""
    ex = cluster.executor("ray", None, 2)
    killed: list[int] = []

    def kill_once(row):
        if not killed:
            assert ex.in_flight() >= 1  # an episode was running when its worker died
            for pid in ex.pids:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    rows = evaluate(scenario(), POLICIES, TARGETS, [2], EPISODES, 0, tmp_path, progress=False, on_row=kill_once, executor=ex)
    assert len(killed) == 2 and not any(Path(f"/proc/{pid}").exists() for pid in killed)
    assert len(rows) == len(POLICIES) * len(TARGETS) * EPISODES
    assert rows_of(tmp_path) == rows_of(reference)  # every episode once, each the same as the pool's


def test_ray_run_stopped_midway_resumes_to_the_same_rows(ray_session, reference, tmp_path):
    """A driver stopped after some rows (as by Ctrl-C) keeps them; the rerun does the rest."""
    seen = []

    def stop_after_three(row):
        seen.append(row)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        evaluate(scenario(), POLICIES, TARGETS, [2], EPISODES, 0, tmp_path, progress=False, on_row=stop_after_three, executor=cluster.executor("ray", None, 2))
    assert len(rows_of(tmp_path)) == 3
    deadline = time.monotonic() + 30  # the stopped workers free their CPUs
    while ray_session.available_resources().get("CPU") != 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    again = []
    evaluate(scenario(), POLICIES, TARGETS, [2], EPISODES, 0, tmp_path, progress=False, on_row=again.append, executor=cluster.executor("ray", None, 2))
    assert len(again) == len(POLICIES) * len(TARGETS) * EPISODES - 3
    assert rows_of(tmp_path) == rows_of(reference)


def test_a_killed_driver_on_a_cluster_loses_no_finished_episode(ray_session, reference, tmp_path):
    """`acsla evaluate --backend ray --address HOST:PORT` joins a running cluster (here the
    session's); `kill` on it mid-run leaves whole rows and frees the workers; a rerun (on the
    local pool) completes the run."""
    address = ray_session.get_runtime_context().gcs_address
    cmd = [sys.executable, "-m", "acsla.cli", "evaluate", *ARGS, "--backend", "ray", "--address", address, "--out", str(tmp_path)]
    cmd[cmd.index(f"episode.k_max={K_MAX}")] = "episode.k_max=60"  # longer episodes: the kill lands mid-run
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = tmp_path / "episodes.csv"
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline and (not csv_path.exists() or csv_path.read_text().count("\n") < 3):
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    proc.terminate()
    assert proc.wait(timeout=60) != 0
    text = csv_path.read_text()
    assert text.endswith("\n") and 3 <= text.count("\n") < 13  # header + whole rows, the run unfinished
    deadline = time.monotonic() + 30
    while ray_session.available_resources().get("CPU") != 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert ray_session.available_resources().get("CPU") == 2  # the dead driver's workers are gone
    done = text.count("\n") - 1
    again = []  # the rest on the local pool: the backends' rows are the same, so they mix
    evaluate(load_scenario("small", **{"episode.k_max": 60}), POLICIES, TARGETS, [2], EPISODES, 0, tmp_path, progress=False, on_row=again.append)
    rows = rows_of(tmp_path)
    assert len(again) == 12 - done and len(rows) == 12 and len({(r["policy"], r["targets"], r["seed"]) for r in rows}) == 12



def test_a_process_connected_to_ray_spawns_its_local_pool(ray_session, monkeypatch):
    """A fork of a process that holds Ray's gRPC threads once left its next GCS call hanging for
    ever (ray.cluster_resources(), after a local evaluation beside the session's Ray): such a
    process spawns its local workers; one without Ray forks them (they start faster)."""
    from acsla.evaluate import local_pool

    with local_pool(1) as pool:
        assert pool._mp_context.get_start_method() == "spawn"  # noqa: SLF001
        assert pool.submit(os.getpid).result(timeout=120) != os.getpid()
    monkeypatch.setitem(sys.modules, "ray", None)
    with local_pool(1) as pool:
        assert pool._mp_context.get_start_method() == "fork"  # noqa: SLF001

# --- bad input: one line on stderr, exit 2, nothing written -----------------------------------
def _refused(capsys, out: Path, *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("acsla: error: ") and len(err.splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert not out.exists()


def test_missing_ray_extra_is_one_line_saying_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails as without the extra
    out = tmp_path / "none"
    assert main(["evaluate", *ARGS, "--backend", "ray", "--out", str(out)]) == 2
    _refused(capsys, out, "--backend", 'pip install -e ".[ray]"')


def test_ray_loads_with_grpc_fork_support_unless_the_user_set_it(monkeypatch):
    """The driver forks local pools beside its Ray connection (bench ray, sweeps): gRPC must load
    fork-safe, while a user's own setting stays."""
    monkeypatch.delenv("GRPC_ENABLE_FORK_SUPPORT", raising=False)
    monkeypatch.setenv("GRPC_POLL_STRATEGY", "epoll1")
    cluster.import_ray()
    assert os.environ["GRPC_ENABLE_FORK_SUPPORT"] == "1" and os.environ["GRPC_POLL_STRATEGY"] == "epoll1"


def test_address_needs_the_ray_backend(tmp_path, capsys):
    out = tmp_path / "none"
    assert main(["evaluate", *ARGS, "--address", "auto", "--out", str(out)]) == 2
    _refused(capsys, out, "--address", "--backend ray")


def test_more_workers_than_the_cluster_has_cpus(ray_session, tmp_path, capsys):
    out = tmp_path / "none"
    assert main(["evaluate", *ARGS, "--backend", "ray", "--workers", "3", "--out", str(out)]) == 2
    _refused(capsys, out, "--workers", "2 CPUs")


def test_workers_without_the_package(ray_session, tmp_path, capsys, monkeypatch):
    """Workers on which the package does not import, or is another version of it than the
    driver's, are refused before any episode runs. (Ray puts the driver's folder first on the
    workers' path, so the stand-ins here are packages of other names.)"""
    monkeypatch.setattr(cluster, "PACKAGE", "acsla_not_installed")
    out = tmp_path / "none"
    assert main(["evaluate", *ARGS, "--backend", "ray", "--workers", "1", "--out", str(out)]) == 2
    _refused(capsys, out, "--address", "cannot import acsla_not_installed", "No module named", "install this checkout on every node")
    for side in ("driver", "workers"):  # one package name, different code on each side
        (tmp_path / side / "acsla_stand_in").mkdir(parents=True)
        (tmp_path / side / "acsla_stand_in" / "__init__.py").write_text(f"SIDE = {side!r}\n")
    monkeypatch.setattr(cluster, "PACKAGE", "acsla_stand_in")
    monkeypatch.syspath_prepend(str(tmp_path / "driver"))
    monkeypatch.setattr(cluster, "RUNTIME_ENV", {"env_vars": {**cluster.RUNTIME_ENV["env_vars"], "PYTHONPATH": str(tmp_path / "workers")}})
    assert main(["evaluate", *ARGS, "--backend", "ray", "--workers", "1", "--out", str(out)]) == 2
    _refused(capsys, out, "--address", "run another acsla_stand_in", str(tmp_path / "workers"), str(tmp_path / "driver"))
    deadline = time.monotonic() + 30  # the refused workers are stopped
    while ray_session.available_resources().get("CPU") != 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert ray_session.available_resources().get("CPU") == 2


def test_unreachable_address_is_one_line(tmp_path):
    """(A subprocess: in this one Ray is already up.)"""
    import socket

    with socket.socket() as s:  # a local port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "none"
    proc = subprocess.run([sys.executable, "-m", "acsla.cli", "evaluate", *ARGS, "--backend", "ray", "--address", f"127.0.0.1:{port}", "--out", str(out)], capture_output=True, text=True, timeout=120)
    if "ray is not installed" in proc.stderr:
        pytest.skip("ray is not installed")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"acsla: error: --address: no Ray cluster answers at 127.0.0.1:{port}") and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "ray start --head" in proc.stderr and not out.exists()


def test_executor_hands_out_one_episode_per_worker(ray_session):
    """Each worker runs one episode at a time; a queue waits on the driver (so a slow episode
    holds nothing up) and cancelled jobs never run."""
    ex = cluster.executor("ray", None, 2, quiet=True)
    futures = [ex.submit(time.sleep, 0.3) for _ in range(4)]
    assert ex.in_flight() == 2
    ex.shutdown(wait=False, cancel_futures=True)
    assert all(f.cancelled() for f in futures[2:])
    with pytest.raises(RuntimeError):
        ex.submit(time.sleep, 0)
    np.testing.assert_equal(ray_session.is_initialized(), True)  # the session's Ray stays up
