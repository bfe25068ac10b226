"""The survey route on the egocentric view (observation.route): drawn where the plan lies, fading
along it, gone once the lanes are flown, and flown in step with the lawnmower's own guide."""
import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from acsla import paths
from acsla.autopilot import LineOfSight
from acsla.cli import main
from acsla.learning.networks import ShapeError
from acsla.observation import EGO_CHANNELS, ObservationBuilder, RouteView
from acsla.policies import make_policy
from acsla.scenario import load_scenario
from acsla.searchers import make_searcher, own_overrides, scenario_for
from acsla.task import CooperativeSearch, make_env


def builder(route=RouteView(length=12.0, width=1.0, fade=0.7)):
    return ObservationBuilder((25, 25), (1.0, 1.0), 8.0, 1.0, 1.0, ego_cells=25, ego_resolution=2.0, route=route)


def test_a_route_straight_ahead_lies_on_the_centre_column_and_fades_along_it():
    b = builder()
    xy, heading = np.array([[10.0, 10.0]]), np.array([0.0])  # heading east: ahead is +x
    vertices = np.array([[[12.0, 10.0], [24.0, 10.0]]])  # from the aim 2 m ahead, 12 m on
    P = np.full((1, 625), 0.5)
    ego = b.build(P, np.c_[xy, [0.0]], heading, np.eye(1, dtype=bool), route=(vertices, np.ones((1, 2), dtype=bool)))["ego"]
    assert ego.shape == (1, len(EGO_CHANNELS) + 1, 25, 25)
    route = ego[0, -1].astype(float)
    ahead = b.ego_centres  # row r sits ahead[r] m ahead; column 12 on the AUV's line
    on_line = (ahead >= 2.0) & (ahead <= 14.0)
    s = ahead[on_line] - 2.0
    np.testing.assert_allclose(route[on_line, 12], 1 - 0.7 * s / 12.0, rtol=1e-6)
    # One view cell (2 m) to the side: exp(-2^2 / 2) of the value on the line.
    np.testing.assert_allclose(route[on_line, 11], (1 - 0.7 * s / 12.0) * np.exp(-2.0), rtol=1e-6)
    np.testing.assert_allclose(route[on_line, 13], route[on_line, 11], rtol=1e-6)
    behind = ahead < -2.0
    assert route[behind].max() < 1e-3  # nothing behind the AUV: the route lies ahead only


def test_a_route_to_the_left_shows_on_the_left_and_turns_with_the_heading():
    b = builder()
    P = np.full((2, 625), 0.5)
    xy = np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 0.0]])
    headings = np.array([0.0, np.pi / 2])  # east, north
    vertices = np.array([[[10.0, 14.0], [10.0, 20.0]]] * 2)  # north of the AUV
    ego = b.build(P, xy, headings, np.eye(2, dtype=bool), route=(vertices, np.ones((2, 2), dtype=bool)))["ego"][:, -1]
    east, north = np.unravel_index(ego[0].argmax(), ego[0].shape), np.unravel_index(ego[1].argmax(), ego[1].shape)
    assert east[1] < 12 and abs(east[0] - 12) <= 1  # heading east, north is to the left
    assert north[1] == 12 and north[0] < 12  # heading north, it is straight ahead


def test_an_ended_route_shows_nothing_and_the_channel_is_required():
    b = builder()
    P = np.full((1, 625), 0.5)
    vertices = np.array([[[12.0, 10.0], [24.0, 10.0]]])
    ego = b.build(P, np.array([[10.0, 10.0, 0.0]]), np.zeros(1), np.eye(1, dtype=bool), route=(vertices, np.zeros((1, 2), dtype=bool)))["ego"]
    assert not ego[0, -1].any()
    with pytest.raises(ValueError, match="observation.route"):
        b.build(P, np.array([[10.0, 10.0, 0.0]]), np.zeros(1), np.eye(1, dtype=bool))
    assert builder(None).ego_shape == (len(EGO_CHANNELS), 25, 25)


def test_ahead_follows_the_route_for_its_length_and_stops_at_its_end():
    route = np.array([[5.0, 5.0], [5.0, 15.0], [10.0, 15.0]])
    guide = LineOfSight([route], lookahead=2.0, acceptance_radius=1.0)
    aims = guide.aim_points(np.array([[5.0, 5.5]]))  # the first waypoint reached: on the first leg
    np.testing.assert_allclose(aims, [[5.0, 7.5]])
    vertices, real = guide.ahead(aims, 9.0)  # 7.5 m to the corner, then 1.5 m east
    np.testing.assert_allclose(vertices[0][real[0]], [[5.0, 7.5], [5.0, 15.0], [6.5, 15.0]])
    vertices, real = guide.ahead(aims, 100.0)  # the rest of the route, not into a second lap
    np.testing.assert_allclose(vertices[0][real[0]], [[5.0, 7.5], [5.0, 15.0], [10.0, 15.0]])


