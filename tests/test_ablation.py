"""train/ablate_rewards.py on a tiny grid: the variants' table, its paired column and the
baselines on the same episodes; a grid without the ablation's axes is one line."""
import csv
import runpy
from pathlib import Path

import numpy as np
import pytest
import yaml

from acsla import paths
from tiny_training import REPLAY

SCRIPT = runpy.run_path(str(paths.TRAIN / "ablate_rewards.py"))
GRID = {
    "run": "train",
    "overrides": {"episode.k_max": 12},
    "axes": {"reward": {"full": {}, "uncertainty": {"reward.beta7": 0.0}}, "train.seed": [0]},
    "train": {"config": "small.yaml", "settings": {
        "net.map_channels": [4], "net.coop_channels": [4], "net.hidden": 16, "net.ego_channels": [4], "dqn.warmup": 16, "dqn.batch": 16, "dqn.buffer": REPLAY,
        "run.total_steps": 8, "run.checkpoint_every": 4, "run.log_every": 4, "run.keep_policies": True}},
    "evaluate": {"episodes": 3, "seed": 700},
}


def episodes(folder: Path) -> list[dict]:
    with (folder / "episodes.csv").open() as f:
        return list(csv.DictReader(f))


def test_ablation_table_pairs_every_row_with_the_full_reward_on_the_same_episodes(tmp_path):
    grid = tmp_path / "grid.yaml"
    grid.write_text(yaml.safe_dump(GRID, sort_keys=False))
    out = tmp_path / "out"
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(out), "--baselines", "random", "greedy", "--workers", "1"]) == 0
    lines = (out / "ablation.md").read_text().splitlines()
    assert lines[0].startswith("Reward ablation: DQN, 8 env steps x 2 scenarios, training seeds [0]; the means over seeds of the means over 3 unseen episodes (seeds 700-702)")
    rows = [line.split(" | ") for line in lines[4:]]
    assert [r[0].lstrip("| ") for r in rows] == ["all terms", "without uncertainty (beta7 = 0)", "random (no training)", "greedy (no training)"]
    assert rows[0][3] == "+0.0 ± 0.0"
    time = {}
    for name, folder in [("full", out / "sweep" / "reward=full__train.seed=0" / "eval"), ("uncertainty", out / "sweep" / "reward=uncertainty__train.seed=0" / "eval")]:
        time[name] = {int(r["seed"]): float(r["search_time"]) for r in episodes(folder)}
    for r in episodes(out / "baselines"):
        time.setdefault(r["policy"], {})[int(r["seed"])] = float(r["search_time"])
    assert all(sorted(t) == [700, 701, 702] for t in time.values())
    for row, name in zip(rows[1:], ["uncertainty", "random", "greedy"]):
        gaps = np.array([time[name][e] - time["full"][e] for e in (700, 701, 702)])
        assert row[3] == f"{gaps.mean():+.1f} ± {gaps.std(ddof=1) / np.sqrt(3):.1f}", (name, row)
        assert float(row[2]) == pytest.approx(np.mean(list(time[name].values())), abs=0.05)
    with (out / "ablation.csv").open() as f:
        assert [r["variant"] for r in csv.DictReader(f)] == ["full", "uncertainty"]
    # --last 2: each run's two kept policies (steps 4 and 8) fly the same episodes, and a row is their mean
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(out), "--baselines", "random", "greedy", "--workers", "1", "--last", "2"]) == 0
    lines = (out / "ablation.md").read_text().splitlines()
    assert "x the last 2 kept policies of each run (steps 4, 8)" in lines[0]
    for label, cell in [("all terms", "reward=full__train.seed=0"), ("without uncertainty (beta7 = 0)", "reward=uncertainty__train.seed=0")]:
        flown = episodes(out / "last" / cell)
        assert sorted({Path(r["policy"]).name for r in flown}) == ["step_4.pt", "step_8.pt"] and len(flown) == 6
        row = next(line.split(" | ") for line in lines if line.startswith(f"| {label} |"))
        assert float(row[2]) == pytest.approx(np.mean([float(r["search_time"]) for r in flown]), abs=0.05)
    # --variants full: the full reward's cell alone (finished already), tabulated beside the baselines
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(out), "--baselines", "random", "greedy", "--workers", "1", "--variants", "full"]) == 0
    assert [line.split(" | ")[0] for line in (out / "ablation.md").read_text().splitlines()[4:]] == ["| all terms", "| random (no training)", "| greedy (no training)"]
    # a variant holding another's fields (and more) is also paired with that one, in a column of
    # its own; the two finished cells resume, the new one trains
    both = {**GRID, "axes": {**GRID["axes"], "reward": {**GRID["axes"]["reward"], "both": {"reward.beta7": 0.0, "reward.beta4": 0.0}}}}
    grid.write_text(yaml.safe_dump(both, sort_keys=False))
    assert SCRIPT["base_variant"]("both", both["axes"]["reward"]) == "uncertainty" and SCRIPT["base_variant"]("uncertainty", both["axes"]["reward"]) == "full"
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(out), "--baselines", "random", "--workers", "1"]) == 0
    lines = (out / "ablation.md").read_text().splitlines()
    assert "| − all terms, paired (steps) | − its base variant, paired (steps) |" in lines[2]
    time["both"] = {int(r["seed"]): float(r["search_time"]) for r in episodes(out / "sweep" / "reward=both__train.seed=0" / "eval")}
    gaps = np.array([time["both"][e] - time["uncertainty"][e] for e in (700, 701, 702)])
    rows = {r[0].lstrip("| "): r for r in (line.split(" | ") for line in lines[4:])}
    assert rows["without both (beta7 = 0, beta4 = 0)"][4] == f"{gaps.mean():+.1f} ± {gaps.std(ddof=1) / np.sqrt(3):.1f} (uncertainty)"
    assert rows["all terms"][4] == rows["without uncertainty (beta7 = 0)"][4] == rows["random (no training)"][4] == "–"
    with (out / "ablation.csv").open() as f:
        assert [(r["variant"], r["base"]) for r in csv.DictReader(f)] == [("full", "full"), ("uncertainty", "full"), ("both", "uncertainty")]


