"""SPEC §6 reward terms, §8 metrics and §5 observations, each on a hand-built case."""
import math

import numpy as np
import pytest

from acsla import reward as R
from acsla.metrics import EpisodeMetrics, all_decided, set_scores, team_entropy, team_map
from acsla.observation import ObservationBuilder
from acsla.scenario import Reward

P_PLUS = 0.99


# --- reward terms ----------------------------------------------------------------------------------
def test_new_declarations_count_crossings_from_below_only():
    P_prev = np.array(
        [
            [0.50, 0.995, 0.995, 0.98, 0.989, P_PLUS],
            [0.20, 0.30, 0.40, 0.50, 0.60, 0.70],
        ]
    )
    P = np.array(
        [
            # up across, stays above, falls below, up to exactly P+, stays below, from exactly P+ up
            [0.999, 0.999, 0.50, P_PLUS, 0.985, 0.999],
            [0.995, 0.999, 0.999, 0.10, 0.60, 0.991],
        ]
    )
    np.testing.assert_array_equal(R.new_declarations(P_prev, P, P_PLUS), [2.0, 4.0])


def test_end_of_search_all_found_or_missed_per_auv():
    targets = np.array([1, 3])
    P = np.array(
        [
            [0.5, 0.999, 0.5, 0.995, 0.999],  # both targets (and a false one at 4)
            [0.5, 0.999, 0.5, 0.900, 0.010],  # one of two
            [0.5, 0.100, 0.5, 0.200, 0.500],  # none
        ]
    )
    found, missed = R.end_of_search(P, targets, P_PLUS)
    np.testing.assert_array_equal(found, [2.0, 0.0, 0.0])
    np.testing.assert_array_equal(missed, [0.0, -1.0, -2.0])


def test_pair_distances_are_horizontal_with_inf_diagonal():
    d = R.pair_distances(np.array([[0.0, 0.0, -2.0], [3.0, 4.0, -9.0]]))
    assert d[0, 1] == d[1, 0] == 5.0
    assert np.isinf(d.diagonal()).all()


def test_dispersion_hand_placed():
    # R_c = 8; 0-1 5 m, 0-2 exactly 8 m (counts), 1-2 9.43 m, 3 far from everyone
    positions = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 8.0], [20.0, 20.0]])
    d = R.pair_distances(positions)
    active = np.ones(4, dtype=bool)
    np.testing.assert_allclose(R.dispersion(d, 8.0, active), [1 - 2 / 3, 1 - 1 / 3, 1 - 1 / 3, 1.0], rtol=1e-12)
    # AUV 2 failed: the share is over the two other working AUVs
    active[2] = False
    np.testing.assert_allclose(R.dispersion(d, 8.0, active)[[0, 1, 3]], [1 - 1 / 2, 1 - 1 / 2, 1.0], rtol=1e-12)
    # one AUV: nothing to be near
    np.testing.assert_array_equal(R.dispersion(R.pair_distances(np.zeros((1, 2))), 8.0, np.ones(1, dtype=bool)), [1.0])


def test_collision_inverse_square_within_avoidance_radius():
    # 0 has neighbours at 1.0 and 1.5 m; 3 sits exactly at R_a = 2 from 0 (not closer, so no term)
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [-1.5, 0.0], [0.0, 2.0]])
    c = R.collision(R.pair_distances(positions), 2.0, floor=0.5)
    np.testing.assert_allclose(c, [-(1.0 + 1 / 2.25), -1.0, -1 / 2.25, 0.0], rtol=1e-12)
    # closer than the floor counts as the floor: a pair 0.1 m apart costs 1 / 0.5² each, not 100
    np.testing.assert_allclose(R.collision(R.pair_distances(np.array([[0.0, 0.0], [0.1, 0.0]])), 2.0, floor=0.5), [-4.0, -4.0], rtol=1e-12)


def test_time_bonus_segments():
    cfg = Reward()  # k1 = 200, k2 = 400, gamma1 = 0.5, gamma2 = 0.25
    assert (cfg.k1, cfg.k2, cfg.gamma1, cfg.gamma2) == (200, 400, 0.5, 0.25)
    k_max = 1000
    assert R.time_bonus(100, k_max, cfg) == pytest.approx(900 + 0.5 * 100 + 0.25 * 300)
    assert R.time_bonus(300, k_max, cfg) == pytest.approx(700 + 0.25 * 100)
    assert R.time_bonus(500, k_max, cfg) == pytest.approx(500)
    assert R.time_bonus(k_max, k_max, cfg) == 0
    custom = Reward(gamma1=2.0, gamma2=1.0, k1=10, k2=20)
    assert R.time_bonus(5, 30, custom) == pytest.approx(25 + 2 * 5 + 1 * 15)


