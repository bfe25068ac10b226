"""The dm-control task: dm_env conformance, episodes of every baseline, faults, determinism."""
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from acsla.belief import scan_increments
from acsla.grid import cell_index
from acsla.policies import BASELINES, make_policy
from acsla.lanes import lane_positions, swath_half_width
from acsla.scenario import load_scenario
from acsla.task import CooperativeSearch, make_env

SMALL = {"episode.k_max": 60}


class ConformanceTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_env("paper", seed=0, **{"episode.k_max": 25})


def run(policy_name: str, seed: int = 0, env=None, **overrides):
    env = env or make_env("paper", seed=seed, **overrides)
    env.task.reseed(seed)
    policy = make_policy(policy_name, np.random.default_rng(seed))
    step = env.reset()
    policy.reset(env.task)
    rewards, actions, headings, end_terms = [], [], [env.task.world.physics.auv_headings()], []
    while not step.last():
        action = policy.act(env.task.view(step.observation))
        actions.append(action)
        step = env.step(action)
        rewards.append(step.reward)
        headings.append(env.task.world.physics.auv_headings())
        end_terms.append([env.task.reward_terms[k].copy() for k in ("all_found", "missed", "time")])
    env.turns = np.abs((np.diff(np.array(headings), axis=0) + np.pi) % (2 * np.pi) - np.pi)
    env.end_terms = np.array(end_terms)
    return env, step, np.array(rewards), np.array(actions)


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_completes_an_episode_within_theta_max(name):
    env, last, rewards, actions = run(name, **SMALL)
    task = env.task
    assert last.last() and task.step == 60 and last.discount == 1.0  # truncated at k_max: discount stays 1
    assert env.turns.max() <= task.scenario.team.max_turn + 1e-9  # the turns the hulls really made
    assert rewards.shape == (60, 4) and np.isfinite(rewards).all()
    summary = task.episode_summary()
    assert summary["hit_k_max"] == 1.0 and summary["search_time"] == 60
    assert summary["final_entropy"] < 0.8 * 625 * np.log(2)  # the search did reduce uncertainty


def test_episode_terminates_when_the_team_map_is_decided():
    """With exact-once sharing the greedy team decides every cell well before k_max: terminal, discount 0."""
    env, last, rewards, _ = run("greedy", **{"fusion.mode": "exact_once", "episode.k_max": 400})
    task = env.task
    assert task.done and last.discount == 0.0 and task.step < 400
    summary = task.episode_summary()
    assert summary["hit_k_max"] == 0.0 and summary["accuracy"] == 1.0 and summary["exact"] == 1.0
    # the end-of-episode terms were paid on the last step only
    assert task.reward_terms["all_found"].min() > 0 and task.reward_terms["time"].min() > 0
    assert np.abs(env.end_terms[:-1]).max() == 0.0


def test_baselines_keep_their_distance():
    """Close encounters are rare: separation steering keeps R_a almost always. Greedy's count
    swings with its discrete choices (0-23 pair-steps per 120-step episode in either physics
    setting), so the bound is on a mean over seeds, at most one AUV pair in R_a every 8 steps."""
    for name in ("lawnmower", "coverage", "greedy"):
        counts = [run(name, seed=seed, **{"episode.k_max": 120})[0].task.metrics.collisions for seed in range(3)]
        assert np.mean(counts) <= 15, (name, counts)


def test_lawnmower_puts_every_cell_inside_some_footprint():
    scenario = load_scenario("paper")
    task = CooperativeSearch(scenario)
    lanes = lane_positions(scenario, task.world.seabed, scenario.team.depth + 0.14)
    assert np.diff(lanes).min() > 0 and lanes.min() >= scenario.team.boundary_margin
    seen = np.zeros(scenario.region.num_cells, dtype=bool)
    env2 = make_env("paper", seed=0, **{"episode.k_max": 300})
    policy = make_policy("lawnmower", np.random.default_rng(0))
    step = env2.reset()
    policy.reset(env2.task)
    while not step.last():
        step = env2.step(policy.act(env2.task.view(step.observation)))
        seen[env2.task.last_scan.cell] = True
    assert seen.all()


