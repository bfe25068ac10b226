"""A diverging run stops with one line and keeps its last good checkpoint (issue #8's bad input)."""
import json
import re

import pytest
import torch
from tiny_training import NET, REPLAY, settings

from acsla.cli import main
from acsla.learning.checkpoint import load_checkpoint
from acsla.learning.guard import TrainingDiverged, check_update

# Tiny runs (as tests/test_training.py's) whose first gradient update comes after a checkpoint.
TINY = {
    "seed": 3,
    "env": {"num_envs": 2, "overrides": {"episode.k_max": 20}},
    "net": NET,
    "run": {"log_every": 5, "eval_every": 100000, "checkpoint_every": 6, "eval_episodes": 1, "total_steps": 20},
    "sasf": {"sync_every": 15},
}
LEARNER = {"dqn": {"warmup": 24, "batch": 8, "epsilon_steps": 50, "buffer": REPLAY}, "ddpg": {"warmup": 24, "batch": 8, "noise_steps": 50, "buffer": REPLAY}}


def run_cli(algorithm, out, capsys, **run):
    config = settings({**TINY, algorithm: LEARNER[algorithm]}, out, {"run": run})
    code = main(["train", algorithm, "--no-progress", *(f"{section}={json.dumps(values)}" for section, values in config.items())])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("algorithm", ["dqn", "ddpg"])
def test_exploding_q_values_stop_the_run_and_keep_the_last_good_checkpoint(tmp_path, capsys, algorithm):
    code, err = run_cli(algorithm, tmp_path, capsys, max_abs_q=1e-9)  # any real Q-value is beyond it
    assert code == 1
    line = err.strip().splitlines()[-1]
    step = int(re.search(r"training diverged at env step (\d+) \(update 1\)", line).group(1))
    assert step > 6 and "run.max_abs_q = 1e-09" in line
    assert f"the last good checkpoint is {tmp_path / 'checkpoint.pt'}" in line
    state = load_checkpoint(tmp_path / "checkpoint.pt", algorithm=algorithm)
    assert state["step"] == 6 and state["updates"] == 0  # the checkpoint before the divergence, untouched


def test_non_finite_loss_or_q_values_are_named():
    q = torch.tensor([[1.0, -2.0]])
    check_update(torch.tensor(0.5), q, max_abs_q=10.0)  # a sound update passes
    with pytest.raises(TrainingDiverged, match="the loss is nan"):
        check_update(torch.tensor(float("nan")), q, max_abs_q=10.0)
    with pytest.raises(TrainingDiverged, match="a Q-value is inf"):
        check_update(torch.tensor(0.5), torch.tensor([float("-inf")]), max_abs_q=10.0)
    with pytest.raises(TrainingDiverged, match=r"\|Q\| reached 20, beyond run.max_abs_q = 10"):
        check_update(torch.tensor(0.5), torch.tensor([-20.0]), max_abs_q=10.0)


def test_a_bad_bound_is_a_config_error(tmp_path, capsys):
    assert main(["train", "dqn", f"run.out={tmp_path}", "run.max_abs_q=0", "--no-progress"]) == 2
    assert "run.max_abs_q: must be a finite number > 0, got 0" in capsys.readouterr().err
    assert not (tmp_path / "checkpoint.pt").exists()


def test_numbers_without_a_dot_are_numbers(tmp_path):
    """YAML 1.1 reads 1e-4 as a string: a config field that takes a number takes it as one."""
    from acsla import paths
    from acsla.config import parse_assignment
    from acsla.learning.config import DQNConfig, load_config

    cfg = load_config(DQNConfig, paths.ROOT / "train" / "dqn.yaml", dict(parse_assignment(a) for a in ["dqn.lr=1e-4", "run.max_abs_q=5e3"]))
    assert cfg.dqn.lr == 1e-4 and cfg.run.max_abs_q == 5e3
