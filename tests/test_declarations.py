"""train/declarations.py: an evaluation's wrongly decided cells, traced to their sonar looks."""
import runpy

import numpy as np
import pytest

from acsla import paths
from acsla.evaluate import Job, evaluate, folder_scenario, read_rows
from acsla.scenario import load_scenario

SCRIPT = runpy.run_path(str(paths.TRAIN / "declarations.py"))
# exact-once sharing over a radius that spans the region, and a clamp no short episode reaches:
# every AUV's map then holds every look once, unclipped
SHARED = {"fusion.mode": "exact_once", "team.communication_radius": 100.0, "belief.l_max": 1000.0, "episode.k_max": 30}


def test_the_evidence_summed_over_the_looks_is_where_every_map_stands():
    """From the prior, each AUV's log-odds toward a target of every cell equals the evidence the
    trace sums over the episode's looks: log p_d/p_f per positive look, log (1-p_d)/(1-p_f) per
    negative one."""
    from acsla.belief import log_odds

    scenario = load_scenario("small", SHARED)
    job = Job(scenario.to_dict(), "greedy", scenario.targets.count, scenario.team.num_auvs, 3)
    summary, task, scans = SCRIPT["fly"](job)
    evidence = SCRIPT["evidence"](scans, task.num_cells)
    assert evidence["looks"].sum() == sum(s.cell.size for s in scans) > 0
    assert (evidence["positives"] <= evidence["looks"]).all()
    seen = evidence["looks"] > 0
    assert (evidence["near"][seen] <= evidence["far"][seen]).all() and (evidence["far"][seen] <= scenario.sonar.d_max).all()
    toward_target = 0.0 - task.belief.L  # the maps keep log-odds toward empty
    prior = 0.0 - float(log_odds(scenario.belief.prior))
    for i in range(task.num_auvs):
        np.testing.assert_allclose(toward_target[i], prior + evidence["toward_target"], atol=1e-9)
    assert summary["search_time"] == task.step


def test_the_report_flies_the_episodes_on_file_again_and_refuses_bad_input(tmp_path, capsys):
    scenario = load_scenario("small", {"episode.k_max": 40})
    out = tmp_path / "eval"
    rows = evaluate(scenario, ["greedy", "random"], [scenario.targets.count], [scenario.team.num_auvs], 2, 0, out, workers=1, progress=False)
    data = folder_scenario(out)
    assert data["seabed"]["heightmap"] == scenario.seabed.heightmap  # found again from the folder's portable name
    main = SCRIPT["main"]
    assert main([str(out), "--seeds", "0", "1", "--out", str(tmp_path / "report.md")]) == 0
    text = capsys.readouterr().out
    assert text.startswith("4 episodes of ") and "ended otherwise" not in text
    assert text == (tmp_path / "report.md").read_text()
    # each of the four episodes has its own line (no wrong cell) or lines (one per wrong cell)
    wrong = {(r["policy"], r["seed"]) for r in rows if r["false_declarations"] > 0 or r["recall"] < 1}
    for r in rows:
        line = [t for t in text.splitlines() if t.startswith(f"| {r['policy']} | {r['seed']} |")]
        assert line and (("no cell decided wrongly" in line[0]) == ((r["policy"], r["seed"]) not in wrong))
    # without --seeds: only the episodes with a wrong cell
    assert main([str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{len(wrong)} episodes of ")
    for argv, field in [([str(tmp_path)], "folder"), ([str(out), "--policies", "lawnmower"], "--policies"), ([str(out), "--seeds", "7"], "--seeds")]:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"acsla: error: {field}") and err.count("\n") == 1


def test_a_results_folder_without_a_scenario_is_a_one_line_error(tmp_path):
    from acsla.config import ConfigError

    with pytest.raises(ConfigError, match="not a results folder"):
        folder_scenario(tmp_path)
    assert read_rows(tmp_path / "episodes.csv") == []