def test_uncertainty_and_its_reduction():
    blank = np.zeros((2, 5))
    np.testing.assert_array_equal(R.uncertainty(blank, 0.5), [1.0, 1.0])
    L = np.array([[0.0, 2.0], [4.0, -4.0]])
    np.testing.assert_allclose(R.uncertainty(L, 0.5), [(1 + math.exp(-1)) / 2, math.exp(-2)], rtol=1e-12)
    etas = [float(R.uncertainty(np.full((1, 3), s), 0.5)[0]) for s in (0.0, 1.0, 2.0, 5.0, -5.0, 10.0)]
    assert etas[0] > etas[1] > etas[2] > etas[3] > etas[5] > 0 and etas[3] == etas[4]
    np.testing.assert_allclose(R.uncertainty_reduction(np.array([1.0, 0.5, 0.4]), np.array([0.8, 0.5, 0.5])), [0.2, 0.0, -0.25], rtol=1e-12)
    assert np.isfinite(R.uncertainty_reduction(np.array([0.0]), np.array([0.0]))).all()


def test_weigh_multiplies_by_the_betas():
    cfg = Reward(beta1=1.5, beta2=2.5, beta3=3.5, beta4=0.25, beta5=0.75, beta6=0.125, beta7=4.0)
    raw = {name: np.array([1.0, -2.0]) * (i + 1) for i, name in enumerate(R.TERMS)}
    out = R.weigh(raw, cfg)
    assert set(out) == set(R.TERMS)
    betas = dict(zip(R.TERMS, (1.5, 2.5, 3.5, 0.25, 0.75, 0.125, 4.0)))
    for name in R.TERMS:
        np.testing.assert_allclose(out[name], betas[name] * raw[name], rtol=1e-12)


def test_env_reward_is_the_sum_of_the_weighted_terms():
    from acsla.task import make_env

    env = make_env("paper", seed=0)
    env.reset()
    task = env.task
    for _ in range(4):
        ts = env.step(np.zeros(task.num_auvs))
        total = sum(task.reward_terms.values())
        assert set(task.reward_terms) == set(R.TERMS)
        np.testing.assert_allclose(task.get_reward(None), total, rtol=1e-12)
        np.testing.assert_allclose(ts.reward, total, rtol=1e-12)
        weighed = R.weigh(task.raw_terms, task.scenario.reward)
        for name in R.TERMS:
            np.testing.assert_allclose(task.reward_terms[name], weighed[name], rtol=1e-12)
    assert np.abs(total).sum() > 0  # the sonar has been informing the maps: not a vacuous check


# --- metrics --------------------------------------------------------------------------------------
def test_team_map_averages_only_active_auvs():
    P = np.array([[0.2, 0.9], [0.9, 0.1], [0.4, 0.5]])
    np.testing.assert_allclose(team_map(P, np.array([True, False, True])), [0.3, 0.7], rtol=1e-12)
    np.testing.assert_allclose(team_map(P, np.array([False, True, False])), [0.9, 0.1], rtol=1e-12)
    np.testing.assert_allclose(team_map(P, np.zeros(3, dtype=bool)), P.mean(axis=0), rtol=1e-12)


def test_team_entropy_and_all_decided():
    assert team_entropy(np.array([0.5, 0.5, 1.0, 0.0])) == pytest.approx(2 * math.log(2), rel=1e-12)
    assert team_entropy(np.array([0.9, 0.1])) == pytest.approx(-2 * (0.9 * math.log(0.9) + 0.1 * math.log(0.1)), rel=1e-12)
    assert all_decided(np.array([0.995, 0.005, 0.999]), 0.99, 0.01)
    assert not all_decided(np.array([0.995, 0.5]), 0.99, 0.01)
    assert not all_decided(np.array([0.99, 0.001]), 0.99, 0.01)  # strictly above P+


