"""Training on several scenario variants at once (env.variants, acsla/learning/mixture.py): the
variants' envs step in turn into one replay, a resumed run continues exactly, and a variant one
network cannot fly is refused in one line before any work."""
from __future__ import annotations

from unittest import mock

import numpy as np
import pytest
import torch

from acsla.cli import main
from acsla.config import ConfigError
from acsla.learning.checkpoint import load_checkpoint
from tiny_training import NET, REPLAY, build_config, killed_at, train

RUN = {"log_every": 10, "eval_every": 100000, "checkpoint_every": 20, "eval_episodes": 1}
ENV = {"num_envs": 2, "overrides": {"episode.k_max": 20}, "variants": [{"team.num_auvs": 2}, {"team.num_auvs": 3}]}
TEACHER = {"policy": "greedy", "steps": 6, "pretrain_updates": 5, "batch": 4, "dagger": True}
DDPG = {"seed": 4, "env": ENV, "net": NET, "run": RUN, "sasf": {"sync_every": 15, "train_on": "team"}, "teacher": TEACHER,
        "ddpg": {"warmup": 20, "batch": 16, "actor_lr": 1e-3, "critic_lr": 1e-3, "noise_steps": 50, "saturation_penalty": 0.01, "n_step": 1, "buffer": REPLAY}}
DQN = {"seed": 4, "env": ENV, "net": NET, "run": RUN, "sasf": {"sync_every": 15, "train_on": "team"}, "teacher": TEACHER,
       "dqn": {"warmup": 20, "batch": 16, "n_step": 1, "buffer": REPLAY}}


def logged(out, algorithm: str, name: str) -> np.ndarray:
    return np.loadtxt(out / algorithm / "scalars" / f"{name}.csv", delimiter=",", ndmin=2)


@pytest.mark.parametrize("algorithm, base", [("ddpg", DDPG), ("dqn", DQN)])
def test_variants_step_in_turn_into_one_replay(tmp_path, algorithm, base):
    """40 env steps over two variants (2 and 3 AUVs, 2 scenarios each): 20 steps each, every AUV's
    one-step transitions into the one replay, 20 x 2 x 2 + 20 x 3 x 2 = 200 (the base scenario
    alone, 4 AUVs, would have filled 320), and the teacher demonstrates on both."""
    state = load_checkpoint(train(build_config(algorithm, base, tmp_path, **{"run.total_steps": 40})))
    assert state["step"] == 40
    replay = logged(tmp_path, algorithm, "replay")
    assert replay[-1].tolist() == [40, 200]
    assert state["demonstrations"]["_storage"]["_len"] == 6 * 2 * 2 + 6 * 2 * 3  # a ring of the first variant's 24 would hold 24


def test_a_run_over_variants_resumes_exactly(tmp_path):
    """Killed right after its checkpoint at step 20 and resumed, the run ends with the actor of
    the run that never stopped (the variant an env step steps is a function of the step)."""
    whole = load_checkpoint(train(build_config("ddpg", DDPG, tmp_path / "whole", **{"run.total_steps": 40}), keep=True))
    killed_at(tmp_path / "whole", 20, tmp_path / "split")
    split = load_checkpoint(train(build_config("ddpg", DDPG, tmp_path / "split", **{"run.total_steps": 40}), resume=True))
    for key in whole["actor"]:
        assert torch.equal(whole["actor"][key], split["actor"][key]), key


def test_variants_step_in_turn_and_fly_other_targets():
    """Env step k steps variant k mod V; each variant trains on every AUV of its own team; and
    variant v's seeds are the run's plus v x VARIANT_SEED_STRIDE, so two variants differing in
    team size alone do not search for the same targets (with the stride 0 they would)."""
    from acsla.learning.mixture import VARIANT_SEED_STRIDE, Mixture

    def targets(stride: int) -> list:
        cfg = build_config("ddpg", DDPG, None, **{"env.processes": 1})
        with mock.patch("acsla.learning.mixture.VARIANT_SEED_STRIDE", stride), Mixture(cfg, actions="continuous") as envs:
            envs.prepare(1, 1, 0.9, None)
            envs.restart(0)
            assert [m.env.num_auvs for m in envs.members] == [2, 3]
            assert [m.trainers for m in envs.members] == [[[0, 1]], [[0, 1, 2]]]
            assert [m.seed_offset for m in envs.members] == [0, stride]
            assert envs.at(0) is envs.members[0] and envs.at(1) is envs.members[1] and envs.at(42) is envs.members[0]
            return [sorted(np.asarray(m.env.tasks[0].world.target_cells).ravel().tolist()) for m in envs.members]

    ours = targets(VARIANT_SEED_STRIDE)
    assert ours[0] != ours[1]
    same = targets(0)
    assert same[0] == same[1] and same[0] == ours[0]


@pytest.mark.parametrize("variants, field", [
    ([[1, 2]], "env.variants[0]"),
    ([{}], "env.variants"),
    ([{"observation.route": True}], "env.variants"),
])
def test_bad_variants_are_refused_when_the_config_loads(variants, field):
    with pytest.raises(ConfigError) as err:
        build_config("ddpg", DDPG, None, **{"env.variants": variants})
    assert err.value.field == field and "\n" not in str(err.value)


def test_variants_with_independent_learners_are_refused():
    with pytest.raises(ConfigError, match=r"^env\.variants: independent learners"):
        build_config("ddpg", DDPG, None, **{"sasf.learners": "independent"})


@pytest.mark.parametrize("variants, extra, message", [
    ([{"team.num_auvs": 2}, {"region.size": [30, 30], "region.cells": [30, 30]}], {}, r"^env\.variants: variant 1 gives network inputs"),
    ([{"team.num_auvs": 2}, {"team.num_auvs": 40}], {}, r"^env\.variants\[1\] team\.num_auvs: must be between 1 and"),
    ([{"team.num_auvs": 3}, {"team.num_auvs": 1}], {"sasf.learner": 2}, r"^sasf\.learner: must be an AUV of the team \(variant 1\): below 1, got 2$"),
])
def test_a_variant_one_network_cannot_fly_is_refused_before_training(tmp_path, variants, extra, message):
    changes = {"env.variants": variants, "env.processes": 1, "run.total_steps": 5, **extra}
    with pytest.raises(ConfigError, match=message):
        train(build_config("ddpg", DDPG, tmp_path, **changes))
    assert not (tmp_path / "checkpoint.pt").exists()


def test_the_cli_refuses_a_bad_variant_in_one_line(tmp_path, capsys):
    from acsla import paths

    code = main(["train", "ddpg", "--config", str(paths.TRAIN / "ddpg.yaml"), f"run.out={tmp_path}", 'env.variants=[{"observation.route": true}]'])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env.variants" in err[0]
