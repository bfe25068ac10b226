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
from acsla.policies.travel import swap_improved, turn_then_straight_time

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


def _planner_and_view(seed: int = 0, **overrides):
    env = acsla.make_env("paper", seed=seed, **{"fusion.mode": "exact_once", **overrides})
    step = env.reset()
    policy = make_policy("lookahead", np.random.default_rng(seed))
    policy.reset(env.task)
    for _ in range(5):  # off the start line: headings and maps differ between AUVs
        step = env.step(policy.act(env.task.view(step.observation)))
    return env.task, policy, env.task.view(step.observation)


def test_distinct_looks_give_the_sums_of_every_look():
    # Querying each distinct predicted position once and summing step by step gives the same
    # evidence, bit for bit, as one footprint query over all K^2 x H looks and one bincount.
    from acsla.policies.lookahead import look_drifts

    task, policy, view = _planner_and_view()
    points = policy._predicted_sonar(view.positions[:, :2], view.headings, view.sonars)  # (A, S, H, 3)
    a, s, h = points.shape[:3]
    origin, cells, p_d, p_f = task.expected_footprint(points.reshape(-1, 3))
    empty, target = look_drifts(p_d, p_f)
    c = view.P.shape[1]
    look, pair_cells, towards_empty, towards_target, bounds = policy._drifts(points)
    for auv in range(a):
        mine = origin // (s * h) == auv
        index = (origin[mine] - auv * s * h) // h * c + cells[mine]
        part = slice(bounds[auv, 0], bounds[auv, -1])
        seen = np.zeros(c, dtype=bool)
        seen[pair_cells[part]] = True
        compact = (np.cumsum(seen) - 1)[pair_cells[part]]
        for direct, drift in ((empty, towards_empty), (target, towards_target)):
            full = np.bincount(index, direct[mine], minlength=s * c).reshape(s, c)
            got = policy._evidence(look[part], compact, drift[part], bounds[auv] - bounds[auv, 0], int(seen.sum()))
            np.testing.assert_array_equal(got, full[:, seen])
            assert not full[:, ~seen].any()  # no look reaches the cells left out


def test_courier_heads_for_the_far_teammate_whose_map_differs():
    import dataclasses

    _, policy, view = _planner_and_view()
    positions = view.positions.copy()
    positions[:, :2] = [[5.0, 5.0], [20.0, 5.0], [5.0, 20.0], [6.0, 6.0]]  # AUV 3 is within R_c of AUV 0
    P = np.full_like(view.P, 0.5)
    P[1, 7] = P[2, 7] = P[3, 9] = 0.001  # 1 and 2 decided a cell 0 has open, 3 another
    headings = np.zeros(len(P))  # all facing east: AUV 1 is ahead of AUV 0, AUV 2 abeam
    view = dataclasses.replace(view, positions=positions, headings=headings, P=P)
    assert policy._couriers(view, [0]) == {0: 1}  # the sooner reached of the two far ones; 3 is in range
    same = dataclasses.replace(view, P=np.full_like(P, 0.5))
    assert policy._couriers(same, [0]) == {}  # nothing to carry: it flies on
    gone = dataclasses.replace(view, active=np.array([True, False, True, True]))
    assert policy._couriers(gone, [0]) == {0: 2}  # a dropped-out AUV hears nothing


def test_courier_changes_the_idle_auvs_only():
    # With the courier off the idle AUVs fly on; on, they turn towards a teammate. Either way the
    # AUVs with a goal or looks to make steer the same.
    import dataclasses

    _, on, view = _planner_and_view()
    _, off, _ = _planner_and_view(**{"planners.lookahead_courier": False})
    P = np.where(np.arange(view.P.shape[1]) < 400, 0.001, 0.999)[None].repeat(len(view.P), axis=0)  # every map decided
    P[1:, 0] = 0.5  # ...but AUVs 1-3 still lack one decision AUV 0 holds
    positions = view.positions.copy()
    positions[:, :2] = [[20.0, 20.0], [5.0, 5.0], [6.0, 6.0], [5.0, 7.0]]
    sonars = view.sonars + (positions - view.positions) * [1, 1, 0]  # the sonars move with the hulls
    view = dataclasses.replace(view, P=P, L=np.log((1 - P) / P), positions=positions, sonars=sonars)
    a, b = on.act(view), off.act(view)
    assert a[0] != b[0] and np.allclose(a[1:], b[1:])


