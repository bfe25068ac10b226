"""planners.lawnmower_endgame: once an AUV's lanes are flown, a planner flies its re-acquisition."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from acsla.config import ConfigError
from acsla.evaluate import same_setup
from acsla.policies import OWN_FIELDS, make_policy
from acsla.policies.base import steer
from acsla.scenario import load_scenario
from acsla.task import make_env

# The seamount's flanks hide cells from the lanes, so the re-acquisition has work to do.
STEEP = {"fusion.mode": "exact_once", "episode.k_max": 400}


def test_an_unknown_endgame_is_refused_naming_the_field():
    with pytest.raises(ConfigError, match=r"planners\.lawnmower_endgame.*must be one of nearest, greedy, lookahead, got 'courier'"):
        load_scenario("paper", {"planners.lawnmower_endgame": "courier"})


@pytest.mark.parametrize("endgame", ["greedy", "lookahead"])
def test_the_lanes_are_flown_as_before_and_the_endgame_is_the_planners(endgame):
    """Step for step on one trajectory: an AUV on its lanes turns as the nearest-cell lawnmower
    turns it, and one whose lanes are flown as the endgame planner plans it for the AUVs
    re-acquiring (the others take no part in its claims); the episode ends decided."""
    env = make_env("seamount", seed=0, **STEEP, **{"planners.lawnmower_endgame": endgame})
    task = env.task
    task.reseed(0)
    step = env.reset()
    mower, nearest, planner = make_policy("lawnmower", np.random.default_rng(0)), make_policy("lawnmower", np.random.default_rng(0)), make_policy(endgame, np.random.default_rng(0))
    for policy in (mower, nearest, planner):
        policy.reset(task)
    nearest.endgame = None  # the same lanes, with the nearest-cell re-acquisition
    differed = 0
    while not step.last():
        view = task.view(step.observation)
        action = mower.act(view)
        lanes = ~((mower.guide.laps > 0) & view.active)
        before = nearest.act(view)
        np.testing.assert_array_equal(action[lanes], before[lanes])
        if not lanes.all():
            planned = steer(view, planner.desired(view, ~lanes), task.scenario)
            np.testing.assert_array_equal(action[~lanes], planned[~lanes])
            differed += int((before[~lanes] != action[~lanes]).any())
        step = env.step(action)
    summary = task.episode_summary()
    assert summary["hit_k_max"] == 0 and summary["accuracy"] == 1.0, summary
    assert (mower.guide.laps > 0).all() and differed > 0  # every AUV reached its endgame, which is not the nearest cell's


def test_a_planners_subset_leaves_the_others_out_of_its_claims():
    """desired(view, mask): the masked AUVs planned as if the others were not searching; the
    others keep their headings."""
    env = make_env("paper", seed=0, **STEEP)
    task = env.task
    task.reseed(0)
    step = env.reset()
    greedy = make_policy("greedy", np.random.default_rng(0))
    greedy.reset(task)
    for _ in range(5):
        step = env.step(greedy.act(task.view(step.observation)))
    view = task.view(step.observation)
    mask = np.array([False, True, False, True])
    planned = greedy.desired(view, mask)
    alone = greedy.desired(dataclasses.replace(view, active=view.active & mask))
    np.testing.assert_array_equal(planned, alone)
    np.testing.assert_array_equal(planned[~mask], view.headings[~mask])
    np.testing.assert_array_equal(steer(view, greedy.desired(view), task.scenario), greedy.act(view))


def test_the_endgame_planners_fields_are_compared_where_the_lawnmower_ran():
    assert "lawnmower_endgame" in OWN_FIELDS["lawnmower"]
    nearest = load_scenario("paper").to_dict()
    ahead = load_scenario("paper", {"planners.lawnmower_endgame": "lookahead"}).to_dict()
    longer = load_scenario("paper", {"planners.lawnmower_endgame": "lookahead", "planners.lookahead_horizon": 6}).to_dict()
    assert same_setup(nearest, ahead, {"greedy"}) and not same_setup(nearest, ahead, {"lawnmower"})
    assert not same_setup(ahead, longer, {"lawnmower"})  # the endgame reads lookahead_horizon
    assert same_setup(nearest, load_scenario("paper", {"planners.lookahead_horizon": 6}).to_dict(), {"lawnmower"})  # the nearest endgame does not
    recorded = load_scenario("paper").to_dict()
    del recorded["planners"]["lawnmower_endgame"]  # a folder written before the field: the nearest cell
    assert same_setup(recorded, nearest, {"lawnmower"}) and not same_setup(recorded, ahead, {"lawnmower"})


def test_holes_first_sends_the_nearest_auv_to_each_cell_no_map_has_decided():
    """planners.lawnmower_holes_first: once every AUV's lanes are flown, each cell undecided on
    every working map (a hole) gets the nearest AUV, the closest pair first; the others go for the
    nearest cell their own map leaves open, as before. While lanes are flown, nothing changes."""
    from acsla.grid import cell_centres
    from acsla.lanes import ROUTE_PLANNER_FIELDS, reacquisition_goals

    sc = load_scenario("paper", {"planners.lawnmower_holes_first": True})
    before = load_scenario("paper")
    cell_xy = cell_centres(sc.region)
    P = np.full((3, len(cell_xy)), 0.001)  # every map decided...
    hole, own = np.argmin(np.linalg.norm(cell_xy - [2.5, 2.5], axis=1)), np.argmin(np.linalg.norm(cell_xy - [20.5, 20.5], axis=1))
    P[:, hole] = 0.5  # ...but one cell, open on all three
    P[1, own] = 0.5  # and one open on AUV 1's map only, next to it
    xy = np.array([[12.0, 12.0, -2.0], [19.0, 19.0, -2.0], [4.0, 12.0, -2.0]])
    headings, active, everyone = np.zeros(3), np.ones(3, dtype=bool), np.arange(3)
    goals = reacquisition_goals(sc, cell_xy, P, xy, headings, active, everyone)
    np.testing.assert_array_equal(goals[2], cell_xy[hole])  # the nearest AUV takes the hole
    np.testing.assert_array_equal(goals[1], cell_xy[own])  # the rest as before
    plain = reacquisition_goals(before, cell_xy, P, xy, headings, active, everyone)
    np.testing.assert_array_equal(plain[0], cell_xy[hole])  # before: AUV 0 (first in the turn order) claimed it
    some = np.array([1, 2])  # AUV 0 still on its lanes: the holes rule waits
    np.testing.assert_array_equal(reacquisition_goals(sc, cell_xy, P, xy, headings, active, some), reacquisition_goals(before, cell_xy, P, xy, headings, active, some))
    assert "lawnmower_holes_first" in ROUTE_PLANNER_FIELDS and "lawnmower_holes_first" in OWN_FIELDS["lawnmower"]
    assert not same_setup(before.to_dict(), sc.to_dict(), {"lawnmower"}) and same_setup(before.to_dict(), sc.to_dict(), {"greedy"})


def test_an_unknown_gather_is_refused_naming_the_field():
    with pytest.raises(ConfigError, match=r"planners\.lawnmower_gather.*must be one of none, meet, owners, meet_owners, got 'rendezvous'"):
        load_scenario("paper", {"planners.lawnmower_gather": "rendezvous"})


def test_holes_early_without_holes_first_is_refused_naming_the_field():
    with pytest.raises(ConfigError, match=r"^planners\.lawnmower_holes_early: needs lawnmower_holes_first"):
        load_scenario("paper", {"planners.lawnmower_holes_early": True})


def test_meet_sends_the_team_to_its_centroid_while_its_maps_are_apart():
    """planners.lawnmower_gather meet: once every lane is flown, while more cells are open on the
    team map but decided on some map than a sensing disc holds, and the AUVs without a hole are
    not one R_c network, those AUVs head for their centroid; a hole still gets its nearest AUV
    first (holes first), and a connected team, a small disagreement or a lane still flown leaves
    the goals as before."""
    from acsla.grid import cell_centres
    from acsla.lanes import ROUTE_PLANNER_FIELDS, reacquisition_goals

    holes = load_scenario("paper", {"planners.lawnmower_holes_first": True})
    meet = load_scenario("paper", {"planners.lawnmower_holes_first": True, "planners.lawnmower_gather": "meet"})
    cell_xy = cell_centres(meet.region)
    P = np.full((3, len(cell_xy)), 0.001)  # every map decided...
    hole = np.argmin(np.linalg.norm(cell_xy - [2.5, 2.5], axis=1))
    P[:, hole] = 0.5  # ...but one cell, open on all three
    east = cell_xy[:, 0] > 12.5
    P[0, east] = 0.5  # and AUV 0 has not heard of the eastern half: the team map leaves it open
    xy = np.array([[2.0, 20.0, -2.0], [22.0, 20.0, -2.0], [4.0, 4.0, -2.0]])
    headings, active, everyone = np.zeros(3), np.ones(3, dtype=bool), np.arange(3)
    goals = reacquisition_goals(meet, cell_xy, P, xy, headings, active, everyone)
    np.testing.assert_array_equal(goals[2], cell_xy[hole])  # the hole's nearest AUV takes it
    np.testing.assert_allclose(goals[0], [12.0, 20.0])  # the other two meet halfway
    np.testing.assert_allclose(goals[1], [12.0, 20.0])
    apart = reacquisition_goals(holes, cell_xy, P, xy, headings, active, everyone)
    assert not np.allclose(apart[0], [12.0, 20.0])  # without it: AUV 0 goes for its own open cells
    near = xy.copy()
    near[1, :2] = [9.0, 20.0]  # within R_c of AUV 0: connected, no meeting
    np.testing.assert_array_equal(reacquisition_goals(meet, cell_xy, P, near, headings, active, everyone), reacquisition_goals(holes, cell_xy, P, near, headings, active, everyone))
    few = P.copy()
    few[0, east] = 0.001
    few[0, np.flatnonzero(east)[:20]] = 0.5  # 20 cells apart: fewer than a sensing disc holds
    np.testing.assert_array_equal(reacquisition_goals(meet, cell_xy, few, xy, headings, active, everyone), reacquisition_goals(holes, cell_xy, few, xy, headings, active, everyone))
    some = np.array([0, 1])  # AUV 2 still on its lanes: the rule waits
    np.testing.assert_array_equal(reacquisition_goals(meet, cell_xy, P, xy, headings, active, some), reacquisition_goals(holes, cell_xy, P, xy, headings, active, some))
    assert "lawnmower_gather" in ROUTE_PLANNER_FIELDS and "lawnmower_gather" in OWN_FIELDS["lawnmower"]
    assert not same_setup(holes.to_dict(), meet.to_dict(), {"lawnmower"}) and same_setup(holes.to_dict(), meet.to_dict(), {"greedy"})


@pytest.mark.parametrize("gather", ["owners", "meet_owners"])
def test_owners_sends_the_auv_whose_map_keeps_a_cell_open_on_the_team_map(gather):
    """planners.lawnmower_gather owners: once every lane is flown, a cell the team map (the mean
    of the maps) leaves open is first the goal of the AUV whose map keeps it open (the highest map
    on a mean below one half), not of whichever AUV is nearest: here AUV 0's map alone calls a cell
    a target that the others decide empty, and AUV 0 goes there although another open cell is
    next to it. With a lane still flown the goals are as before."""
    from acsla.grid import cell_centres
    from acsla.lanes import reacquisition_goals

    holes = load_scenario("paper", {"planners.lawnmower_holes_first": True})
    owners = load_scenario("paper", {"planners.lawnmower_holes_first": True, "planners.lawnmower_gather": gather})
    cell_xy = cell_centres(owners.region)
    P = np.full((3, len(cell_xy)), 0.001)
    near, far = np.argmin(np.linalg.norm(cell_xy - [13.5, 12.5], axis=1)), np.argmin(np.linalg.norm(cell_xy - [22.5, 22.5], axis=1))
    P[1, near] = 0.5  # open on AUV 1's map only (the team map: open)
    P[0, far] = 0.999  # AUV 0's map alone holds a target there (the team map: open)
    xy = np.array([[12.0, 12.0, -2.0], [4.0, 12.0, -2.0], [4.0, 4.0, -2.0]])
    headings, active, everyone = np.zeros(3), np.ones(3, dtype=bool), np.arange(3)
    goals = reacquisition_goals(owners, cell_xy, P, xy, headings, active, everyone)
    np.testing.assert_array_equal(goals[0], cell_xy[far])  # its own disagreement first
    np.testing.assert_array_equal(goals[1], cell_xy[near])
    before = reacquisition_goals(holes, cell_xy, P, xy, headings, active, everyone)
    np.testing.assert_array_equal(before[0], cell_xy[near])  # without: the nearest open cell
    some = np.array([0, 1])  # AUV 2 still on its lanes
    np.testing.assert_array_equal(reacquisition_goals(owners, cell_xy, P, xy, headings, active, some), reacquisition_goals(holes, cell_xy, P, xy, headings, active, some))


def test_holes_early_sends_an_auv_done_with_its_lanes_to_a_hole_no_lane_ahead_passes():
    """planners.lawnmower_holes_early (with holes first): while lanes are still flown, a hole
    farther than R_s from every leg still ahead goes to its nearest AUV whose lanes are flown; a
    hole by a leg ahead waits for that lane, and without the field every hole waits."""
    from acsla.autopilot import LineOfSight
    from acsla.grid import cell_centres
    from acsla.lanes import ROUTE_PLANNER_FIELDS, legs_ahead, reacquisition_goals

    holes = load_scenario("paper", {"planners.lawnmower_holes_first": True})
    early = load_scenario("paper", {"planners.lawnmower_holes_first": True, "planners.lawnmower_holes_early": True})
    cell_xy = cell_centres(early.region)
    P = np.full((3, len(cell_xy)), 0.001)
    behind, by_lane = np.argmin(np.linalg.norm(cell_xy - [2.5, 2.5], axis=1)), np.argmin(np.linalg.norm(cell_xy - [20.5, 20.5], axis=1))
    P[:, [behind, by_lane]] = 0.5  # two holes, open on every map
    xy = np.array([[12.0, 12.0, -2.0], [5.0, 20.0, -2.0], [20.0, 5.0, -2.0]])
    guide = LineOfSight([np.array([[0.0, 0.0]]), np.array([[0.0, 0.0]]), np.array([[20.0, 5.0], [20.0, 22.0]])], 2.0, 1.0)
    guide.index[2] = 1  # AUV 2 flies north up x = 20 m, past the second hole
    ahead = legs_ahead(guide, xy, np.array([2]))
    np.testing.assert_allclose(ahead, [[[20.0, 5.0], [20.0, 22.0]]])
    headings, active, done = np.zeros(3), np.ones(3, dtype=bool), np.array([0, 1])
    goals = reacquisition_goals(early, cell_xy, P, xy, headings, active, done, ahead)
    np.testing.assert_array_equal(goals[0], cell_xy[behind])  # the hole behind the lanes, now
    waiting = reacquisition_goals(holes, cell_xy, P, xy, headings, active, done, ahead)
    np.testing.assert_array_equal(waiting[0], cell_xy[by_lane])  # without: AUV 0's nearest open cell
    np.testing.assert_array_equal(reacquisition_goals(early, cell_xy, P, xy, headings, active, done), waiting)  # no legs given: as before
    assert "lawnmower_holes_early" in ROUTE_PLANNER_FIELDS and "lawnmower_holes_early" in OWN_FIELDS["lawnmower"]