def test_set_scores():
    declared = np.zeros(10, dtype=bool)
    declared[[1, 2, 3]] = True
    s = set_scores(declared, np.array([2, 3, 4, 5]))
    assert s == {"accuracy": 2 / 5, "recall": 2 / 4, "false_declarations": 1.0, "exact": 0.0}
    assert set_scores(np.zeros(10, dtype=bool), np.array([], dtype=int)) == {"accuracy": 1.0, "recall": 1.0, "false_declarations": 0.0, "exact": 1.0}
    declared[:] = False
    declared[[4, 7]] = True
    assert set_scores(declared, np.array([7, 4])) == {"accuracy": 1.0, "recall": 1.0, "false_declarations": 0.0, "exact": 1.0}
    assert set_scores(declared, np.array([], dtype=int))["accuracy"] == 0.0
    assert set_scores(np.zeros(10, dtype=bool), np.array([1]))["accuracy"] == 0.0


def test_episode_metrics_record_and_summary():
    true_cells = np.array([0, 2])
    m = EpisodeMetrics(true_cells, p_plus=0.99, avoid_radius=2.0)
    close = R.pair_distances(np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.0], [10.0, 10.0]]))  # 0-1 1.5, 1-2 1.0, 0-2 1.80: 3 pairs
    apart = R.pair_distances(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 5.0], [10.0, 10.0]]))  # 0-1 exactly R_a: none
    maps = [
        np.array([0.995, 0.5, 0.5, 0.5]),  # one target declared
        np.array([0.995, 0.5, 0.999, 0.001]),  # both: step 2
        np.array([0.5, 0.5, 0.999, 0.001]),  # one undone: steps_to_all_targets stays 2
        np.array([0.995, 0.995, 0.999, 0.001]),  # a false declaration at cell 1
    ]
    for step, (P_bar, d) in enumerate(zip(maps, [close, apart, close, apart]), start=1):
        m.record(step, P_bar, d)
    assert m.collisions == 6
    assert m.steps_to_all_targets == 2
    assert m.entropy == pytest.approx([team_entropy(P) for P in maps])
    s = m.summary(4, truncated=True, P_bar=maps[-1])
    assert s["search_time"] == 4.0 and s["hit_k_max"] == 1.0 and s["collisions"] == 6.0
    assert s["steps_to_all_targets"] == 2.0
    assert s["final_entropy"] == pytest.approx(team_entropy(maps[-1]))
    assert s["accuracy"] == pytest.approx(2 / 3) and s["recall"] == 1.0 and s["false_declarations"] == 1.0 and s["exact"] == 0.0
    # never all found: NaN
    m2 = EpisodeMetrics(true_cells, 0.99, 2.0)
    m2.record(1, maps[0], apart)
    assert math.isnan(m2.summary(1, False, maps[0])["steps_to_all_targets"])
    assert m2.collisions == 0


# --- observations ---------------------------------------------------------------------------------
def builder(nx=6, ny=4, comm_radius=8.0):
    return ObservationBuilder((nx, ny), (1.0, 1.0), comm_radius, position_sigma=1.0, neighbour_sigma=1.0)


def test_belief_channel_layout():
    b = builder()
    P = np.arange(2 * 24, dtype=float).reshape(2, 24) / 48
    obs = b.build(P, np.array([[1.2, 1.3, -2.0], [4.5, 2.5, -2.0]]), np.zeros(2), np.ones(2, dtype=bool))
    assert obs["belief"].shape == (2, 4, 6) and obs["belief"].dtype == np.float32
    for ix, iy in [(0, 0), (5, 0), (0, 3), (4, 2), (5, 3)]:
        assert obs["belief"][1, iy, ix] == np.float32(P[1, iy * 6 + ix])


def test_position_bump_peaks_at_own_cell():
    b = builder()
    positions = np.array([[4.7, 1.2, -2.0], [0.4, 3.9, -2.0]])  # cells (ix 4, iy 1) and (0, 3)
    obs = b.build(np.full((2, 24), 0.5), positions, np.zeros(2), np.ones(2, dtype=bool))
    pos = obs["position"]
    assert pos.shape == (2, 4, 6)
    assert np.unravel_index(pos[0].argmax(), pos[0].shape) == (1, 4)
    assert np.unravel_index(pos[1].argmax(), pos[1].shape) == (3, 0)
    # centre of (4, 1) is (4.5, 1.5): a distance² of 0.04 + 0.09
    assert pos[0, 1, 4] == pytest.approx(math.exp(-0.13 / 2), rel=1e-6)


