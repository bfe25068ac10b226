"""Evaluation plumbing: seeded jobs, resumable CSV, Table-1 layout, plots, the CLI."""
import csv

import numpy as np
import pytest

from acsla.cli import main
from acsla.config import ConfigError
from acsla.evaluate import Job, evaluate, mean_se, paired, read_rows, run_episode, table1
from acsla.scenario import load_scenario

QUICK = ["--set", "episode.k_max=20", "--no-progress"]


def test_run_episode_is_seeded_and_reports_every_metric():
    data = load_scenario("paper", **{"episode.k_max": 15}).to_dict()
    a = run_episode(Job(data, "random", 3, 4, seed=11))
    b = run_episode(Job(data, "random", 3, 4, seed=11))
    c = run_episode(Job(data, "random", 2, 4, seed=11), keep_map=True)
    np.testing.assert_equal(a["row"], b["row"])  # NaN-aware: steps_to_all_targets may be NaN
    assert np.array_equal(a["entropy"], b["entropy"])
    assert a["row"]["search_time"] == 15 and len(a["entropy"]) == 15
    assert c["team_map"].shape == (25, 25) and len(c["targets"]) == 2


def test_cli_evaluate_writes_tables_and_plots_and_resumes(tmp_path, capsys):
    out = tmp_path / "ev"
    args = ["evaluate", "--policy", "greedy", "lawnmower", "--targets", "2", "3", "--episodes", "2", "--out", str(out), "--workers", "2", *QUICK]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "| targets | greedy | lawnmower |" in printed and "for 8 episodes (2 workers); results" in printed
    rows = read_rows(out / "episodes.csv")
    assert len(rows) == 8 and {r["seed"] for r in rows} == {0, 1}
    for name in ("table1.md", "details.md", "entropy.png", "final_map.png"):
        assert (out / name).stat().st_size > 0
    assert "| 4 | all | lawnmower | 4 |" in (out / "details.md").read_text()  # paired with greedy
    # a rerun finds everything done and appends nothing
    assert main(args) == 0
    assert f"for 0 episodes (2 workers), 8 more were already in {out}" in capsys.readouterr().out
    with (out / "episodes.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 8
    # a kill mid-row leaves a torn last line: the resume cuts it and runs that episode again
    torn = (out / "episodes.csv").read_bytes()
    (out / "episodes.csv").write_bytes(torn[:-10])
    assert main(args) == 0
    assert f"for 1 episodes (2 workers), 7 more were already in {out}" in capsys.readouterr().out
    assert (out / "episodes.csv").read_bytes() == torn  # the same seeded episode, the same row
    # a kill before the header reached the disk leaves an empty file: the resume writes it first
    (out / "episodes.csv").write_bytes(b"")
    one = ["evaluate", "--policy", "lawnmower", "--targets", "2", "--episodes", "1", "--out", str(out), "--workers", "1", *QUICK]
    assert main(one) == 0
    header, *rows = torn.splitlines(keepends=True)
    assert (out / "episodes.csv").read_bytes() == header + next(r for r in rows if r.startswith(b"lawnmower,2,") and b",0," in r)


def test_jobs_run_episode_major(tmp_path):
    """A run stopped early leaves the cells balanced: every cell's episode e runs before any e + 1."""
    order = []
    evaluate(load_scenario("paper", **{"episode.k_max": 5}), ["random", "greedy"], [2, 3], [4], 2, 0, tmp_path, workers=1, progress=False, on_row=order.append)
    assert [r["seed"] for r in order] == [0, 0, 0, 0, 1, 1, 1, 1]


def test_cli_evaluate_team_sizes_and_bad_input(tmp_path, capsys):
    out = tmp_path / "fig7"
    assert main(["evaluate", "--policy", "greedy", "--targets", "2", "--num-auvs", "3", "5", "--episodes", "1", "--out", str(out), *QUICK]) == 0
    assert (out / "entropy_by_team_size.png").exists()
    assert {r["num_auvs"] for r in read_rows(out / "episodes.csv")} == {3, 5}
    assert main(["evaluate", "--policy", "nosuch", "--out", str(out)]) == 2
    assert main(["evaluate", "--num-auvs", "33", "--out", str(out)]) == 2
    assert "num_auvs" in capsys.readouterr().err


def test_a_value_listed_twice_is_refused_before_anything_runs(tmp_path, capsys):
    """Jobs of a repeated policy, target count or team size share one key: both ran and wrote rows,
    so that cell counted every episode twice."""
    for option, values in (("--policy", ["random", "random"]), ("--targets", ["2", "2"]), ("--num-auvs", ["3", "3"])):
        out = tmp_path / option.strip("-")
        assert main(["evaluate", option, *values, "--episodes", "1", "--out", str(out), *QUICK]) == 2
        err = capsys.readouterr().err.strip()
        assert err == f"acsla: error: {option}: listed more than once: {values[0]}" and not out.exists()
    with pytest.raises(ConfigError, match="--targets: listed more than once"):
        evaluate(load_scenario("paper", **{"episode.k_max": 5}), ["random"], [2, 2], [4], 1, 0, tmp_path / "lib", workers=1, progress=False)
    assert not (tmp_path / "lib").exists()


def test_a_folder_of_another_scenario_is_refused_naming_the_fields_that_differ(tmp_path, capsys):
    out = tmp_path / "ev"
    run = ["evaluate", "--policy", "random", "--targets", "2", "--episodes", "1", "--out", str(out), "--workers", "1", *QUICK]
    assert main(run) == 0
    csv_before = (out / "episodes.csv").read_bytes()
    capsys.readouterr()
    assert main([*run, "--set", "sonar.d_max=12", "--set", "fusion.mode=exact_once"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"acsla: error: --out: {out} holds results of a different scenario (fusion.mode, sonar.d_max differ; see ") and "\n" not in err
    assert (out / "episodes.csv").read_bytes() == csv_before


def test_table1_layout():
    rows = [
        {"policy": p, "targets": t, "num_auvs": 4, "seed": s, "search_time": st, "accuracy": acc}
        for p, st, acc in (("a", 100.0, 1.0), ("b", 300.0, 0.5))
        for t in (2, 3)
        for s in range(2)
    ]
    text = table1(rows, ["a", "b"], 4)
    assert text.splitlines()[0] == "| targets | a | b |"
    assert "| 2 | 100 ± 0 (100.0 ± 0.0%) | 300 ± 0 (50.0 ± 0.0%) |" in text
    assert mean_se([1.0, 3.0]) == (2.0, 1.0)


def test_paired_differences_against_greedy():
    """Differences are taken seed by seed (a seed without a greedy episode is left out), and
    "all" pools the target counts of one team size."""
    greedy = {(2, 0): 100.0, (2, 1): 120.0, (2, 2): 90.0, (3, 0): 130.0, (3, 1): 110.0}
    other = {(2, 0): 90.0, (2, 1): 126.0, (2, 2): 86.0, (2, 3): 50.0, (3, 0): 120.0, (3, 1): 100.0}
    rows = [{"policy": p, "targets": t, "num_auvs": 4, "seed": s, "search_time": st} for p, times in (("greedy", greedy), ("a", other)) for (t, s), st in times.items()]
    lines = paired(rows, ["a", "greedy"]).splitlines()
    assert lines[0] == "| AUVs | targets | policy | paired episodes | search time minus greedy's | faster than greedy in |"
    se2 = np.std([-10.0, 6.0, -4.0], ddof=1) / np.sqrt(3)
    assert lines[2] == f"| 4 | 2 | a | 3 | -2.7 ± {se2:.1f} | 67% |"
    assert lines[3] == "| 4 | 3 | a | 2 | -10.0 ± 0.0 | 100% |"
    assert lines[4].startswith("| 4 | all | a | 5 | -5.6 ± ") and lines[4].endswith(" | 80% |")
    assert paired([r for r in rows if r["policy"] == "a"], ["a"]) == ""  # no greedy: no comparison


def test_two_checkpoints_of_one_algorithm_get_columns_of_their_own(tmp_path):
    from acsla.evaluate import policy_labels
    from acsla.learning.checkpoint import save_checkpoint

    for name, algorithm in (("plain", "dqn"), ("taught", "dqn"), ("actor", "ddpg")):
        save_checkpoint(tmp_path / f"{name}.pt", {"algorithm": algorithm})
    names = [str(tmp_path / f"{n}.pt") for n in ("plain", "taught", "actor")] + ["greedy"]
    assert policy_labels(names) == ["ACSLA-DQN (plain)", "ACSLA-DQN (taught)", "ACSLA-DDPG", "greedy"]


def _alive(pid: int) -> bool:
    """Running, not a zombie left for an init that does not reap."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_killing_an_evaluation_stops_its_worker_processes(tmp_path):
    """`kill` on `acsla evaluate` takes its workers along, mid-episode (they used to run on)."""
    import os
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "acsla.cli", "evaluate", "--policy", "random", "--targets", "2", "--episodes", "8", "--workers", "2", "--out", str(tmp_path), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "OMP_NUM_THREADS": "1"})
    children: set[int] = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        with open(f"/proc/{proc.pid}/task/{proc.pid}/children") as f:
            children |= {int(c) for c in f.read().split()}
        if len(children) >= 2 and (tmp_path / "curves").exists():
            break
        time.sleep(0.2)
    time.sleep(2.0)  # the workers are into their first episodes (random search: about 500 steps each, ~10 s)
    assert proc.poll() is None and len(children) >= 2, children
    proc.terminate()
    assert proc.wait(timeout=30) != 0
    deadline = time.monotonic() + 15
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in children), [pid for pid in children if _alive(pid)]


FIVE_AUVS = "seed: 7\nteam: {num_auvs: 5}\ntargets: {count: 2}\nepisode: {k_max: 5}\n"


def test_cli_evaluate_runs_and_records_the_scenario_files_team_and_targets(tmp_path):
    """Without --num-auvs / --targets the file's 5 AUVs and 2 targets run (the CLI used to run 4
    AUVs and 2 3 4 targets), and scenario.json records exactly what ran, options included."""
    import json

    scenario = tmp_path / "five.yaml"
    scenario.write_text(FIVE_AUVS)
    out = tmp_path / "ev"
    base = ["evaluate", "--scenario", str(scenario), "--policy", "random", "--episodes", "1", "--workers", "1", "--out", str(out), "--no-progress"]
    assert main(base) == 0
    assert [(r["num_auvs"], r["targets"], r["seed"]) for r in read_rows(out / "episodes.csv")] == [(5, 2, 7)]
    stamp = json.loads((out / "scenario.json").read_text())
    assert stamp["team"]["num_auvs"] == 5 and stamp["targets"]["count"] == 2
    assert main([*base, "--num-auvs", "3", "--targets", "4"]) == 0  # same folder, another cell
    stamp = json.loads((out / "scenario.json").read_text())
    assert stamp["team"]["num_auvs"] == [3, 5] and stamp["targets"]["count"] == [2, 4]
    assert main([*base, "--set", "sonar.d_max=14"]) == 2  # another scenario is still refused


def test_cli_bench_takes_the_scenario_files_seed(tmp_path, monkeypatch):
    import acsla.bench

    seen = {}
    monkeypatch.setattr(acsla.bench, "bench_world", lambda scenario, steps, repeats, seed: seen.update(seed=seed, n=scenario.team.num_auvs))
    scenario = tmp_path / "five.yaml"
    scenario.write_text(FIVE_AUVS)
    assert main(["bench", "world", "--scenario", str(scenario)]) == 0
    assert seen == {"seed": 7, "n": 5}  # the CLI used to fly seed 0
    assert main(["bench", "world", "--scenario", str(scenario), "--seed", "3"]) == 0
    assert seen["seed"] == 3


def test_curves_are_one_file_per_folder_and_old_folders_convert_to_identical_reports(tmp_path):
    """Every row's curve (and seed 0's final maps) lands in curves.npz, no per-episode files are
    left, and a folder in the old layout (curves/<name>.npy, <name>_map.npz) converts into the
    same store, from which the plots and details.md regenerate byte for byte."""
    import shutil

    from acsla.curves import Curves, consolidate
    from acsla.evaluate import curve_name, report

    scenario = load_scenario("paper", **{"episode.k_max": 8})
    out = tmp_path / "new"
    args = (scenario, ["greedy", "random"], [2, 3], [4], 2, 0)
    rows = evaluate(*args[:6], out, workers=1, progress=False)
    report(out, rows, *args)
    assert not (out / "curves").exists() and (out / "curves.npz").exists()
    stored = Curves(out)
    for r in rows:
        name = curve_name(r["policy"], r["targets"], r["num_auvs"], r["seed"])
        assert len(stored.entropy(name)) == r["search_time"]
        assert (stored.final_map(name) is not None) == (r["seed"] == 0)
    # the same folder as the old writer left it, converted
    old = tmp_path / "old"
    shutil.copytree(out, old)
    (old / "curves.npz").unlink()
    (old / "curves").mkdir()
    for r in rows:
        name = curve_name(r["policy"], r["targets"], r["num_auvs"], r["seed"])
        np.save(old / "curves" / f"{name}.npy", stored.entropy(name))
        if r["seed"] == 0:
            team_map, targets = stored.final_map(name)
            np.savez(old / "curves" / f"{name}_map.npz", team_map=team_map, targets=targets)
    consolidate(old)
    assert not (old / "curves").exists()
    with np.load(out / "curves.npz") as a, np.load(old / "curves.npz") as b:
        assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    report(old, read_rows(old / "episodes.csv"), *args)
    for name in ("details.md", "table1.md", "entropy.png", "final_map.png"):
        assert (old / name).read_bytes() == (out / name).read_bytes(), name


def _curves(seed: int, lengths=(0, 1, 2, 7, 300, 1000, 0, 1)) -> dict[str, np.ndarray]:
    """Random float32 curves (and two final maps) keyed as in curves.npz, with the awkward values:
    empty and one-step curves, NaNs with payloads, ±inf, -0.0, subnormals, big jumps."""
    rng = np.random.default_rng(seed)
    arrays = {f"entropy/p{seed}_t{i}_n4_s{i}": (rng.standard_normal(n) * 10.0 ** rng.integers(-40, 38, n)).astype(np.float32) for i, n in enumerate(lengths)}
    curve = max(arrays.values(), key=len)
    if len(curve) >= 9:
        curve[:6] = [np.nan, np.inf, -np.inf, -0.0, 1e-45, -np.nan]
        curve.view(np.uint32)[6:9] = [0x7FC12345, 0xFFFFFFFF, 0x00000001]
    for i in {0, 4} & set(range(len(lengths))):  # two episodes keep their final map
        arrays[f"team_map/p{seed}_t{i}_n4_s{i}"] = rng.random((25, 25))
        arrays[f"targets/p{seed}_t{i}_n4_s{i}"] = rng.integers(0, 625, i + 2)
    return arrays


def _stage_all(out, arrays: dict[str, np.ndarray]) -> None:
    from acsla.curves import stage

    for key, curve in arrays.items():
        if key.startswith("entropy/"):
            name = key.split("/", 1)[1]
            stage(out, name, curve, arrays.get(f"team_map/{name}"), arrays.get(f"targets/{name}"))


def _assert_same(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    assert sorted(got) == sorted(want)
    for key, value in want.items():
        assert (got[key].dtype, got[key].shape, got[key].tobytes()) == (value.dtype, value.shape, value.tobytes()), key


def test_curves_npz_round_trips_bit_for_bit_in_a_few_members(tmp_path):
    """Stacked curves read back with every bit, dtype and shape; a curve that is not 1-D float32
    is kept as a member of its own, as written."""
    from acsla.curves import STAGING, STORE, Curves, _stored, consolidate

    arrays = _curves(0)
    arrays["entropy/odd_t2_n4_s0"] = np.arange(5, dtype=np.float64)
    _stage_all(tmp_path, arrays)
    consolidate(tmp_path)
    assert not (tmp_path / STAGING).exists()
    with np.load(tmp_path / STORE) as data:
        members = ["entropy.names", "entropy.lengths", "entropy.planes", "entropy/odd_t2_n4_s0", *(k for k in arrays if not k.startswith("entropy/"))]
        assert sorted(data.files) == sorted(members)
        assert data["entropy.planes"].shape == (4, sum(len(v) for k, v in arrays.items() if k.startswith("entropy/p")))
    _assert_same(_stored(tmp_path), arrays)
    curves = Curves(tmp_path)
    for key, value in arrays.items():
        name = key.split("/", 1)[1]
        if key.startswith("entropy/"):
            assert curves.entropy(name).tobytes() == value.tobytes() and curves.entropy(name).dtype == value.dtype
        elif key.startswith("team_map/"):
            team_map, targets = curves.final_map(name)
            assert team_map.tobytes() == value.tobytes() and np.array_equal(targets, arrays[f"targets/{name}"])
    assert curves.entropy("absent") is None and curves.final_map("p0_t1_n4_s1") is None
    written = (tmp_path / STORE).stat().st_ino
    consolidate(tmp_path)  # nothing staged, nothing to stack (the float64 curve stays a member): left alone
    assert (tmp_path / STORE).stat().st_ino == written


def test_an_old_layout_curves_npz_reads_the_same_and_consolidate_rewrites_it_stacked(tmp_path):
    """A curves.npz of the older code (a member per array) reads as before; consolidate, with
    nothing staged, converts it once (bit for bit) and then leaves it alone."""
    from acsla.curves import STORE, Curves, _stored, consolidate

    arrays = _curves(1)
    np.savez_compressed(tmp_path / STORE, **dict(sorted(arrays.items())))  # as the older code wrote it
    _assert_same(_stored(tmp_path), arrays)
    assert Curves(tmp_path).entropy("p1_t4_n4_s4").tobytes() == arrays["entropy/p1_t4_n4_s4"].tobytes()
    consolidate(tmp_path)
    with np.load(tmp_path / STORE) as data:
        assert "entropy.planes" in data.files and not any(k.startswith("entropy/") for k in data.files)
    _assert_same(_stored(tmp_path), arrays)
    written = (tmp_path / STORE).stat().st_ino, (tmp_path / STORE).read_bytes()  # a rewrite is a new inode (os.replace)
    consolidate(tmp_path)
    assert ((tmp_path / STORE).stat().st_ino, (tmp_path / STORE).read_bytes()) == written


@pytest.mark.parametrize("layout", ["old", "stacked"])
def test_staged_episodes_merge_with_the_stored_ones(tmp_path, layout):
    """A killed run's staged episodes and curves.npz (either layout) read as one, staged first
    where both hold an episode, and consolidate keeps exactly that."""
    from acsla.curves import STORE, Curves, _stored, consolidate

    stored = _curves(2)
    if layout == "old":
        np.savez_compressed(tmp_path / STORE, **stored)
    else:
        _stage_all(tmp_path, stored)
        consolidate(tmp_path)
    staged = {**_curves(3, lengths=(4, 0, 1)), "entropy/p2_t4_n4_s4": np.float32([1.5, np.nan])}  # one episode again
    _stage_all(tmp_path, staged)
    merged = {**stored, **staged}
    _assert_same(Curves(tmp_path)._arrays, merged)  # what every reader sees before the merge
    consolidate(tmp_path)
    assert not (tmp_path / "curves").exists()
    _assert_same(_stored(tmp_path), merged)
    assert Curves(tmp_path).entropy("p2_t4_n4_s4").tobytes() == np.float32([1.5, np.nan]).tobytes()


def test_curves_an_older_checkout_added_to_a_stacked_file_read_and_get_stacked(tmp_path):
    """The older code keeps every member it finds and adds its curves as members: all read (the
    member over a stacked curve of the same name), and the next consolidate stacks them."""
    from acsla.curves import STORE, _stored, consolidate

    arrays = _curves(4)
    _stage_all(tmp_path, arrays)
    consolidate(tmp_path)
    with np.load(tmp_path / STORE) as data:
        members = {k: data[k] for k in data.files}
    added = {"entropy/older_t2_n4_s0": np.float32([3.0, 2.0]), "entropy/p4_t1_n4_s1": np.float32([7.0])}
    np.savez_compressed(tmp_path / STORE, **{**members, **added})  # as the older code's consolidate writes
    _assert_same(_stored(tmp_path), {**arrays, **added})
    consolidate(tmp_path)
    with np.load(tmp_path / STORE) as data:
        assert not any(k.startswith("entropy/") for k in data.files)
    _assert_same(_stored(tmp_path), {**arrays, **added})