def test_the_route_channel_flies_in_step_with_the_lawnmower_and_ends_with_its_lanes():
    env = make_env("paper", seed=3, **{"observation.route": True, "fusion.mode": "exact_once"})
    ts = env.reset()
    task = env.task
    assert ts.observation["ego"].shape[1] == len(EGO_CHANNELS) + 1
    mower = make_policy("lawnmower", np.random.default_rng(0))
    mower.reset(task)
    shown_done = []
    while not ts.last():
        action = mower.act(task.view(ts.observation))
        np.testing.assert_array_equal(mower.guide.index, task.survey.index)
        np.testing.assert_array_equal(mower.guide.laps, task.survey.laps)
        ts = env.step(action)
        done = task.survey.laps > 0
        if done.any():
            shown_done.append(ts.observation["ego"][done, -1].max())
        if not done.all():
            assert ts.observation["ego"][~done, -1].max(axis=(1, 2)).min() > 0.5  # a flying lane is always in view
    assert shown_done and max(shown_done) == 0.0  # once flown (re-acquiring), no route


def test_the_lawnmower_flies_the_same_with_the_route_shown():
    def run(route: bool):
        env = make_env("paper", seed=5, **{"observation.route": route, "fusion.mode": "exact_once"})
        ts, mower, turns = env.reset(), make_policy("lawnmower", np.random.default_rng(0)), []
        mower.reset(env.task)
        while not ts.last():
            turns.append(mower.act(env.task.view(ts.observation)))
            ts = env.step(turns[-1])
        return np.array(turns)
    np.testing.assert_array_equal(run(True), run(False))



def route_checkpoint(tmp_path: Path) -> Path:
    """The shipped DDPG's checkpoint with an actor for the five-channel view (random weights,
    seeded), its config saying it trained with observation.route."""
    from acsla.config import build
    from acsla.learning.checkpoint import load_checkpoint, save_checkpoint
    from acsla.learning.config import NetSettings
    from acsla.learning.ddpg import make_actor_critic
    from acsla.learning.networks import InputShapes

    state = load_checkpoint(paths.ROOT / "docs" / "models" / "acsla_ddpg_teacher.pt")
    state["ego_shape"] = [len(EGO_CHANNELS) + 1, *state["ego_shape"][1:]]
    state["config"]["env"]["overrides"] = {**state["config"]["env"]["overrides"], "observation.route": True, "route_length": 10.0}
    torch.manual_seed(0)
    actor, _ = make_actor_critic(InputShapes.from_dict(state), build(NetSettings, state["config"]["net"], "net"))
    state["actor"] = actor.state_dict()
    path = tmp_path / "route.pt"
    save_checkpoint(path, {k: v for k, v in state.items() if k not in ("format", "version")})
    return path


def test_a_route_policy_flies_with_its_own_route_beside_the_baselines(tmp_path, capsys):
    route = route_checkpoint(tmp_path)
    assert own_overrides(str(route)) == {"observation.route": True, "observation.route_length": 10.0, "observation.route_width": 1.0, "observation.route_fade": 0.7, "observation.route_switch": "reach", "observation.route_endgame": "none"}
    assert own_overrides(str(paths.ROOT / "docs" / "models" / "acsla_ddpg_teacher.pt"))["observation.route"] is False
    assert own_overrides("greedy") == {}
    out = tmp_path / "ev"
    common = ["--targets", "2", "--episodes", "1", "--seed", "0", "--set", "fusion.mode=exact_once", "--set", "episode.k_max=15", "--out", str(out), "--no-progress", "--workers", "1"]
    assert main(["evaluate", "--policy", str(route), "greedy", *common]) == 0
    # an older policy (four channels) joins the same folder, even when asked for the route: the
    # route is each trained policy's own, not the folder's
    teacher = str(paths.ROOT / "docs" / "models" / "acsla_ddpg_teacher.pt")
    assert main(["evaluate", "--policy", teacher, "greedy", *common, "--set", "observation.route=true"]) == 0
    capsys.readouterr()
    with (out / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["policy"] for r in rows) == sorted([str(route), "greedy", teacher])
    task = CooperativeSearch(scenario_for(str(route), load_scenario("paper")))
    assert task.observer.ego_shape[0] == len(EGO_CHANNELS) + 1 and task.scenario.observation.route_length == 10.0
    # without its route the five-channel policy cannot fly: a one-line error names the channels
    policy = make_searcher(str(route), np.random.default_rng(0))
    with pytest.raises(ShapeError, match="5-channel egocentric view, the scenario gives 4"):
        policy.reset(CooperativeSearch(load_scenario("paper")))