def test_a_three_auv_lawnmower_keeps_in_contact_and_finishes():
    """With 3 AUVs the swath-spaced lanes lie 10.3 m apart, beyond R_c = 8 m: flown one per AUV
    the team never shared a map, its team map never converged and every episode ran to k_max.
    The lanes are re-spaced to lane_overlap x R_c and flown abreast in passes."""
    overrides = {"team.num_auvs": 3, "fusion.mode": "exact_once", "episode.k_max": 400}
    scenario = load_scenario("paper", **overrides)
    lawnmower = make_policy("lawnmower", np.random.default_rng(0))
    lawnmower.reset(CooperativeSearch(scenario))
    assert np.diff(lawnmower.lanes).max() <= scenario.planners.lane_overlap * scenario.team.communication_radius + 1e-9
    env, step, *_ = run("lawnmower", **overrides)
    assert not env.task.truncated and env.task.episode_summary()["accuracy"] == 1.0


def test_lanes_respaced_for_contact_keep_the_swath_overlap():
    """Re-spacing the lanes for R_c must not widen a gap beyond what the swaths on both sides
    cover (a narrow 40-degree cone puts the lanes 4.6 m apart in the shallow west)."""
    scenario = load_scenario("paper", **{"team.num_auvs": 3, "sonar.cone_half_angle_deg": 40.0})
    task = CooperativeSearch(scenario)
    lawnmower = make_policy("lawnmower", np.random.default_rng(0))
    lawnmower.reset(task)
    ys = np.linspace(0, 25, 101)
    sonar_depth = float(-task.world.physics.sonar_origins()[:, 2].mean())

    def half(x):
        return swath_half_width(scenario, task.world.seabed.depth_at(np.full_like(ys, x), ys) - sonar_depth).min()

    lanes = lawnmower.lanes
    gaps = np.diff(lanes)
    assert gaps.max() <= scenario.planners.lane_overlap * scenario.team.communication_radius + 1e-9
    allowed = [scenario.planners.lane_overlap * (half(a) + half(min(a + half(a), 25.0))) for a in lanes[:-1]]
    assert (gaps <= np.array(allowed) + 1e-9).all()


def test_seed_names_the_same_episode_everywhere():
    """make_env(seed=s), evaluation's episode s and a reused env reseeded to s agree; nothing of a
    previous episode (a drop-out, link losses) leaks into the next."""
    from acsla.evaluate import Job, run_episode

    overrides = {"episode.k_max": 30}
    data = load_scenario("paper", **overrides).to_dict()
    reference = run_episode(Job(data, "greedy", 3, 4, seed=11))["row"]
    fresh = make_env("paper", seed=11, **overrides)
    fresh.reset()
    env, *_ = run("greedy", seed=11, **overrides)
    assert np.array_equal(fresh.task.world.target_cells, env.task.world.target_cells)
    first = env.task.episode_summary()
    np.testing.assert_equal(first, {k: reference[k] for k in first})

    faults = {**overrides, "fusion.link_loss": 0.5, "fusion.dropouts": [{"auv": 2, "step": 3}]}
    alone, *_ = run("greedy", seed=11, **faults)
    reused = make_env("paper", seed=0, **faults)
    run("greedy", seed=12, env=reused)
    assert not reused.task.world.active[2]
    again, *_ = run("greedy", seed=11, env=reused)
    np.testing.assert_equal(again.task.episode_summary(), alone.task.episode_summary())
    assert np.array_equal(again.task.belief.L, alone.task.belief.L)


def test_same_seed_same_episode():
    a = run("random", seed=3, **SMALL)
    b = run("random", seed=3, **SMALL)
    c = run("random", seed=4, **SMALL)
    assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])
    assert np.array_equal(a[0].task.belief.L, b[0].task.belief.L)
    assert not np.array_equal(a[0].task.world.target_cells, c[0].task.world.target_cells)


