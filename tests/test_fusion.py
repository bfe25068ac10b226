"""SPEC §4: neighbours, consensus weights, time stamps, and the two fusion modes."""
import numpy as np
import pytest

from acsla.belief import log_odds
from acsla.fusion import NEVER, TeamBelief, consensus_weights, neighbours
from acsla.metrics import team_map

MODES = ("consensus", "exact_once")
L_MAX = 50.0  # far from every value below, so the clamp never interferes unless a test wants it

# Four AUVs: 0-1 exactly R_c apart, 2 out of range of 0 and 1, 3 within range of everyone.
R_C = 8.0
POSITIONS = np.array([[0.0, 0.0, -2.0], [8.0, 0.0, -2.0], [0.0, 8.5, -2.0], [4.0, 3.0, -7.0]])
HEARD = np.array(
    [
        [1, 1, 0, 1],
        [1, 1, 0, 1],
        [0, 0, 1, 1],
        [1, 1, 1, 1],
    ],
    dtype=bool,
)


def eye(n):
    return np.eye(n, dtype=bool)


def links(n, *pairs):
    """A symmetric hearing matrix with the diagonal and the given pairs."""
    h = eye(n)
    for i, j in pairs:
        h[i, j] = h[j, i] = True
    return h


# --- consensus_weights -----------------------------------------------------------------------------
def test_consensus_weights_hand_built():
    w = consensus_weights(HEARD)
    # N = 4, degrees (self included) 3, 3, 2, 4: w_ii = 1 - (d_i - 1)/4, w_ij = 1/4
    expected = np.array(
        [
            [0.50, 0.25, 0.00, 0.25],
            [0.25, 0.50, 0.00, 0.25],
            [0.00, 0.00, 0.75, 0.25],
            [0.25, 0.25, 0.25, 0.25],
        ]
    )
    np.testing.assert_array_equal(w, expected)
    np.testing.assert_array_equal(w.sum(axis=0), np.ones(4))  # doubly stochastic


def test_consensus_weights_rows_sum_to_one_and_symmetric():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 9))
        a = rng.random((n, n)) < 0.5
        sym = np.triu(a, 1)
        sym = sym | sym.T | eye(n)
        w = consensus_weights(sym)
        np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(w, w.T)
        assert (w >= 0).all()
        assert ((w > 0) == sym).all()  # w_ii >= 1/N > 0 always
        off = ~eye(n)
        np.testing.assert_array_equal(w[off], np.where(sym[off], 1.0 / n, 0.0))
        # a directed (asymmetric) hearing matrix still gives stochastic rows
        directed = a | eye(n)
        np.testing.assert_allclose(consensus_weights(directed).sum(axis=1), 1.0, rtol=0, atol=1e-12)


# --- neighbours -----------------------------------------------------------------------------------
def test_neighbours_radius_self_and_horizontal_distance():
    heard = neighbours(POSITIONS, R_C, np.ones(4, dtype=bool), 0.0, np.random.default_rng(0))
    np.testing.assert_array_equal(heard, HEARD)  # 0-1 at exactly R_c count, 0-2 at 8.5 m do not
    assert heard.dtype == bool


def test_neighbours_exclude_inactive_as_sender_and_receiver():
    active = np.array([True, True, True, False])
    heard = neighbours(POSITIONS, R_C, active, 0.0, np.random.default_rng(0))
    expected = HEARD.copy()
    expected[3, :] = False
    expected[:, 3] = False
    expected[3, 3] = True  # it still "holds its own map"
    np.testing.assert_array_equal(heard, expected)


def test_neighbours_link_loss_drops_that_share_and_keeps_the_diagonal():
    rng = np.random.default_rng(42)
    n, trials, loss = 8, 400, 0.3
    positions = np.column_stack([np.arange(n) * 0.5, np.zeros(n), np.full(n, -2.0)])  # all within R_c
    active = np.ones(n, dtype=bool)
    off = ~eye(n)
    kept, asymmetric = 0, 0
    for _ in range(trials):
        heard = neighbours(positions, R_C, active, loss, rng)
        assert heard.diagonal().all()
        kept += int(heard[off].sum())
        asymmetric += int((heard != heard.T).any())
    share_dropped = 1 - kept / (trials * n * (n - 1))
    # 22,400 Bernoulli(0.3) messages: std 0.003, allow ~6 sigma
    assert abs(share_dropped - loss) < 0.02, share_dropped
    assert asymmetric > 0  # one message per directed link
    # no loss: everything within range is heard
    assert neighbours(positions, R_C, active, 0.0, rng).all()


