"""train/generalisation.py's summary table: per row each policy's mean, the first policy paired
against greedy, and the fastest policy that keeps 99.5% accuracy as a multiple of greedy."""
import csv
import runpy

import pytest

from acsla import paths
from acsla.evaluate import METRICS

SCRIPT = runpy.run_path(str(paths.TRAIN / "generalisation.py"))


def test_summary_names_the_fastest_policy_of_each_row_against_greedy(tmp_path):
    times = {"lawnmower": {3: [110, 130], 4: [80, 100], 8: [50, 50]}, "greedy": {3: [100, 100], 4: [120, 80], 8: [60, 60]}}  # 3 AUVs: greedy fastest; 4: lawnmower; 8: lawnmower, but it misses targets
    folder = tmp_path / "paper_25m"
    folder.mkdir()
    with (folder / "episodes.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["policy", "targets", "num_auvs", "seed", *METRICS])
        writer.writeheader()
        for policy, by_team in times.items():
            for n, values in by_team.items():
                for seed, t in enumerate(values):
                    writer.writerow({"policy": policy, "targets": 3, "num_auvs": n, "seed": seed, **{m: 0 for m in METRICS}, "search_time": t, "accuracy": 0.99 if (policy, n) == ("lawnmower", 8) else 1.0})
    lines = SCRIPT["summary"](tmp_path, ["lawnmower", "greedy"]).splitlines()
    assert lines[0].endswith("| lawnmower − greedy, paired | fastest at ≥ 99.5% accuracy, × greedy |")
    rows = {line.split(" | ")[2]: line for line in lines[2:] if line.startswith("| paper (trained) | 25 m")}
    assert rows["3"].endswith("| 120 ± 10 | 100 ± 0 | +20 ± 10 | greedy, 1.00x |"), rows["3"]
    assert rows["4"].endswith("| 90 ± 10 | 100 ± 20 | -10 ± 30 | lawnmower, 0.90x |"), rows["4"]
    assert rows["8"].endswith("| 50 ± 0 (99.0%) | 60 ± 0 | -10 ± 0 | greedy, 1.00x |"), rows["8"]
    assert len(lines) == 6 and lines[-1] == "| paper (trained) | 25 m | 16 | 0 | – | – | – | – |", lines  # the cells not run (no folder) have no rows


def test_the_endgame_table_pairs_each_endgame_with_greedy_and_the_nearest_cell(tmp_path):
    """train/generalisation_endgame.py: greedy from the nearest folders, each endgame's lawnmower
    as steps, × greedy, − greedy and − nearest, paired on seeds."""
    endgame = runpy.run_path(str(paths.TRAIN / "generalisation_endgame.py"))
    flown = {"nearest": {"lawnmower": [90, 110], "greedy": [100, 120]}, "lookahead": {"lawnmower": [80, 90]}}
    for name, policies in flown.items():
        folder = tmp_path / name / "trench_60m"
        folder.mkdir(parents=True)
        with (folder / "episodes.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["policy", "targets", "num_auvs", "seed", *METRICS])
            writer.writeheader()
            for policy, values in policies.items():
                for seed, t in enumerate(values):
                    writer.writerow({"policy": policy, "targets": 3, "num_auvs": 16, "seed": seed, **{m: 0 for m in METRICS}, "search_time": t, "accuracy": 1.0})
    lines = endgame["summary"](tmp_path, ("nearest", "lookahead")).splitlines()
    assert lines[0].startswith("| terrain | region | AUVs | episodes | greedy | nearest: steps")
    (row,) = lines[2:]
    assert row == "| trench | 60 m | 16 | 2 | 110 ± 10 | 100 ± 10, **0.91**, -10 ± 0 | 85 ± 5, **0.77**, -25 ± 5, -15 ± 5 |", row


def test_the_endgame_trace_follows_the_episode_evaluate_flies():
    """train/endgame_trace.py: the lanes end inside the episode, no map leaves more cells
    undecided than the team map, and the episode is the one acsla evaluate flies for that seed."""
    import numpy as np

    from acsla.evaluate import play
    from acsla.policies import make_policy
    from acsla.scenario import load_scenario
    from acsla.task import make_env

    script = runpy.run_path(str(paths.TRAIN / "endgame_trace.py"))
    scenario = load_scenario("paper", {"fusion.mode": "exact_once", "planners.lane_split": "rows", "episode.k_max": 400})
    t = script["trace"](make_env(scenario), 0, 10)
    assert 0 < t["lanes_end"] < t["search_time"] < 400
    steps, team_open, nobody = np.array(t["trace"]).T
    assert (np.diff(steps) == 10).all() and (nobody <= team_open).all() and team_open[0] > 0
    assert len(t["holes"]) <= scenario.region.num_cells
    assert play(make_env(scenario), make_policy("lawnmower", np.random.default_rng(0)), 0)["search_time"] == t["search_time"]


@pytest.mark.parametrize("script", ["generalisation.py", "generalisation_lanes.py", "generalisation_endgame.py"])
def test_every_cell_script_refuses_an_unknown_cell_before_any_episode(script, tmp_path, monkeypatch, capsys):
    """The three scripts share run_cells and its --only check: a cell name that is not theirs is
    one line naming the known cells, exit 2, and nothing is written."""
    import sys

    monkeypatch.setattr(sys, "argv", [script, "--out", str(tmp_path / "out"), "--only", "paper_25m", "atlantis"])
    with pytest.raises(SystemExit) as exit:
        runpy.run_path(str(paths.TRAIN / script), run_name="__main__")
    assert exit.value.code == 2
    assert "--only: no cell atlantis (cells: paper_25m" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
