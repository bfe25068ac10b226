"""planners.lane_split: the default plan is today's, the rows plan flies every lane's length once
over the team from where each AUV starts, and both the lawnmower and observation.route fly it."""
import itertools

import numpy as np
import pytest

from acsla import paths
from acsla.autopilot import lane_routes
from acsla.evaluate import play, read_rows, same_setup
from acsla.lane_split import assignment, row_routes
from acsla.lanes import ROUTE_PLANNER_FIELDS, survey_guide
from acsla.policies import OWN_FIELDS, make_policy
from acsla.scenario import load_scenario, start_positions
from acsla.task import CooperativeSearch, make_env

CROWDED = {"fusion.mode": "exact_once", "team.start.centre": [8, 8], "team.start.within_communication": False}  # docs/generalisation.md's cells


def crowded(n: int, size: int = 25, **more) -> dict:
    return {**CROWDED, "team.num_auvs": n, "region.size": [size, size], "region.cells": [size, size], **more}


def lane_legs(routes: list[np.ndarray]) -> list[tuple[float, float, float]]:
    """(x, y_low, y_high) of every north-south leg of the routes (the legs between lanes run east-west)."""
    legs = []
    for route in routes:
        for a, b in zip(route[:-1], route[1:]):
            if abs(a[0] - b[0]) < 1e-9 and abs(a[1] - b[1]) > 1e-9:
                legs.append((float(a[0]), float(min(a[1], b[1])), float(max(a[1], b[1]))))
    return legs


def test_the_default_plan_is_lane_routes():
    for n in (1, 3, 4, 8, 16):
        scenario = load_scenario("paper", crowded(n))
        assert scenario.planners.lane_split == "none"
        task = CooperativeSearch(scenario)
        task.world.reset()
        lanes, guide = survey_guide(scenario, task.world.seabed, task.world.physics.sonar_origins())
        expected = lane_routes(scenario, lanes)
        assert len(guide.routes) == n and all(np.array_equal(a, b) for a, b in zip(guide.routes, expected))


def test_the_default_plan_flies_the_recorded_crowded_episode():
    """The lawnmower with 16 AUVs in 25 m, seed 0, as docs/results/generalisation recorded it
    before lane_split existed."""
    recorded = next(r for r in read_rows(paths.ROOT / "docs" / "results" / "generalisation" / "paper_25m" / "episodes.csv") if r["policy"] == "lawnmower" and r["num_auvs"] == 16 and r["seed"] == 0)
    env = make_env(load_scenario("paper", crowded(16, **{"episode.k_max": 2000, "targets.count": 3})))
    row = play(env, make_policy("lawnmower", np.random.default_rng(0)), 0)
    assert (row["search_time"], row["collisions"]) == (recorded["search_time"], recorded["collisions"])


@pytest.mark.parametrize("n, lanes, size", [
    (16, [5.5, 11.0, 16.5, 22.0], 25),  # 4 rows of 4
    (8, [5.5, 11.0, 16.5, 22.0], 25),
    (3, [5.5, 11.0, 16.5, 22.0], 25),  # a pass of 3, then the fourth lane alone
    (4, [5.5, 11.0, 16.5, 22.0], 25),
    (8, [5.6, 11.6, 17.5, 23.5, 29.4, 35.3], 40),  # 6 lanes: two get a second piece
    (16, [6.0, 12.4, 18.8, 25.1, 31.5, 37.9, 44.2, 50.6, 57.0], 60),
    (5, [5.0, 9.0, 13.0, 17.0, 21.0, 25.0, 29.0, 33.0, 37.0, 41.0, 45.0], 50),  # two passes of 5, one lane left
    (1, [5.0, 10.0, 15.0, 20.0], 25),
])
def test_rows_fly_every_lanes_length_exactly_once(n, lanes, size):
    scenario = load_scenario("paper", crowded(n, size, **{"planners.lane_split": "rows"}))
    inset = scenario.team.boundary_margin
    routes = row_routes(scenario, np.array(lanes), start_positions(scenario))
    assert len(routes) == n and all(len(r) >= 2 for r in routes)  # every AUV flies some lane
    legs = lane_legs(routes)
    for x in lanes:
        ours = sorted((a, b) for lx, a, b in legs if abs(lx - x) < 1e-9)
        assert ours, f"lane {x} unflown"
        assert ours[0][0] == pytest.approx(inset) and ours[-1][1] == pytest.approx(size - inset)
        assert all(b0 == pytest.approx(a1) for (_, b0), (a1, _) in zip(ours[:-1], ours[1:]))  # pieces meet end to start: no gap, no overlap
    assert {round(x, 9) for x, _, _ in legs} == {round(x, 9) for x in lanes}  # no lane re-spaced or added


