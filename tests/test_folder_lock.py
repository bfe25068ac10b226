"""One run per output folder: a second run refuses (exit 2, naming the holder); a killed holder
leaves the folder resumable."""
import csv
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from acsla.cli import main
from acsla.config import ConfigError
from acsla.folder_lock import hold


def test_a_held_folder_refuses_a_second_holder_until_released(tmp_path):
    with hold(tmp_path, "--out"):
        with pytest.raises(ConfigError) as err, hold(tmp_path, "--out"):
            pass
    message = str(err.value)
    assert message.startswith("--out: ") and f"pid {os.getpid()} on {socket.gethostname()}, started " in message and "\n" not in message
    with hold(tmp_path):  # released on exit
        pass


def test_a_forked_child_does_not_keep_the_lock(tmp_path):
    """The evaluator's workers are forked: one still running after its parent was killed must
    not keep the folder locked."""
    ready, started = os.pipe()
    with hold(tmp_path):
        child = os.fork()
        if child == 0:  # the worker: lives on for a while, holding whatever it inherited
            os.write(started, b"!")  # os.fork has returned here, so the at-fork handlers have run
            time.sleep(5)
            os._exit(0)
    os.read(ready, 1)
    try:
        with hold(tmp_path):  # the parent is gone (released), the child still runs
            assert os.waitpid(child, os.WNOHANG) == (0, 0)
    finally:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
        os.close(ready)
        os.close(started)


@pytest.mark.parametrize("command", [
    ["evaluate", "--policy", "random", "--targets", "2", "--episodes", "1", "--no-progress", "--out", "{folder}"],
    ["train", "dqn", "run.out={folder}", "run.total_steps=2", "--no-progress"],
])
def test_cli_refuses_a_folder_another_run_holds(tmp_path, capsys, command):
    folder = tmp_path / "run"
    with hold(folder):
        assert main([a.replace("{folder}", str(folder)) for a in command]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"is in use by another run (pid {os.getpid()} on " in err
    assert sorted(p.name for p in folder.iterdir()) == [".acsla.lock"]  # nothing written


def _rows(path):
    """The complete rows on file (a kill may leave a torn last line, which a resume cuts)."""
    lines = [line for line in path.read_text().splitlines(keepends=True) if line.endswith("\n")]
    return [(r["policy"], r["targets"], r["num_auvs"], r["seed"]) for r in csv.DictReader(lines)]


def test_second_process_exits_2_and_a_killed_holder_leaves_the_folder_resumable(tmp_path, capsys):
    """The holder is a process of its own (it is killed); the second run and the resume are this
    one, through the CLI's main (its return value is the exit code)."""
    out = tmp_path / "ev"
    args = ["evaluate", "--policy", "random", "--targets", "2", "--workers", "1", "--set", "episode.k_max=40", "--out", str(out), "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    holder = subprocess.Popen([sys.executable, "-m", "acsla.cli", *args, "--episodes", "200"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not ((out / "episodes.csv").exists() and len(_rows(out / "episodes.csv")) >= 1):
            assert holder.poll() is None
            time.sleep(0.2)
        capsys.readouterr()
        assert main([*args, "--episodes", "200"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"is in use by another run (pid {holder.pid} on {socket.gethostname()}, started " in err
    finally:
        os.killpg(holder.pid, signal.SIGKILL)  # the holder and its worker: no chance to clean up
        holder.wait(timeout=30)
    kept = _rows(out / "episodes.csv")
    assert kept and len(set(kept)) == len(kept)
    total = len(kept) + 2
    assert main([*args, "--episodes", str(total)]) == 0
    assert f"for 2 episodes (1 workers), {len(kept)} more were already in {out}" in capsys.readouterr().out
    rows = _rows(out / "episodes.csv")
    assert len(rows) == len(set(rows)) == total and rows[: len(kept)] == kept
    # the killed run's staged curves and the resumed run's are merged into the one file
    from acsla.curves import Curves
    from acsla.evaluate import curve_name

    assert not (out / "curves").exists()
    stored = Curves(out)
    assert all(stored.entropy(curve_name(p, int(t), int(n), int(s))) is not None for p, t, n, s in rows)