def test_a_grid_without_the_ablation_axes_or_a_bad_last_is_one_line(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text(yaml.safe_dump({**GRID, "axes": {"train.seed": [0]}}, sort_keys=False))
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "acsla: error: --grid: an ablation grid has run: train and the axes reward (named variants, the full reward first, with no fields) and train.seed, nothing else"
    first_not_full = {**GRID, "axes": {"reward": {"uncertainty": {"reward.beta7": 0.0}, "full": {}}, "train.seed": [0]}}
    grid.write_text(yaml.safe_dump(first_not_full, sort_keys=False))
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out")]) == 2
    assert "the full reward first, with no fields" in capsys.readouterr().err
    grid.write_text(yaml.safe_dump(GRID, sort_keys=False))
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out"), "--baselines", "random", "gredy"]) == 2
    assert capsys.readouterr().err.strip().startswith("acsla: error: --baselines: unknown planner 'gredy' (known: ")
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out"), "--last", "0"]) == 2
    assert capsys.readouterr().err.strip() == "acsla: error: --last: must be >= 1, got 0"
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out"), "--variants", "full", "uncertanity"]) == 2
    assert capsys.readouterr().err.strip() == "acsla: error: --variants: no variant 'uncertanity' in the grid (its variants: full, uncertainty)"
    assert SCRIPT["main"](["--grid", str(grid), "--out", str(tmp_path / "out"), "--variants", "uncertainty"]) == 2
    assert capsys.readouterr().err.strip() == "acsla: error: --variants: must include the grid's first variant, 'full' (the full reward): every row is paired with it"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", sorted(p.name for p in paths.TRAIN.glob("ablation*_grid.yaml")))
def test_every_shipped_ablation_grid_builds_cells_that_fly_one_scenario(name):
    """The grids in train/ pass the ablation's own check and build their cells (each training
    config validated); every cell flies the full reward's scenario but for its reward weights."""
    from acsla import sweep
    from acsla.config import read_yaml

    path = paths.TRAIN / name
    data = read_yaml(path, what="--grid")
    SCRIPT["check_grid"](data)
    cells = sweep.grid_from(data, path).cells
    assert cells[0].axes["reward"] == next(iter(data["axes"]["reward"]))

    def without_reward(scenario):
        return {k: v for k, v in scenario.items() if k != "reward"}

    assert all(without_reward(c.job.scenario) == without_reward(cells[0].job.scenario) for c in cells)


def test_the_team_ablation_pairs_independent_learners_with_sasf_on_one_team_and_its_demonstration_budget():
    """train/ablation_route_teams_grid.yaml: independent learners fly one team size, so they and
    their SASF pair train on the first variant alone, with as many demonstration env steps as the
    six variants give the other cells."""
    from acsla import sweep
    from acsla.config import read_yaml

    path = paths.TRAIN / "ablation_route_teams_grid.yaml"
    cells = {c.axes["reward"]: c.job.train["config"] for c in sweep.grid_from(read_yaml(path, what="--grid"), path).cells}
    full, one, independent = cells["full"], cells["one_team"], cells["independent"]
    assert len(full["env"]["variants"]) == 6 and one["env"]["variants"] == independent["env"]["variants"] == []
    assert one["teacher"]["steps"] == independent["teacher"]["steps"] == full["teacher"]["steps"] * len(full["env"]["variants"])
    assert (one["sasf"]["learners"], independent["sasf"]["learners"]) == ("shared", "independent")
    assert full["env"]["variants"][0] == {"team.num_auvs": 4}  # the evaluation's team, the one the pair trains on