@pytest.mark.parametrize("mode", ["consensus", "exact_once"])
def test_link_loss_and_dropout_missions_complete(mode):
    overrides = {"fusion.mode": mode, "fusion.link_loss": 0.3, "fusion.dropouts": [{"auv": 1, "step": 20}], "episode.k_max": 150}
    env, last, rewards, _ = run("greedy", **overrides)
    task = env.task
    assert last.last()
    assert not task.world.active[1] and task.world.active[[0, 2, 3]].all()
    # the failed AUV stopped: it holds its position from the failure on, and earns nothing
    assert np.abs(rewards[25:, 1]).max() == 0.0
    assert np.abs(task.world.physics.auv_body_velocities()[1, 0]) < 0.05
    summary = task.episode_summary()
    assert summary["recall"] >= 2 / 3  # the others carried on and found targets


@pytest.mark.parametrize("policy", ["greedy", "lookahead"])
def test_a_team_whose_every_auv_failed_runs_on_to_k_max(policy):
    """With every sonar failed a scan casts no ray: the seabed tracer gets no segment (it raised
    ValueError from min() over an empty array) and the episode runs on, truncated at k_max."""
    drops = [{"auv": 0, "step": 2}, {"auv": 1, "step": 4}]
    env, last, rewards, _ = run(policy, **{"team.num_auvs": 2, "fusion.dropouts": drops, "episode.k_max": 12})
    assert last.last() and env.task.step == 12 and not env.task.world.active.any()
    assert np.abs(rewards[5:]).max() == 0.0


def test_failed_auv_is_not_heard():
    env, *_ = run("greedy", **{"fusion.dropouts": [{"auv": 0, "step": 0}], "episode.k_max": 5})
    heard = env.task.heard
    assert not heard[0, 1:].any() and not heard[1:, 0].any() and heard[0, 0]


def test_observation_layout():
    env = make_env("paper", seed=0)
    step = env.reset()
    obs = step.observation
    assert obs["belief"].shape == (4, 25, 25) and np.allclose(obs["belief"], 0.5)
    assert obs["cooperation"].shape == (4, 16, 16)
    xy = env.task.world.physics.auv_positions()[:, :2]
    peak = obs["position"][0].argmax()
    assert peak == cell_index(env.task.scenario.region, xy[:1])[0]
    heading = env.task.world.physics.auv_headings()
    assert np.allclose(obs["heading"], np.column_stack([np.sin(heading), np.cos(heading)]), atol=1e-6)


def test_bad_action_is_rejected():
    env = make_env("paper", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="action must be 4 finite heading changes"):
        env.step(np.zeros(3))


def test_reward_terms_match_the_state_they_describe():
    """Recompute this step's per-AUV terms from the hulls' positions and the maps, by hand."""
    # AUV 0 starts 2.05 m ahead of AUV 1, both heading east, and turns back towards it
    env = make_env("paper", seed=0, **{"team.start.positions": [[7.05, 5.0], [5.0, 5.0], [5.0, 8.0], [8.0, 8.0]], "team.start.heading_deg": 0.0})
    env.reset()
    task = env.task
    sc = task.scenario
    for _ in range(3):
        P_prev = task.belief.P.copy()
        step = env.step(np.array([0.5, 0.0, 0.0, 0.0]))
    xy = task.world.physics.auv_positions()[:, :2]
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    others = ~np.eye(4, dtype=bool)
    dispersion = 1 - ((d <= sc.team.communication_radius) & others).sum(1) / 3
    collision = -np.where((d < sc.team.avoidance_radius) & others, 1 / np.where(others, d, 1) ** 2, 0).sum(1)
    declare = ((task.belief.P >= sc.belief.p_plus) & (P_prev < sc.belief.p_plus)).sum(1)
    terms = task.reward_terms
    assert np.allclose(terms["dispersion"], sc.reward.beta4 * dispersion)
    assert np.allclose(terms["collision"], sc.reward.beta5 * collision) and collision.min() < 0  # they started close
    assert np.allclose(terms["declare"], sc.reward.beta1 * declare)
    assert np.allclose(step.reward, sum(terms.values()))


