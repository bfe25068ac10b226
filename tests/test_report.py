"""Rebuilding a results folder's tables from its rows alone."""
from acsla.cli import main

QUICK = ["--scenario", "small", "--set", "episode.k_max=4", "--workers", "1", "--no-progress", "--seed", "0"]


def test_rows_without_their_curves_still_give_the_tables(tmp_path, capsys):
    """A folder whose curves.npz was left behind (say, only episodes.csv copied) rebuilds its
    tables and says which plot it could not draw, instead of failing in matplotlib."""
    out = tmp_path / "ev"
    assert main(["evaluate", "--policy", "random", "--targets", "2", "--episodes", "1", "--out", str(out), *QUICK]) == 0
    table = (out / "table1.md").read_text()
    (out / "curves.npz").unlink()
    (out / "entropy.png").unlink()
    capsys.readouterr()
    assert main(["evaluate", "--policy", "random", "--targets", "2", "--episodes", "1", "--out", str(out), *QUICK]) == 0
    printed = capsys.readouterr().out
    assert (out / "table1.md").read_text() == table and "entropy.png not drawn" in printed
    assert not (out / "entropy.png").exists()


def test_curves_plots_logged_runs_and_refuses_a_folder_without_one(tmp_path, capsys):
    """`acsla curves` draws the shipped runs' logs (docs/results/learning keeps their scalars) and
    gives one line for a folder that holds no periodic evaluation."""
    from acsla import paths
    from acsla.plots import run_scalars

    logs = paths.ROOT / "docs" / "results" / "learning"
    png = tmp_path / "curves.png"
    assert main(["curves", str(logs / "ddpg_teacher"), str(logs / "dqn_dagger"), "--label", "DDPG", "DQN", "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    run = tmp_path / "run" / "dqn" / "scalars"  # the layout acsla train's CSV logger writes under run.out
    (run / "eval" / "learned").mkdir(parents=True)
    (run / "eval" / "learned" / "search_time.csv").write_text("0,150.0\n500,140.0\n")
    assert run_scalars(tmp_path / "run") == run and run_scalars(run) == run
    capsys.readouterr()
    assert main(["curves", str(tmp_path), "--out", str(png)]) == 2
    assert main(["curves", str(logs / "ddpg_teacher"), "--label", "a", "b", "--out", str(png)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no periodic evaluation logged there" in err[0] and "--label: one per run" in err[1]


def test_curves_draws_every_run_even_when_two_folders_share_a_name(tmp_path, capsys, monkeypatch):
    """Labels key the runs: two folders named alike (runs/a/dqn, runs/b/dqn) drew one run, and an
    --out in a folder not yet made was a FileNotFoundError from matplotlib."""
    from acsla import plots

    logs = []
    for name in ("a", "b"):
        run = tmp_path / name / "dqn"
        (run / "eval" / "learned").mkdir(parents=True)
        (run / "eval" / "learned" / "search_time.csv").write_text("0,150.0\n500,140.0\n")
        logs.append(str(run))
    drawn = []
    monkeypatch.setattr(plots, "training_curves", lambda runs, path: drawn.append((list(runs), path)))
    png = tmp_path / "new" / "curves.png"
    assert main(["curves", *logs, "--out", str(png)]) == 0
    assert drawn == [(logs, png)] and png.parent.is_dir()
    assert main(["curves", *logs, "--label", "x", "x", "--out", str(png)]) == 2
    assert main(["curves", *logs, "--out", str(tmp_path / "curves.pdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--label: one label per run, each different" in err[0] and "--out: a .png file" in err[1]


def test_a_training_run_draws_its_curve(tmp_path, capsys):
    from acsla import paths

    out = tmp_path / "run"
    assert main(["train", "dqn", "--config", str(paths.ROOT / "train" / "dqn.yaml"), f"run.out={out}", "run.total_steps=2", "run.eval_every=2", "run.eval_episodes=1",
                 "--no-progress", "dqn.warmup=40", "env.num_envs=1", "net.hidden=16", "net.map_channels=[4]", "net.coop_channels=[4]",
                 'env.overrides={"episode.k_max": 3}', "run.eval_baselines=[greedy]"]) == 0
    assert (out / "training_curve.png").stat().st_size > 10_000
    assert "its training curve" in capsys.readouterr().out
