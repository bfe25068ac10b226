"""`acsla sweep`: a 2 x 2 grid of evaluate cells on the local pool, and the same grid stopped
after one cell and finished on Ray workers (skipping the finished cell, resuming a begun one: the
same summary); train cells that resume from their checkpoint; the shipped reward-ablation grid;
the bad-input errors (one line, exit 2, nothing written)."""
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from tiny_training import REPLAY, train

from acsla import cluster, sweep
from acsla.cli import main

K_MAX = 15
GRID = {
    "scenario": "small",
    "overrides": {"episode.k_max": K_MAX},
    "axes": {"num_auvs": [2, 3], "fusion.mode": ["consensus", "exact_once"]},
    "evaluate": {"policies": ["greedy"], "episodes": 2, "seed": 0},
}
CELLS = [f"num_auvs={n}__fusion.mode={m}" for n in (2, 3) for m in ("consensus", "exact_once")]


def write_grid(folder: Path, data: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "grid.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def episodes_of(folder: Path) -> list[dict[str, str]]:
    with (folder / "episodes.csv").open() as f:
        return sorted(csv.DictReader(f), key=lambda r: int(r["seed"]))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The grid swept on the local pool, through the CLI."""
    out = tmp_path_factory.mktemp("sweep") / "out"
    assert main(["sweep", "--grid", str(write_grid(out.parent, GRID)), "--out", str(out)]) == 0
    return out


def test_local_sweep_writes_evaluate_folders_and_their_summary(reference, capsys):
    assert sorted(p.name for p in reference.iterdir() if p.is_dir()) == CELLS
    with (reference / "summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    assert [r["cell"] for r in summary] == CELLS and {r["policy"] for r in summary} == {"greedy"}
    for row in summary:  # the summary is the cells' own episodes
        episodes = episodes_of(reference / row["cell"])
        assert int(row["episodes"]) == len(episodes) == 2 and {e["num_auvs"] for e in episodes} == {row["num_auvs"]}
        assert {e["fusion"] for e in episodes} == {row["fusion.mode"]}
        assert float(row["search_time"]) == pytest.approx(sum(float(e["search_time"]) for e in episodes) / 2)
        assert float(row["accuracy"]) == pytest.approx(sum(float(e["accuracy"]) for e in episodes) / 2)
    table = (reference / "summary.md").read_text()
    assert table.count("| greedy | 2 |") == 4 and "search time (steps)" in table
    # A cell is an `acsla evaluate` folder: the same evaluation on it has nothing left to run
    cell = reference / CELLS[3]
    before = episodes_of(cell)
    capsys.readouterr()
    assert main(["evaluate", "--scenario", "small", "--set", f"episode.k_max={K_MAX}", "--set", "num_auvs=3", "--set", "fusion.mode=exact_once", "--policy", "greedy", "--episodes", "2", "--seed", "0", "--out", str(cell), "--no-progress"]) == 0
    assert "for 0 episodes" in capsys.readouterr().out and episodes_of(cell) == before


def test_a_sweep_stopped_midway_is_finished_on_ray_workers(ray_session, reference, tmp_path):
    """Stopped (as by Ctrl-C) once its first cell is done, a sweep keeps that cell; the rerun, on
    Ray workers, skips it, resumes a cell begun elsewhere and gives the local pool's summary."""
    out = tmp_path / "out"
    grid = sweep.load_grid(write_grid(tmp_path, GRID))

    def stop(cell, result):  # the second cell is running on the one worker
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run(grid, out, workers=1, on_cell=stop, say=lambda text: None)
    assert json.loads((out / CELLS[0] / "cell.json").read_text())["finished"] and not (out / "summary.csv").exists()
    begun = out / CELLS[3]  # the last cell as a killed `acsla evaluate` leaves it: 1 of its 2 episodes
    shutil.copytree(reference / CELLS[3], begun, ignore=shutil.ignore_patterns("cell.json", "*.md", "*.png"))
    lines = (begun / "episodes.csv").read_text().splitlines(keepends=True)
    (begun / "episodes.csv").write_text("".join(lines[:2]))
    said, ran = [], {}
    sweep.run(grid, out, backend="ray", workers=2, on_cell=lambda cell, result: ran.update({cell.name: result}), say=said.append)
    assert said[0].startswith("sweep: 4 cells, 1 finished already, 3 to run, 2 at a time on Ray workers")
    assert sorted(ran) == CELLS[1:] and ran[CELLS[3]]["ran"] == 1 and ran[CELLS[3]]["episodes"] == 2
    assert (out / "summary.csv").read_text() == (reference / "summary.csv").read_text()
    assert all(episodes_of(out / c) == episodes_of(reference / c) for c in CELLS)
    deadline = time.monotonic() + 30  # the workers are gone
    while ray_session.available_resources().get("CPU") != 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert ray_session.available_resources().get("CPU") == 2


TRAIN_GRID = {
    "run": "train",
    "overrides": {"episode.k_max": 10},
    "axes": {"train.seed": [0, 1]},
    "train": {"config": "small.yaml", "settings": {
        "net.map_channels": [4], "net.coop_channels": [4], "net.hidden": 16, "net.ego_channels": [4], "dqn.warmup": 16, "dqn.batch": 16, "dqn.buffer": REPLAY,
        "run.total_steps": 12, "run.checkpoint_every": 6, "run.log_every": 6}},
    "evaluate": {"episodes": 1},
}


def test_train_cells_train_evaluate_and_resume_from_their_checkpoints(tmp_path):
    import torch

    from acsla.config import build
    from acsla.learning.checkpoint import load_checkpoint, save_checkpoint
    from acsla.learning.config import DQNConfig

    grid = sweep.load_grid(write_grid(tmp_path, TRAIN_GRID))
    out = (tmp_path / "out").resolve()
    half = out / "train.seed=1"  # this cell was stopped after its first checkpoint (6 of 12 steps)
    data = json.loads(json.dumps(grid.cells[1].job.train["config"]))
    data["run"].update(out=str(half), total_steps=6)
    train(build(DQNConfig, data))
    ran = {}
    rows = sweep.run(grid, out, on_cell=lambda cell, result: ran.update({cell.name: result}), say=lambda text: None)
    assert {name: r["trained"] for name, r in ran.items()} == {"train.seed=0": 12, "train.seed=1": 6}
    assert [(r["train.seed"], r["policy"], r["episodes"]) for r in rows] == [("0", "ACSLA-DQN", 1), ("1", "ACSLA-DQN", 1)]
    for cell in ("train.seed=0", "train.seed=1"):
        assert load_checkpoint(out / cell / "checkpoint.pt")["step"] == 12
        assert [r["policy"] for r in episodes_of(out / cell / "eval")] == [str(out / cell / "checkpoint.pt")]
    a, b = (load_checkpoint(out / c / "checkpoint.pt")["qnet"] for c in ("train.seed=0", "train.seed=1"))
    assert any(not torch.equal(a[k], b[k]) for k in a)  # the seeds trained different networks
    stamp = (out / "train.seed=1" / "checkpoint.pt").stat().st_mtime_ns
    said = []
    sweep.run(grid, out, say=said.append)  # nothing left to do
    assert said[0] == "sweep: 2 cells, 2 finished already, 0 to run"
    assert (out / "train.seed=1" / "checkpoint.pt").stat().st_mtime_ns == stamp
    for cell in ("train.seed=0", "train.seed=1"):  # as an acsla from before the field sasf.learners left them
        record = json.loads((out / cell / "cell.json").read_text())
        del record["spec"]["train"]["config"]["sasf"]["learners"]
        (out / cell / "cell.json").write_text(json.dumps(record))
        state = load_checkpoint(out / cell / "checkpoint.pt")
        del state["config"]["sasf"]["learners"]
        save_checkpoint(out / cell / "checkpoint.pt", state)
    said.clear()
    sweep.run(grid, out, say=said.append)  # a field at its default does not make a finished cell another one
    assert said[0] == "sweep: 2 cells, 2 finished already, 0 to run"
    longer = json.loads(json.dumps(TRAIN_GRID))
    longer["train"]["settings"]["run.total_steps"] = 18  # train on: the evaluation is redone with the new networks
    ran.clear()
    sweep.run(sweep.load_grid(write_grid(tmp_path, longer)), out, on_cell=lambda cell, result: ran.update({cell.name: result}), say=lambda text: None)
    assert {name: (r["trained"], r["ran"]) for name, r in ran.items()} == {"train.seed=0": (6, 1), "train.seed=1": (6, 1)}
    assert load_checkpoint(out / "train.seed=1" / "checkpoint.pt")["step"] == 18


def test_the_shipped_ablation_grid_trains_what_the_ablation_always_trained():
    """train/ablation_grid.yaml's 16 cells are the configs train/ablate_rewards.py built by hand
    before it moved onto the sweep (8 rewards x 2 seeds, 1,200 steps, 8 episodes from seed 500)."""
    from acsla import paths
    from acsla.config import to_dict
    from acsla.learning.config import DQNConfig, load_config

    grid = sweep.load_grid("ablation_grid.yaml")  # found in train/
    terms = {"declare": "beta1", "all_found": "beta2", "missed": "beta3", "dispersion": "beta4", "collision": "beta5", "time": "beta6", "uncertainty": "beta7"}
    expected = {}
    for variant in ("full", *terms):
        for seed in (0, 1):
            overrides = {} if variant == "full" else {f"reward.{terms[variant]}": 0.0}
            changes = {"seed": seed, "run.total_steps": 1200, "run.checkpoint_every": 1200, "dqn.epsilon_steps": 600, "env.overrides": overrides}
            cfg = to_dict(load_config(DQNConfig, paths.TRAIN / "small.yaml", changes))
            del cfg["run"]["out"]
            expected[f"reward={variant}__train.seed={seed}"] = cfg
    assert {c.name: c.job.train["config"] for c in grid.cells} == expected
    assert {(c.job.episodes, c.job.seed) for c in grid.cells} == {(8, 500)}


def test_a_worker_that_does_not_see_the_sweep_folder_writes_nothing(tmp_path):
    job = sweep.load_grid(write_grid(tmp_path, GRID)).cells[0].job
    (tmp_path / sweep.SWEEP_FILE).write_text(json.dumps({"token": "another driver's"}))
    result = sweep.run_cell(job, str(tmp_path / job.name), "this driver's")
    assert result["error"][0] == "--out" and "file system every node mounts" in result["error"][1]
    assert not (tmp_path / job.name).exists()


# --- bad input: one line on stderr, exit 2, nothing written -----------------------------------
def _refused(capsys, out: Path, *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("acsla: error: ") and len(err.splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert not out.exists()


@pytest.mark.parametrize("change, words", [
    ({"axis": {}}, ["axis: unknown key"]),
    ({"axes": {"num_auvs": []}}, ["axes.num_auvs: must be a non-empty list"]),
    ({"axes": {"num_auvs": [2, 40]}}, ["cell num_auvs=40: team.num_auvs: must be between 1 and 32, got 40"]),
    ({"axes": {"fusion.mode": ["consensus", "gossip"]}}, ["cell fusion.mode=gossip: fusion.mode"]),
    ({"axes": {"num_auvs": [2], "team": {"big": {"team.num_auvs": 4}}}}, ["axes.team: sets team.num_auvs, which axes.num_auvs sets too"]),
    ({"axes": {"train.seed": [0, 1]}}, ["axes.train.seed", "only with run: train"]),
    ({"axes": {"policy": [1, 2]}}, ["axes.policy: an axis may not be named 'policy'"]),
    ({"evaluate": {"policies": ["greedy", "cleverest"]}}, ["evaluate.policies: unknown policy 'cleverest'"]),
    ({"evaluate": {"policies": ["greedy", "lawnmower", "greedy"]}}, ["evaluate.policies: listed more than once: greedy"]),
    ({"evaluate": {"policies": ["greedy"], "episodes": 0}}, ["evaluate.episodes: must be >= 1"]),
    ({"run": "train"}, ["evaluate.policies: only with run: evaluate"]),
    ({"run": "train", "evaluate": {}, "train": {"settings": {"dqn.lr": -1}}}, ["train.settings: dqn.lr: must be > 0"]),
    ({"run": "train", "evaluate": {}, "axes": {"train.dqn.gamma": [0.9, 2.0]}}, ["cell train.dqn.gamma=2.0: dqn.gamma: must be in (0, 1]"]),
])
def test_bad_grids_are_one_line_naming_the_field(tmp_path, capsys, change, words):
    out = tmp_path / "none"
    assert main(["sweep", "--grid", str(write_grid(tmp_path, {**GRID, **change})), "--out", str(out)]) == 2
    _refused(capsys, out, *words)


def test_a_checkpoint_that_cannot_fly_a_cell_is_refused_before_anything_runs(tmp_path, capsys):
    """Each cell's scenario is checked against the checkpoints (its θ_max here): the worker used to
    raise the policy's ValueError as a traceback once earlier cells had run."""
    from acsla import paths

    grid = {"scenario": "paper", "overrides": {"episode.k_max": 3, "team.boundary_margin": 4.0}, "axes": {"team.max_turn_deg": [30.0, 25.0]},
            "evaluate": {"policies": [str(paths.ROOT / "docs" / "models" / "acsla_dqn.pt")], "episodes": 1, "seed": 0}}
    out = tmp_path / "none"
    assert main(["sweep", "--grid", str(write_grid(tmp_path, grid)), "--out", str(out), "--workers", "1"]) == 2
    _refused(capsys, out, "cell team.max_turn_deg=25.0: evaluate.policies", "trained for θ_max = 30.0°, the scenario has 25.0°")


def test_missing_ray_extra_is_one_line_saying_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails as without the extra
    out = tmp_path / "none"
    assert main(["sweep", "--grid", str(write_grid(tmp_path, GRID)), "--backend", "ray", "--out", str(out)]) == 2
    _refused(capsys, out, "--backend", 'pip install -e ".[ray]"')


def test_address_needs_the_ray_backend(tmp_path, capsys):
    out = tmp_path / "none"
    assert main(["sweep", "--grid", str(write_grid(tmp_path, GRID)), "--address", "auto", "--out", str(out)]) == 2
    _refused(capsys, out, "--address", "--backend ray")


def test_a_cluster_without_the_package(ray_session, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster, "PACKAGE", "acsla_not_installed")
    out = tmp_path / "none"
    assert main(["sweep", "--grid", str(write_grid(tmp_path, GRID)), "--backend", "ray", "--workers", "1", "--out", str(out)]) == 2
    _refused(capsys, out, "--address", "cannot import acsla_not_installed", "install this checkout on every node")


def test_unreachable_address_is_one_line(tmp_path):
    """(A subprocess: in this one Ray may already be up.)"""
    import socket

    with socket.socket() as s:  # a local port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "none"
    cmd = [sys.executable, "-m", "acsla.cli", "sweep", "--grid", str(write_grid(tmp_path, GRID)), "--backend", "ray", "--address", f"127.0.0.1:{port}", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if "ray is not installed" in proc.stderr:
        pytest.skip("ray is not installed")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"acsla: error: --address: no Ray cluster answers at 127.0.0.1:{port}") and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "ray start --head" in proc.stderr and not out.exists()


def test_a_second_sweep_on_a_folder_in_use_is_refused(tmp_path, capsys):
    from acsla.folder_lock import hold

    out = tmp_path / "busy"
    with hold(out):
        assert main(["sweep", "--grid", str(write_grid(tmp_path, GRID)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out:" in err and "in use by another run" in err and sorted(p.name for p in out.iterdir()) == [".acsla.lock"]