@pytest.mark.parametrize("mode", ["consensus", "exact_once"])
def test_own_credit_pays_only_for_an_auvs_own_scan(mode):
    """r_s with credit=own: the relative drop of η that each AUV's own increments made, whatever
    the teammates shared; with credit=team (SPEC §6) the drop of the fused map."""
    runs = {}
    for credit in ("team", "own"):
        env = make_env("paper", seed=3, **{"reward.credit": credit, "fusion.mode": mode})
        env.reset()
        task, sc = env.task, env.task.scenario
        rs = []
        for _ in range(12):
            L_prev = task.belief.L.copy()
            env.step(np.zeros(4))
            q, _ = scan_increments(task.last_scan, 4, sc.region.num_cells)
            after = task.belief.L if credit == "team" else np.clip(L_prev + q, -sc.belief.l_max, sc.belief.l_max)
            eta_prev, eta = (np.exp(-sc.reward.beta_eta * np.abs(x)).mean(axis=1) for x in (L_prev, after))
            assert np.allclose(task.reward_terms["uncertainty"], sc.reward.beta7 * (eta_prev - eta) / eta_prev)
            rs.append(task.reward_terms["uncertainty"].copy())
        runs[credit] = np.array(rs)
    # the same episode (rewards do not steer it); teammates' shared looks count only for "team"
    assert (runs["team"] >= runs["own"] - 1e-12).mean() > 0.9 and (runs["team"] > runs["own"] + 1e-6).any()


@pytest.mark.parametrize("terrain", ["seamount", "trench"])
def test_lawnmower_reacquires_what_its_lanes_missed_on_steep_terrain_and_after_a_dropout(terrain):
    """Steep flanks hide cells from the lanes, and a lost AUV leaves its lanes unflown: flying
    the lanes again never decides them (k_max), the re-acquisition phase does."""
    faults = {"fusion.mode": "exact_once", "fusion.link_loss": 0.2, "fusion.dropouts": [{"auv": 3, "step": 60}], "episode.k_max": 400}
    env, *_ = run("lawnmower", env=make_env(terrain, seed=0, **faults))
    summary = env.task.episode_summary()
    assert env.task.done and summary["search_time"] < 400 and summary["accuracy"] == 1.0, summary
    env, *_ = run("lawnmower", env=make_env(terrain, seed=0, **faults, **{"planners.lawnmower_reacquire": False}))
    assert not env.task.done and env.task.episode_summary()["hit_k_max"] == 1.0


ROCK = {"obstacles": [{"x": 10.5, "y": 10.5, "radius": 1.6, "height": 1.0}]}


def test_cells_under_a_charted_rock_start_decided_empty_and_the_search_ends():
    """belief.rock_cells: no target lies under a rock and no sonar sees under one, so the map
    starts those cells decided empty (the default) or, with "prior", at P_{g,0} like any cell."""
    from acsla.belief import probability
    from acsla.grid import cells_clear_of

    env, _, _, _ = run("greedy", env=make_env("small", seed=0, **ROCK))
    task = env.task
    sc = task.scenario
    covered = np.setdiff1d(np.arange(sc.region.num_cells), cells_clear_of(sc.region, sc.obstacles))
    assert covered.size == 9  # the 3 x 3 cell centres within 1.6 m of (10.5, 10.5)
    assert task.done and task.episode_summary()["accuracy"] == 1.0 and task.step < sc.episode.k_max
    task.initialize_episode(env.physics)
    P = task.belief.P
    assert np.allclose(P[:, covered], probability(sc.belief.l_max)) and P[:, covered].max() < sc.belief.p_minus
    open_cells = np.setdiff1d(np.arange(sc.region.num_cells), covered)
    assert np.all(P[:, open_cells] == sc.belief.prior)
    uniform = make_env("small", seed=0, **ROCK, **{"belief.rock_cells": "prior"}).task
    assert np.all(uniform.belief.P == sc.belief.prior)
    with pytest.raises(Exception, match=r"belief\.rock_cells.*must be one of empty, prior"):
        load_scenario("small", {**ROCK, "belief.rock_cells": "unknown"})
