"""SPEC §3: the probability map (formulas 7-10, Appendices B and C)."""
import dataclasses
import math

import numpy as np
import pytest

from acsla import belief as B
from acsla.fusion import TeamBelief
from acsla.scenario import Belief
from acsla.sonar import SonarScan


# --- formula 8 == formula 10 ------------------------------------------------------------------
def test_bayes_posterior_matches_log_odds_update():
    rng = np.random.default_rng(20201101)
    n = 20_000
    p_d = rng.uniform(0.5, 1.0, n)
    p_f = rng.uniform(0.0, 0.5, n)
    P = rng.uniform(0.001, 0.999, n)
    O = rng.integers(0, 2, n).astype(bool)
    # keep the open intervals open
    p_d = np.clip(p_d, 0.5 + 1e-6, 1 - 1e-6)
    p_f = np.clip(p_f, 1e-6, 0.5 - 1e-6)
    assert O.any() and (~O).any()

    direct = B.bayes_posterior(P, O, p_d, p_f)
    linear = B.probability(B.log_odds(P) + B.increment(O, p_d, p_f))
    np.testing.assert_allclose(linear, direct, rtol=1e-9, atol=0)
    # ... and a hit raises the belief, a miss lowers it (p_d > p_f)
    assert (direct[O] > P[O]).all() and (direct[~O] < P[~O]).all()


def test_bayes_posterior_hand_values():
    # P = 0.5, p_d = 0.8, p_f = 0.2: a hit gives 0.8, a miss 0.2
    assert B.bayes_posterior(np.array(0.5), np.array(True), 0.8, 0.2) == pytest.approx(0.8, rel=1e-12)
    assert B.bayes_posterior(np.array(0.5), np.array(False), 0.8, 0.2) == pytest.approx(0.2, rel=1e-12)
    # the sign convention: L = ln((1-P)/P), negative for P > 1/2
    assert B.log_odds(0.8) == pytest.approx(math.log(0.25), rel=1e-12)
    assert B.increment(np.array(True), 0.8, 0.2) == pytest.approx(math.log(0.25), rel=1e-12)
    assert B.increment(np.array(False), 0.8, 0.2) == pytest.approx(math.log(4.0), rel=1e-12)


def test_probability_inverts_log_odds_and_survives_large_L():
    P = np.array([1e-6, 0.01, 0.3, 0.5, 0.7, 0.99, 1 - 1e-6])
    np.testing.assert_allclose(B.probability(B.log_odds(P)), P, rtol=1e-9)
    big = B.probability(np.array([-1e4, 1e4]))
    assert np.isfinite(big).all()
    assert big[0] == 1.0 and big[1] == 0.0


# --- Appendix B: convergence with repeated looks -----------------------------------------------
P_D, P_F = 0.8, 0.2


def _looks(rng, truth: bool, n: int) -> np.ndarray:
    return rng.random(n) < (P_D if truth else P_F)


def test_repeated_looks_converge_unclamped():
    rng = np.random.default_rng(7)
    n = 2000
    q_target = B.increment(_looks(rng, True, n), P_D, P_F)
    q_empty = B.increment(_looks(rng, False, n), P_D, P_F)
    L_target = np.cumsum(q_target)
    L_empty = np.cumsum(q_empty)
    # law of large numbers: mean drift ±(p_d - p_f) ln 4 = ±0.8318 per look
    drift = (P_D - P_F) * math.log(4.0)
    assert L_target[-1] / n == pytest.approx(-drift, abs=0.1)
    assert L_empty[-1] / n == pytest.approx(drift, abs=0.1)
    P_target = B.probability(L_target)
    P_empty = B.probability(L_empty)
    assert P_target[-1] > 1 - 1e-12
    assert P_empty[-1] < 1e-12
    # the belief is on the right side for good after a while
    assert (P_target[500:] > 0.99).all()
    assert (P_empty[500:] < 0.01).all()
    # and bayes_posterior, step by step, agrees with the sums over the first looks
    P = 0.5
    for O in _looks(np.random.default_rng(7), True, 30):
        P = float(B.bayes_posterior(np.array(P), np.array(O), P_D, P_F))
    assert P == pytest.approx(float(P_target[29]), rel=1e-9)


