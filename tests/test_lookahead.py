"""The look-ahead planner (acsla/policies/lookahead.py): its travel-time geometry against analytic
values, its config rules, determinism, a whole episode, and its use as a teacher."""
from __future__ import annotations

import numpy as np
import pytest

import acsla
from acsla import paths
from acsla.config import ConfigError
from acsla.evaluate import play
from acsla.policies import make_policy
from acsla.policies.travel import turn_then_straight_time

SPEED, RATE = 0.5, np.radians(30.0)  # the paper's hull: 0.5 m/s, 30 degrees per second
R = SPEED / RATE  # its turning radius


@pytest.mark.parametrize(
    "goal, heading, seconds",
    [
        ((7.0, 0.0), 0.0, 7.0 / SPEED),  # dead ahead: straight on
        ((R, R), 0.0, (np.pi / 2) / RATE),  # a quarter circle to the left
        ((R, -R), 0.0, (np.pi / 2) / RATE),  # ... and to the right
        ((0.0, 2 * R), 0.0, np.pi / RATE),  # a half circle: the goal abeam at the diameter
        ((-2 * R, -3.0), np.pi / 2, np.pi / RATE + 3.0 / SPEED),  # heading north, the goal behind: a half turn left, then 3 m
    ],
)
def test_travel_time_analytic(goal, heading, seconds):
    t = turn_then_straight_time(np.zeros(2), heading, np.array([goal]), SPEED, RATE)
    assert t[0] == pytest.approx(seconds, rel=1e-9)


def test_travel_time_tangent():
    # Goal at distance D from the left circle's centre: the arc to the tangent point, then the
    # tangent's length sqrt(D^2 - R^2). Here the goal is straight above the centre at 2R: the arc
    # turns by 90 + 30 degrees (asin(R / 2R) = 30 degrees beyond the bearing of 90 degrees).
    t = turn_then_straight_time(np.zeros(2), 0.0, np.array([[0.0, 3 * R]]), SPEED, RATE)
    assert t[0] == pytest.approx(np.radians(120.0) / RATE + np.sqrt(3.0) * R / SPEED, rel=1e-9)
    # Never faster than the straight line, and mirror images take the same time.
    goals = np.random.default_rng(0).uniform(-10, 10, (200, 2))
    times = turn_then_straight_time(np.zeros(2), 0.0, goals, SPEED, RATE)
    assert (times >= np.hypot(goals[:, 0], goals[:, 1]) / SPEED - 1e-9).all()
    np.testing.assert_allclose(times, turn_then_straight_time(np.zeros(2), 0.0, goals * [1, -1], SPEED, RATE), rtol=1e-9)


@pytest.mark.parametrize(
    "field_name, value, fragment",
    [
        ("lookahead_horizon", 1, ">= 2"),
        ("lookahead_candidates", 1, ">= 2"),
        ("lookahead_min_value", -0.1, ">= 0"),
        ("lookahead_cluster_radius", -1.0, ">= 0"),
    ],
)
def test_config_rules(field_name, value, fragment):
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("paper", **{f"planners.{field_name}": value})
    message = str(err.value)
    assert "\n" not in message and err.value.field == f"planners.{field_name}" and fragment in err.value.rule, message


def _actions(seed: int, steps: int) -> np.ndarray:
    env = acsla.make_env("paper", seed=seed, **{"fusion.mode": "exact_once"})
    policy = make_policy("lookahead", np.random.default_rng(seed))
    step = env.reset()
    policy.reset(env.task)
    out = []
    for _ in range(steps):
        action = policy.act(env.task.view(step.observation))
        out.append(action)
        step = env.step(action)
    return np.array(out)


def test_seeded_and_deterministic():
    a, b = _actions(3, 12), _actions(3, 12)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a).max() <= np.radians(30.0) + 1e-12
    assert not np.array_equal(a, _actions(4, 12))  # another layout, other turns


def test_small_episode_decided_at_full_accuracy():
    # A 15 x 15 m region of 1 m cells, 2 AUVs, 1 target: the whole search ends well before k_max
    # (a loose bound: greedy and lookahead both take well under 150 steps here).
    overrides = {"region.size": [15.0, 15.0], "region.cells": [15, 15], "team.num_auvs": 2, "targets.count": 1,
                 "fusion.mode": "exact_once", "episode.k_max": 400}
    env = acsla.make_env("paper", **overrides)
    summary = play(env, make_policy("lookahead", np.random.default_rng(0)), seed=0)
    assert summary["hit_k_max"] == 0.0 and summary["search_time"] < 400
    assert summary["accuracy"] == 1.0


def test_teacher_policy_accepts_lookahead():
    from acsla.learning.config import DDPGConfig, load_config

    cfg = load_config(DDPGConfig, paths.TRAIN / "ddpg_teacher.yaml", {"teacher.policy": "lookahead"})
    assert cfg.teacher.policy == "lookahead"
    with pytest.raises(ConfigError) as err:
        load_config(DDPGConfig, paths.TRAIN / "ddpg_teacher.yaml", {"teacher.policy": "nosuch"})
    assert err.value.field == "teacher.policy" and "lookahead" in err.value.rule
