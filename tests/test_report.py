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