def test_cooperation_map():
    b = builder()  # R_c = 8 m, 1 m cells: 16 x 16, the AUV at the corner of pixels 7 and 8
    assert b.cooperation_shape == (16, 16)
    alone = b.build(np.full((1, 24), 0.5), np.array([[3.0, 2.0, -2.0]]), np.zeros(1), np.ones(1, dtype=bool))
    assert alone["cooperation"].shape == (1, 16, 16)
    assert (alone["cooperation"] == 0).all()

    positions = np.array([[3.0, 2.0, -2.0], [6.0, 2.0, -2.0]])  # 1 is 3 m east of 0
    obs = b.build(np.full((2, 24), 0.5), positions, np.zeros(2), np.ones(2, dtype=bool))
    coop = obs["cooperation"]
    # pixel centres sit at offsets -7.5 ... 7.5; +3 m east is midway between columns 10 (2.5 m)
    # and 11 (3.5 m); the row offset 0 is midway between rows 7 (-0.5) and 8 (+0.5)
    peak = np.argwhere(coop[0] == coop[0].max())
    assert sorted(map(tuple, peak)) == [(7, 10), (7, 11), (8, 10), (8, 11)]
    assert coop[0, 7, 10] == pytest.approx(math.exp(-0.5 / 2), rel=1e-6)
    # from 1, its neighbour is 3 m west: columns 4 (-3.5) and 5 (-2.5)
    peak = np.argwhere(coop[1] == coop[1].max())
    assert sorted(map(tuple, peak)) == [(7, 4), (7, 5), (8, 4), (8, 5)]
    # a neighbour 3.5 m east, 2.5 m north peaks at exactly one pixel: column 11, row 10
    obs = b.build(np.full((2, 24), 0.5), np.array([[3.0, 2.0, -2.0], [6.5, 4.5, -2.0]]), np.zeros(2), np.ones(2, dtype=bool))
    assert np.unravel_index(obs["cooperation"][0].argmax(), (16, 16)) == (10, 11)
    assert obs["cooperation"][0, 10, 11] == pytest.approx(1.0)
    # an inactive neighbour is not shown
    obs = b.build(np.full((2, 24), 0.5), positions, np.zeros(2), np.array([True, False]))
    assert (obs["cooperation"][0] == 0).all()
    assert obs["cooperation"][1].max() > 0.5  # 1 (failed) is not seen; 0 is still there for it
    # two neighbours add up
    three = np.array([[3.0, 2.0, -2.0], [6.0, 2.0, -2.0], [3.0, 5.0, -2.0]])  # 2 is 3 m north of 0
    obs = b.build(np.full((3, 24), 0.5), three, np.zeros(3), np.ones(3, dtype=bool))
    assert obs["cooperation"][0, 10, 7] == pytest.approx(math.exp(-0.5 / 2) + math.exp(-(3.5**2 + 2.5**2) / 2), rel=1e-5)


def test_heading_is_sin_cos():
    b = builder()
    headings = np.array([0.0, math.pi / 2, math.pi / 6])
    obs = b.build(np.full((3, 24), 0.5), np.array([[1.0, 1.0, -2], [3.0, 1.0, -2], [5.0, 3.0, -2]]), headings, np.ones(3, dtype=bool))
    np.testing.assert_allclose(obs["heading"], [[0.0, 1.0], [1.0, 0.0], [0.5, math.sqrt(3) / 2]], atol=1e-7)
    assert obs["heading"].dtype == np.float32


def ego_builder(ego_cells, ego_resolution, nx=6, ny=4):
    return ObservationBuilder((nx, ny), (1.0, 1.0), 8.0, position_sigma=1.0, neighbour_sigma=1.0, ego_cells=ego_cells, ego_resolution=ego_resolution)