def test_a_folder_with_a_route_policy_keeps_the_lane_plans_fields_compared(tmp_path):
    """planners.lane_quality shapes a route policy's input as well as the lawnmower's lanes: a
    folder with a route policy's rows refuses to resume after it changed, lawnmower rows or not;
    one with a policy that does not see its lanes resumes."""
    from acsla.evaluate import same_setup

    route = route_checkpoint(tmp_path)
    old = load_scenario("paper").to_dict()
    new = load_scenario("paper", {"planners.lane_quality": 0.5}).to_dict()
    assert same_setup(old, new, {"greedy", str(paths.ROOT / "docs" / "models" / "acsla_ddpg_teacher.pt")})
    assert not same_setup(old, new, {"greedy", str(route)})
    assert not same_setup(old, new, {"greedy", str(tmp_path / "gone.pt")})  # unknown: it might have seen them
    assert same_setup(old, load_scenario("paper", {"planners.lawnmower_switch": "pass"}).to_dict(), {"greedy", str(route)})  # its route_switch is its own


def test_pass_switching_moves_on_from_a_waypoint_cut_to_the_side():
    route = np.array([[5.0, 5.0], [5.0, 15.0], [10.0, 15.0]])
    for passing, expected in ((False, 1), (True, 2)):
        guide = LineOfSight([route], lookahead=2.0, acceptance_radius=1.0, passing=passing)
        guide.aim_points(np.array([[5.0, 5.5]]))  # the first waypoint reached: on the first leg
        guide.aim_points(np.array([[7.5, 14.5]]))  # 2.5 m to the side, 0.5 m short along the leg
        assert guide.index[0] == expected
    # the first waypoint (no leg yet) must be reached in either rule
    guide = LineOfSight([route], lookahead=2.0, acceptance_radius=1.0, passing=True)
    guide.aim_points(np.array([[8.0, 5.0]]))
    assert guide.index[0] == 0


def test_the_pass_rule_keeps_the_route_in_step_with_a_pass_lawnmower():
    settings = {"observation.route": True, "fusion.mode": "exact_once", "observation.route_switch": "pass", "planners.lawnmower_switch": "pass"}
    env = make_env("paper", seed=3, **settings)
    ts = env.reset()
    mower = make_policy("lawnmower", np.random.default_rng(0))
    mower.reset(env.task)
    assert env.task.survey.passing and mower.guide.passing
    while not ts.last():
        action = mower.act(env.task.view(ts.observation))
        np.testing.assert_array_equal(mower.guide.index, env.task.survey.index)
        ts = env.step(action)


def test_the_endgame_route_leads_to_the_lawnmowers_re_acquisition_goal():
    """observation.route_endgame reacquire: once an AUV's lanes are flown its route is the line
    from it to the cell the lawnmower's re-acquisition flies to (the same goal, step for step), and
    the channel shows it; the lawnmower flies the same episode with either endgame."""
    from acsla.lanes import reacquisition_goals

    def run(endgame: str) -> list:
        env = make_env("paper", seed=3, **{"observation.route": True, "observation.route_endgame": endgame, "fusion.mode": "exact_once", "team.num_auvs": 8})
        ts = env.reset()
        task = env.task
        mower = make_policy("lawnmower", np.random.default_rng(0))
        mower.reset(task)
        actions, shown = [], []
        while not ts.last():
            view = task.view(ts.observation)
            action = mower.act(view)
            done = np.flatnonzero(task.survey.laps > 0)
            if done.size:
                vertices, real = task._route_ahead(view.positions, view.headings)
                if endgame == "reacquire":
                    goals = reacquisition_goals(task.scenario, task.world.sonar.cell_xy, view.P, view.positions, view.headings, view.active, done)
                    assert real[done, :2].all() and not real[done, 2:].any()
                    np.testing.assert_array_equal(vertices[done, 0], view.positions[done, :2])
                    np.testing.assert_array_equal(vertices[done, 1], goals[done])
                shown.append(ts.observation["ego"][done, -1].max())
            actions.append(action)
            ts = env.step(action)
        return actions, shown

    none_actions, none_shown = run("none")
    endgame_actions, endgame_shown = run("reacquire")
    assert all(np.array_equal(a, b) for a, b in zip(none_actions, endgame_actions)) and len(none_actions) == len(endgame_actions)
    assert none_shown and max(none_shown) == 0.0 and max(endgame_shown) > 0.5


def test_a_bad_route_endgame_is_refused_in_one_line():
    from acsla.config import ConfigError

    with pytest.raises(ConfigError, match=r"observation.route_endgame: must be one of none, reacquire, got 'goal'"):
        load_scenario("paper", {"observation.route_endgame": "goal"})