@pytest.mark.parametrize("mode", ["consensus", "exact_once"])
def test_clamp_saturates_at_l_max_and_can_be_revised(mode):
    l_max = Belief().l_max
    assert l_max == pytest.approx(math.log(1e4))
    team = TeamBelief(1, 2, mode, l_max, prior_log_odds=0.0)
    heard = np.ones((1, 1), dtype=bool)
    hit = float(B.increment(np.array(True), P_D, P_F))  # -ln 4
    miss = float(B.increment(np.array(False), P_D, P_F))  # +ln 4
    observed = np.array([[True, True]])
    for k in range(1, 51):  # 50 hits on cell 0, 50 misses on cell 1
        team.update(np.array([[hit, miss]]), observed, heard, k)
    assert team.L[0, 0] == -l_max  # exactly the clamp
    assert team.L[0, 1] == l_max
    assert team.P[0, 0] == pytest.approx(1e4 / (1e4 + 1), rel=1e-12)
    assert team.P[0, 1] == pytest.approx(1 / (1e4 + 1), rel=1e-12)
    # contrary evidence revises it: from -ln 1e4, each miss adds ln 4
    for j in range(1, 8):
        team.update(np.array([[miss, hit]]), observed, heard, 50 + j)
        assert team.L[0, 0] == pytest.approx(-l_max + j * miss, rel=1e-12)
        assert team.L[0, 1] == pytest.approx(l_max + j * hit, rel=1e-12)
    # 7 ln 4 = 9.70 > ln 1e4: the beliefs have flipped
    assert team.P[0, 0] < 0.5 < team.P[0, 1]


# --- Appendix C: looks needed to declare -------------------------------------------------------
P_PLUS, P_MINUS = 0.99, 0.01
GRID_PD = (0.6, 0.7, 0.8, 0.9, 0.95)
GRID_PF = (0.05, 0.1, 0.2, 0.3, 0.4)


def _after(m: int, outcome: bool, p_d: float, p_f: float, prior: float = 0.5) -> float:
    P = prior
    for _ in range(m):
        P = float(B.bayes_posterior(np.array(P), np.array(outcome), p_d, p_f))
    return P


@pytest.mark.parametrize("p_d", GRID_PD)
@pytest.mark.parametrize("p_f", GRID_PF)
def test_looks_to_declare_is_the_minimum(p_d, p_f):
    m_plus = B.looks_to_declare(0.5, P_PLUS, p_d, p_f, target=True)
    assert m_plus >= 1
    assert _after(m_plus, True, p_d, p_f) > P_PLUS
    assert _after(m_plus - 1, True, p_d, p_f) <= P_PLUS
    m_minus = B.looks_to_declare(0.5, P_MINUS, p_d, p_f, target=False)
    assert m_minus >= 1
    assert _after(m_minus, False, p_d, p_f) < P_MINUS
    assert _after(m_minus - 1, False, p_d, p_f) >= P_MINUS


def test_looks_to_declare_hand_values():
    # p_d = 0.9, p_f = 0.1: ln 99 / ln 9 = 2.09 -> 3 looks either way
    assert B.looks_to_declare(0.5, 0.99, 0.9, 0.1, target=True) == 3
    assert B.looks_to_declare(0.5, 0.01, 0.9, 0.1, target=False) == 3
    # p_d = 0.8, p_f = 0.4: ln 99 / ln 2 = 6.63 -> 7 hits; ln 99 / ln 3 = 4.18 -> 5 misses
    assert B.looks_to_declare(0.5, 0.99, 0.8, 0.4, target=True) == 7
    assert B.looks_to_declare(0.5, 0.01, 0.8, 0.4, target=False) == 5


def test_looks_to_declare_falls_as_the_sonar_improves():
    for target, threshold in ((True, P_PLUS), (False, P_MINUS)):
        m = np.array([[B.looks_to_declare(0.5, threshold, p_d, p_f, target) for p_f in GRID_PF] for p_d in GRID_PD])
        assert (np.diff(m, axis=0) <= 0).all(), m  # p_d rises down the rows
        assert (np.diff(m, axis=1) >= 0).all(), m  # p_f rises along the columns
        assert m[-1, 0] < m[0, -1]  # best sonar strictly beats the worst
    assert B.looks_to_declare(0.5, P_PLUS, 0.95, 0.05, True) == 2
    assert B.looks_to_declare(0.5, P_PLUS, 0.6, 0.4, True) == 12