def test_swap_improved():
    crossed = np.array([[9.0, 1.0], [1.0, 9.0]])  # each vehicle is nearer the other's goal
    np.testing.assert_array_equal(swap_improved(crossed, np.ones((2, 2), dtype=bool)), [1, 0])
    np.testing.assert_array_equal(swap_improved(crossed, np.array([[True, False], [True, True]])), [0, 1])  # 0 may not take goal 1
    np.testing.assert_array_equal(swap_improved(np.array([[1.0, 9.0], [9.0, 1.0]]), np.ones((2, 2), dtype=bool)), [0, 1])  # already the best
    rng = np.random.default_rng(0)
    times = rng.uniform(1, 10, (5, 5))
    goal = swap_improved(times, np.ones((5, 5), dtype=bool))
    assert sorted(goal) == list(range(5)) and times[np.arange(5), goal].sum() <= np.trace(times)
    for v in range(5):  # no single swap shortens it further
        for w in range(5):
            assert times[v, goal[w]] + times[w, goal[v]] >= times[v, goal[v]] + times[w, goal[w]] - 1e-9


@pytest.mark.parametrize("swap", [False, True])
def test_swap_goals_uncrosses_kept_goals(swap):
    # Two AUVs heading north keep each other's better goal from last step: swapped (on) they each
    # take the cell straight ahead; kept (off) they fly crossed.
    import dataclasses

    task, policy, view = _planner_and_view(**{"planners.lookahead_swap_goals": swap})
    nx = task.scenario.region.cells[0]
    ahead_of_0, ahead_of_1 = 20 * nx + 5, 20 * nx + 20  # the cells at (5.5, 20.5) and (20.5, 20.5)
    P = np.full_like(view.P, 0.001)  # every map decided but for those two cells
    P[:, [ahead_of_0, ahead_of_1]] = 0.5
    positions = view.positions.copy()
    positions[:, :2] = [[5.0, 5.0], [20.0, 5.0], [12.0, 3.5], [12.0, 9.0]]
    sonars = view.sonars + (positions - view.positions) * [1, 1, 0]
    headings = np.full(len(P), np.pi / 2)
    view = dataclasses.replace(view, P=P, L=np.log((1 - P) / P), positions=positions, sonars=sonars, headings=headings)
    policy.goals = {0: ahead_of_1, 1: ahead_of_0}
    policy.act(view)
    assert (policy.goals[0], policy.goals[1]) == ((ahead_of_0, ahead_of_1) if swap else (ahead_of_1, ahead_of_0))


@pytest.mark.parametrize("radius", [0.0, 3.0, 4.2])
def test_cluster_sizes_and_claims_match_the_pairwise_distances(radius):
    """The stencil over the grid counts what the (cells x cells) distance table would, on
    rectangular cells too, without the table (GBs at 100 m)."""
    from acsla.grid import cell_centres

    env = acsla.make_env("paper", **{"region.size": [30.0, 15.0], "region.cells": [40, 10], "planners.lookahead_cluster_radius": radius})
    policy = make_policy("lookahead", np.random.default_rng(0))
    policy.reset(env.task)
    xy = cell_centres(env.task.scenario.region)
    apart = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    cells = np.flatnonzero(np.random.default_rng(1).random(len(xy)) < 0.3)
    near = apart <= max(radius, 1e-9)
    assert np.array_equal(policy._cluster_sizes(cells), near[np.ix_(cells, cells)].sum(axis=1))
    reach = max(radius, env.task.scenario.team.sensing_radius)
    assert all(np.array_equal(policy._claimed_by(g), apart[g] <= reach) for g in cells[:20])