def test_egocentric_view_turns_with_the_heading():
    b = ego_builder(4, 1.0)  # one sample per view cell at ahead / left offsets 1.5, 0.5, -0.5, -1.5 m
    P = np.random.default_rng(0).uniform(0.0, 1.0, (1, 24))
    u = 4 * P[0] * (1 - P[0])
    x, y = 2.3, 1.6
    for psi in (0.0, math.pi / 2, 0.7):
        ego = b.build(P, np.array([[x, y, -2.0]]), np.array([psi]), np.ones(1, dtype=bool))["ego"]
        assert ego.shape == (1, 4, 4, 4) == (1, *b.ego_shape) and ego.dtype == np.float32
        for a in range(4):  # row 0: farthest ahead; column 0: farthest to the left
            for c in range(4):
                f, l = 1.5 - a, 1.5 - c
                px, py = x + f * math.cos(psi) - l * math.sin(psi), y + f * math.sin(psi) + l * math.cos(psi)
                inside = 0 <= px < 6 and 0 <= py < 4
                expected = u[int(py) * 6 + int(px)] if inside else 0.0
                assert ego[0, 0, a, c] == pytest.approx(expected, abs=1e-6), (psi, a, c)
                assert ego[0, 1, a, c] == float(inside and 0.01 <= P[0, int(py) * 6 + int(px)] <= 0.99)
                assert ego[0, 2, a, c] == float(inside)
    # by hand, heading north: row 0 is 1.5 m ahead (y 3.1), column 1 is 0.5 m to the left, which
    # faces west (x 1.8): cell (1, 3)
    ego = b.build(P, np.array([[x, y, -2.0]]), np.array([math.pi / 2]), np.ones(1, dtype=bool))["ego"]
    assert ego[0, 0, 0, 1] == pytest.approx(u[3 * 6 + 1], abs=1e-6)


def test_egocentric_view_averages_the_cells_it_covers_and_marks_the_edge():
    b = ego_builder(2, 2.0, nx=4, ny=4)  # 2 x 2 view cells of 2 m, each the mean of 2 x 2 map cells
    P = np.random.default_rng(1).uniform(0.0, 1.0, (1, 16))
    u = (4 * P[0] * (1 - P[0])).reshape(4, 4)
    ego = b.build(P, np.array([[2.0, 2.0, -2.0]]), np.zeros(1), np.ones(1, dtype=bool))["ego"][0]
    # heading east from the centre: ahead-left is the north-east quarter (x 2-4, y 2-4)
    assert ego[0, 0, 0] == pytest.approx(u[2:, 2:].mean(), abs=1e-6)
    assert ego[0, 1, 1] == pytest.approx(u[:2, :2].mean(), abs=1e-6)  # behind-right: south-west
    near_edge = b.build(P, np.array([[3.0, 2.0, -2.0]]), np.zeros(1), np.ones(1, dtype=bool))["ego"][0]
    assert near_edge[2, 0, 0] == pytest.approx(0.5)  # half of the ahead-left view cell lies past x = 4
    assert near_edge[0, 0, 0] == pytest.approx(u[2:, 3].mean() / 2, abs=1e-6)
    # "undecided" marks a view cell holding any undecided map cell, however faint
    P[0, :] = 0.001
    P[0, 2 * 4 + 3] = 0.011  # cell (3, 2), just above P- = 0.01
    ego = b.build(P, np.array([[2.0, 2.0, -2.0]]), np.zeros(1), np.ones(1, dtype=bool))["ego"][0]
    assert ego[1].tolist() == [[1.0, 0.0], [0.0, 0.0]] and ego[0, 0, 0] < 0.02


def test_egocentric_teammates():
    b = ego_builder(8, 1.0, nx=20, ny=20)  # view-cell centres at 3.5 ... -3.5 m
    positions = np.array([[10.0, 10.0, -2.0], [11.5, 12.5, -2.0], [10.0, 4.0, -2.0]])
    heard = np.array([[True, True, False], [True, True, True], [False, True, True]])
    ego = b.build(np.full((3, 400), 0.5), positions, np.array([math.pi / 2, 0.0, 0.0]), heard)["ego"]
    # AUV 0 faces north: 1 is 2.5 m ahead and 1.5 m to the right -> row 1, column 5, a unit peak
    assert np.unravel_index(ego[0, 3].argmax(), (8, 8)) == (1, 5)
    assert ego[0, 3, 1, 5] == pytest.approx(1.0)
    # 2 was not heard by 0; every view lacks its own AUV
    assert ego[2, 3].max() < 1e-3  # 2 heard only 1, which is 8.5 m away: outside its view
    # AUV 1 faces east: 0 is 1.5 m behind and 2.5 m to the right -> row 5, column 6
    assert np.unravel_index(ego[1, 3].argmax(), (8, 8)) == (5, 6)
    assert ego[1, 3, 5, 6] == pytest.approx(1.0, abs=1e-6)