# --- scan_increments, entropy ------------------------------------------------------------------
def test_scan_increments_from_a_hand_made_scan():
    scan = SonarScan(
        auv=np.array([0, 0, 1, 2, 1]),
        cell=np.array([3, 5, 3, 0, 3]),
        range=np.array([4.0, 5.0, 6.0, 7.0, 8.0]),
        p_d=np.array([0.9, 0.8, 0.7, 0.6, 0.9]),
        p_f=np.array([0.1, 0.2, 0.3, 0.4, 0.2]),
        outcome=np.array([True, False, True, False, False]),
        occluded=np.zeros(3, dtype=int),
    )
    q, observed = B.scan_increments(scan, num_auvs=3, num_cells=6)
    assert q.shape == (3, 6) and observed.shape == (3, 6) and observed.dtype == bool
    expected = np.zeros((3, 6))
    expected[0, 3] = math.log(0.1 / 0.9)
    expected[0, 5] = math.log(0.8 / 0.2)
    expected[1, 3] = math.log(0.3 / 0.7) + math.log(0.8 / 0.1)  # two looks at one cell add up
    expected[2, 0] = math.log(0.6 / 0.4)
    np.testing.assert_allclose(q, expected, rtol=1e-12, atol=0)
    expected_obs = np.zeros((3, 6), dtype=bool)
    expected_obs[[0, 0, 1, 2], [3, 5, 3, 0]] = True
    np.testing.assert_array_equal(observed, expected_obs)


def test_entropy_values():
    H = B.entropy(np.array([0.5, 0.0, 1.0, 0.9]))
    assert H[0] == pytest.approx(math.log(2), rel=1e-12)
    # the clip to 1e-300 leaves ~7e-298 at P = 0: zero for every purpose
    assert H[1] == pytest.approx(0.0, abs=1e-200) and H[2] == pytest.approx(0.0, abs=1e-200)
    assert (H >= 0).all()
    assert H[3] == pytest.approx(-(0.9 * math.log(0.9) + 0.1 * math.log(0.1)), rel=1e-12)


def test_a_cell_on_a_threshold_is_still_open_everywhere():
    """SPEC §2 declares at P > P⁺ and P < P⁻: a cell exactly on a threshold is open for the
    episode's end, for the planners' rule and for the observation's undecided channel alike."""
    from acsla.metrics import all_decided
    from acsla.observation import ObservationBuilder

    p_minus, p_plus = 0.01, 0.99
    P = np.array([np.nextafter(p_minus, 0), p_minus, 0.5, p_plus, np.nextafter(p_plus, 1)])
    assert B.undeclared(P, p_minus, p_plus).tolist() == [False, True, True, True, False]
    decided = np.full(25, 0.999)
    assert all_decided(decided, p_plus, p_minus)
    decided[7] = p_plus
    assert not all_decided(decided, p_plus, p_minus)
    decided[7] = p_minus
    assert not all_decided(decided, p_plus, p_minus)
    b = ObservationBuilder((5, 5), (1.0, 1.0), 8.0, 1.0, 1.0, ego_cells=5, ego_resolution=1.0, thresholds=(p_minus, p_plus))
    maps = np.full((1, 25), 0.999)
    maps[0, 12] = p_plus  # the centre cell, under the AUV
    ego = b.build(maps, np.array([[2.5, 2.5, 2.0]]), np.zeros(1), np.ones((1, 1), dtype=bool))["ego"]
    assert ego[0, 1, 2, 2] == 1.0 and ego[0, 1].sum() == 1.0


def test_greedy_goes_for_a_cell_left_exactly_on_the_threshold():
    """Every cell decided but one far cell exactly at P⁺: the episode is not over, so greedy must
    not fly on as if nothing were left (it heads for it, as for a cell just below P⁺)."""
    from acsla.task import make_env
    from acsla.policies import make_policy

    env = make_env("paper", seed=0)
    env.reset()
    task = env.task
    sc = task.scenario
    far = int(np.argmax(np.linalg.norm(task.world.sonar.cell_xy - task.world.physics.auv_positions()[0, :2], axis=1)))
    turns = {}
    for name, p in (("on", sc.belief.p_plus), ("below", np.nextafter(sc.belief.p_plus, 0)), ("none", 0.999)):
        P = np.full_like(task.view().P, 0.999)
        P[:, far] = p
        view = dataclasses.replace(task.view(), P=P)
        planner = make_policy("greedy", np.random.default_rng(0))
        planner.reset(task)
        turns[name] = planner.act(view)
    assert np.array_equal(turns["on"], turns["below"]), turns
    assert not np.array_equal(turns["on"], turns["none"]), turns