def test_rows_cut_a_crowded_teams_lanes_into_rows_abreast():
    """16 AUVs on 4 lanes in 25 m: 4 rows of 4 pieces each 4.75 m long, all flown north from the
    team's start in the south-west, each piece's first waypoint no farther from its AUV than the
    assignment with the least summed squared finish puts it."""
    scenario = load_scenario("paper", crowded(16, **{"planners.lane_split": "rows"}))
    starts = start_positions(scenario)
    routes = row_routes(scenario, np.array([5.5, 11.0, 16.5, 22.0]), starts)
    assert all(len(r) == 2 and r[1, 1] - r[0, 1] == pytest.approx(19 / 4) for r in routes)
    firsts = np.array([r[0] for r in routes])
    cost = (np.linalg.norm(firsts[None] - starts[:, None], axis=2) + 19 / 4) ** 2  # [AUV, piece]
    assert np.trace(cost) == pytest.approx(cost[np.arange(16), assignment(cost)].sum())


def test_assignment_finds_the_least_summed_cost():
    rng = np.random.default_rng(3)
    for _ in range(200):
        rows = int(rng.integers(1, 6))
        cols = int(rng.integers(rows, 7))
        cost = rng.random((rows, cols)) * 10
        chosen = assignment(cost)
        best = min(sum(cost[i, p[i]] for i in range(rows)) for p in itertools.permutations(range(cols), rows))
        assert len(set(chosen)) == rows and cost[np.arange(rows), chosen].sum() == pytest.approx(best)


def test_a_crowded_rows_lawnmower_episode_finishes():
    """16 AUVs in 25 m (docs/generalisation.md's crowded cell, seed 0) on the rows plan: every
    cell decided, every target found, well before k_max."""
    env = make_env(load_scenario("paper", crowded(16, **{"episode.k_max": 300, "targets.count": 3, "planners.lane_split": "rows"})))
    row = play(env, make_policy("lawnmower", np.random.default_rng(0)), 0)
    assert row["hit_k_max"] == 0 and row["accuracy"] == 1.0, row


def test_the_route_observation_shows_the_rows_plan():
    scenario = load_scenario("paper", crowded(16, **{"planners.lane_split": "rows", "observation.route": True}))
    env = make_env(scenario)
    env.reset()
    mower = make_policy("lawnmower", np.random.default_rng(0))
    mower.reset(env.task)
    assert all(np.array_equal(a, b) for a, b in zip(env.task.survey.routes, mower.guide.routes))
    assert all(len(r) == 2 for r in env.task.survey.routes)  # one piece each, not a re-spaced lane


def test_lane_split_is_compared_where_the_lane_plan_ran():
    assert "lane_split" in ROUTE_PLANNER_FIELDS and "lane_split" in OWN_FIELDS["lawnmower"]
    old, new = load_scenario("paper").to_dict(), load_scenario("paper", {"planners.lane_split": "rows"}).to_dict()
    assert same_setup(old, new, {"greedy"}) and not same_setup(old, new, {"greedy", "lawnmower"})
    recorded = load_scenario("paper").to_dict()
    del recorded["planners"]["lane_split"]  # a folder written before the field: today's plan
    assert same_setup(recorded, old, {"lawnmower"}) and not same_setup(recorded, new, {"lawnmower"})