# --- all connected, noise-free: every map equals the team map --------------------------------------
@pytest.mark.parametrize("mode", MODES)
def test_fully_connected_maps_agree(mode):
    n, c = 4, 8
    prior = float(log_odds(0.5))
    team = TeamBelief(n, c, mode, L_MAX, prior)
    q = np.zeros((n, c))
    observed = np.zeros((n, c), dtype=bool)
    per_cell = np.array([-0.5, 0.3, -0.2, 0.7, -1.1, 0.4, 0.25, -0.6])
    for i in range(n):  # AUV i looks at cells 2i and 2i+1 only
        q[i, 2 * i : 2 * i + 2] = per_cell[2 * i : 2 * i + 2]
        observed[i, 2 * i : 2 * i + 2] = True
    heard = np.ones((n, n), dtype=bool)
    active = np.ones(n, dtype=bool)
    for k in range(1, 6):
        team.update(q, observed, heard, k)
        P_bar = team_map(team.P, active)
        for i in range(n):
            np.testing.assert_allclose(team.P[i], P_bar, rtol=1e-12)
        np.testing.assert_allclose(team.L, np.broadcast_to(prior + k * per_cell, (n, c)), rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(team.stamp, np.full((n, c), k))


def test_exact_once_chain_agrees_after_diameter_steps():
    # 0-1-2-3 in a line; observations at step 1 only; after 3 more steps everyone holds everything
    n, c = 4, 4
    team = TeamBelief(n, c, "exact_once", L_MAX, 0.0)
    q = np.diag([-0.5, 0.3, -0.2, 0.7])
    chain = links(n, (0, 1), (1, 2), (2, 3))
    team.update(q, q != 0, chain, 1)
    team.update(np.zeros((n, c)), np.zeros((n, c), dtype=bool), chain, 2)
    assert not np.allclose(team.L[0], team.L[3])  # 3's look has not reached 0 yet
    team.update(np.zeros((n, c)), np.zeros((n, c), dtype=bool), chain, 3)
    np.testing.assert_array_equal(team.L, np.broadcast_to(np.diag(q), (n, c)))
    np.testing.assert_array_equal(team.stamp, np.ones((n, c)))


# --- time stamps ----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
def test_rule1_own_observation_sets_stamp(mode):
    team = TeamBelief(3, 4, mode, L_MAX)
    np.testing.assert_array_equal(team.stamp, NEVER)
    q = np.zeros((3, 4))
    observed = np.zeros((3, 4), dtype=bool)
    observed[1, 2] = True
    q[1, 2] = -0.4
    team.update(q, observed, eye(3), 7)
    expected = np.full((3, 4), NEVER)
    expected[1, 2] = 7
    np.testing.assert_array_equal(team.stamp, expected)


@pytest.mark.parametrize("mode", MODES)
def test_rule2_stamp_is_newest_among_heard(mode):
    team = TeamBelief(3, 2, mode, L_MAX)
    team.stamp[:, 0] = [2, 5, 7]
    team.stamp[:, 1] = [4, NEVER, NEVER]
    team.update(np.zeros((3, 2)), np.zeros((3, 2), dtype=bool), links(3, (0, 1)), 8)
    np.testing.assert_array_equal(team.stamp[:, 0], [5, 5, 7])  # 2 heard nobody
    np.testing.assert_array_equal(team.stamp[:, 1], [4, 4, NEVER])
    # an own observation this step (Rule 1) is the newest of all
    observed = np.zeros((3, 2), dtype=bool)
    observed[2, 1] = True
    team.update(np.where(observed, 0.3, 0.0), observed, links(3, (1, 2)), 9)
    np.testing.assert_array_equal(team.stamp[:, 1], [4, 9, 9])
    np.testing.assert_array_equal(team.stamp[:, 0], [5, 7, 7])


def test_rule3_consensus_mixes_only_cells_whose_stamps_differ():
    n, c, k = 4, 4, 5
    team = TeamBelief(n, c, "consensus", L_MAX)
    team.L[:2] = [[1.0, 1.0, 1.0, 1.0], [2.0, 3.0, 2.0, 2.0]]
    team.stamp[:2] = [[3, 3, 2, 2], [3, 1, 2, 2]]
    q = np.zeros((n, c))
    observed = np.zeros((n, c), dtype=bool)
    q[0, 2], q[1, 2] = -0.5, -0.7  # both look at cell 2 this step: stamps equal (5, 5) after Rule 1
    q[0, 3] = -0.4  # only AUV 0 looks at cell 3: stamps 5 vs 2
    observed[q != 0] = True
    team.update(q, observed, links(n, (0, 1)), k)  # 2 and 3 hear nobody; w_01 = 1/N = 1/4
    expected = np.array(
        [
            # cell 0: equal stamps, not averaged
            # cell 1: stamps 3 vs 1: 1 + (3 - 1)/4 and 3 - (3 - 1)/4
            # cell 2: both added -1.2 (formula 13), equal stamps -> kept as after formula 13
            # cell 3: both added -0.4 -> 0.6, 1.6, then mixed with 1/4
            [1.0, 1.5, 1.0 - 1.2, 0.6 + 0.25 * (1.6 - 0.6)],
            [2.0, 2.5, 2.0 - 1.2, 1.6 - 0.25 * (1.6 - 0.6)],
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
        ]
    )
    np.testing.assert_allclose(team.L, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(team.stamp[:2], [[3, 3, 5, 5], [3, 3, 5, 5]])


def test_rule3_consensus_three_auvs_pairwise():
    # All connected, N = 3 (w_ij = 1/3); stamps (4, 4, 2): 0 and 1 do not mix with each other,
    # each mixes with 2, and 2 mixes with both.
    team = TeamBelief(3, 1, "consensus", L_MAX)
    team.L[:, 0] = [1.0, 2.0, 4.0]
    team.stamp[:, 0] = [4, 4, 2]
    team.update(np.zeros((3, 1)), np.zeros((3, 1), dtype=bool), np.ones((3, 3), dtype=bool), 6)
    expected = [1.0 + (4.0 - 1.0) / 3, 2.0 + (4.0 - 2.0) / 3, 4.0 + (1.0 - 4.0) / 3 + (2.0 - 4.0) / 3]
    np.testing.assert_allclose(team.L[:, 0], expected, rtol=1e-12)
    np.testing.assert_array_equal(team.stamp[:, 0], [4, 4, 4])


# --- exact_once ------------------------------------------------------------------------------------
def test_exact_once_adds_each_observation_exactly_once():
    n, c = 3, 2
    prior = float(log_odds(0.3))
    team = TeamBelief(n, c, "exact_once", L_MAX, prior)
    none_q, none_obs = np.zeros((n, c)), np.zeros((n, c), dtype=bool)
    q1, q2 = -1.3, -0.9

    q = none_q.copy()
    q[0, 0] = q1
    team.update(q, q != 0, eye(n), 1)  # AUV 0 looks once, alone
    np.testing.assert_array_equal(team.L[:, 0], [prior + q1, prior, prior])

    schedule = [
        links(n, (0, 1)),
        links(n, (1, 2)),
        np.ones((n, n), dtype=bool),
        links(n, (0, 1), (1, 2)),
        links(n, (0, 1)),
        np.ones((n, n), dtype=bool),
        links(n, (1, 2)),
        links(n, (0, 1), (1, 2)),
        np.ones((n, n), dtype=bool),
        links(n, (0, 1)),
    ]
    for step, heard in enumerate(schedule, start=2):  # steps 2-11, no new looks
        team.update(none_q, none_obs, heard, step)
        if step >= 3:  # 0 -> 1 at step 2, 1 -> 2 at step 3
            np.testing.assert_array_equal(team.L[:, 0], np.full(n, prior + q1))  # not 2q, not q/3
        np.testing.assert_array_equal(team.L[:, 1], np.full(n, prior))
    assert team.L[0, 0] != prior + 2 * q1 and team.L[2, 0] != prior + q1 / 3

    q = none_q.copy()
    q[2, 0] = q2
    team.update(q, q != 0, eye(n), 12)  # AUV 2 looks, alone
    np.testing.assert_allclose(team.L[:, 0], [prior + q1, prior + q1, prior + q1 + q2], rtol=1e-12)
    for step, heard in enumerate([links(n, (1, 2)), links(n, (0, 1))] + schedule, start=13):
        team.update(none_q, none_obs, heard, step)
        if step == 13:
            np.testing.assert_allclose(team.L[:, 0], [prior + q1, prior + q1 + q2, prior + q1 + q2], rtol=1e-12)
        if step >= 14:
            np.testing.assert_allclose(team.L[:, 0], np.full(n, prior + q1 + q2), rtol=1e-12)
    np.testing.assert_array_equal(team.stamp[:, 0], [12, 12, 12])


def test_consensus_by_contrast_dilutes_a_single_look():
    # The paper's mode on the same start: averaging spreads one look as q/3 + 2q/3, not q each.
    team = TeamBelief(3, 1, "consensus", L_MAX, 0.0)
    q = np.array([[-1.2], [0.0], [0.0]])
    team.update(q, q != 0, eye(3), 1)
    team.update(np.zeros((3, 1)), np.zeros((3, 1), dtype=bool), links(3, (0, 1)), 2)
    np.testing.assert_allclose(team.L[:, 0], [-1.2 * 2 / 3, -1.2 / 3, 0.0], rtol=1e-12)


def test_exact_once_multi_hop_relay():
    n, c = 3, 1
    team = TeamBelief(n, c, "exact_once", L_MAX, 0.0)
    q = np.array([[-0.8], [0.0], [0.0]])
    team.update(q, q != 0, links(n, (0, 1)), 1)  # 0 looks and tells 1 in the same step
    np.testing.assert_array_equal(team.L[:, 0], [-0.8, -0.8, 0.0])
    np.testing.assert_array_equal(team.stamp[:, 0], [1, 1, NEVER])
    for step in range(2, 6):  # 0 never meets 2; 1 keeps meeting 2
        team.update(np.zeros((n, c)), np.zeros((n, c), dtype=bool), links(n, (1, 2)), step)
        np.testing.assert_array_equal(team.L[:, 0], [-0.8, -0.8, -0.8])
        np.testing.assert_array_equal(team.stamp[:, 0], [1, 1, 1])  # the stamp says "step 1's news"


@pytest.mark.parametrize("mode", MODES)
def test_dropped_out_auv_keeps_its_frozen_map(mode):
    n, c = 3, 6
    team = TeamBelief(n, c, mode, L_MAX, 0.0)
    positions = np.array([[0.0, 0.0, -2.0], [2.0, 0.0, -2.0], [0.0, 2.0, -2.0]])
    rng = np.random.default_rng(0)
    active = np.ones(n, dtype=bool)
    q = np.zeros((n, c))
    q[0, 0], q[1, 1], q[2, 2] = -0.5, -0.6, 0.7
    for k in range(1, 4):
        team.update(q, q != 0, neighbours(positions, R_C, active, 0.0, rng), k)
    frozen_L, frozen_stamp = team.L[2].copy(), team.stamp[2].copy()
    np.testing.assert_allclose(team.L[:, :3], np.broadcast_to(3 * np.array([-0.5, -0.6, 0.7]), (n, 3)), rtol=1e-12)

    active[2] = False  # AUV 2 fails: no looks, no messages, its map stays
    q = np.zeros((n, c))
    q[0, 3], q[1, 4] = -0.4, 0.3
    for k in range(4, 9):
        heard = neighbours(positions, R_C, active, 0.0, rng)
        team.update(q, q != 0, heard, k)
        np.testing.assert_array_equal(team.L[2], frozen_L)
        np.testing.assert_array_equal(team.stamp[2], frozen_stamp)
    np.testing.assert_allclose(team.L[0], team.L[1], rtol=1e-12)
    np.testing.assert_allclose(team.L[0, 3:5], [5 * -0.4, 5 * 0.3], rtol=1e-12)
    np.testing.assert_allclose(team.L[0, :3], 3 * np.array([-0.5, -0.6, 0.7]), rtol=1e-12)
    # the team map leaves the frozen AUV out
    np.testing.assert_allclose(team_map(team.P, active), team.P[0], rtol=1e-12)


def test_bad_mode_rejected():
    with pytest.raises(ValueError, match="fusion mode"):
        TeamBelief(2, 2, "gossip", L_MAX)


def test_exact_once_maps_holding_the_same_evidence_can_differ():
    """The clamp at l_max makes an exact_once map depend on the order its increments arrived in:
    two AUVs that have exchanged everything (equal sums and stamps) can still disagree on a cell,
    and only new looks move them. This is why, late in an exact_once search, the team map (their
    mean) can stay open on cells that one map has decided although every message has arrived."""
    team = TeamBelief(2, 1, "exact_once", l_max=2.0)
    alone, both = np.eye(2, dtype=bool), np.ones((2, 2), dtype=bool)
    team.update(np.array([[1.5], [0.0]]), np.array([[True], [False]]), alone, 1)  # AUV 0 looks twice, AUV 1 once
    team.update(np.array([[1.5], [-1.0]]), np.array([[True], [True]]), alone, 2)
    team.update(np.zeros((2, 1)), np.zeros((2, 1), dtype=bool), both, 3)  # they meet
    np.testing.assert_array_equal(team.evidence[0], team.evidence[1])
    np.testing.assert_array_equal(team.evidence_step[0], team.evidence_step[1])
    assert team.L[0, 0] == 1.0 and team.L[1, 0] == 2.0, team.L  # 0: 1.5, clamped 2, then -1; 1: -1, then +3 clamped to 2
