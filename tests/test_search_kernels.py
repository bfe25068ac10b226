"""The search layer's compiled kernels against the numpy expressions they replaced, byte for byte
(signed zeros included) on random states: trained policies' observations and rewards depend on
these bits."""
import functools
from typing import Callable

import numpy as np
import pytest

from acsla import reward as R
from acsla.belief import EntropyCells, LogOddsCells, entropy, increment, probability, scan_increments, undeclared
from acsla.fusion import NEVER, _clamp, _consensus_step, _exact_once_dense_step, _mix, heard_table, neighbours
from acsla.grid import pair_distances
from acsla.metrics import EpisodeMetrics, all_decided, team_map
from acsla.sonar import SonarScan


class CellwiseCache:
    """The numpy form the compiled cell caches replaced (acsla.belief.LogOddsCells, EntropyCells):
    f(x) for elementwise functions f, recomputed only on the cells where x changed since the
    last call: the same bits as f over the whole array (each cell's value depends on that cell
    only), at the cost of the changed cells (a map changes on a tenth of its cells a step). The
    values returned are read-only and shared with the cache."""

    def __init__(self, *functions: Callable[[np.ndarray], np.ndarray]):
        self.functions = functions
        self._x: np.ndarray | None = None
        self._values: tuple[np.ndarray, ...] = ()

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        last = self._x
        if last is None or last.shape != x.shape:
            values = tuple(f(x) for f in self.functions)
        else:
            changed = (x != last).ravel().nonzero()[0]
            at = x.take(changed)
            values = tuple(v.copy() for v in self._values)
            for v, f in zip(values, self.functions):
                v.put(changed, f(at))
        for v in values:
            v.flags.writeable = False
        self._x, self._values = x.copy(), values
        return values


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def walk(rng, n, c, steps, l_max=9.2):
    """Log-odds maps that change on a few cells a step, saturating at ±l_max (and a step with no
    change)."""
    L = rng.normal(0, 3, (n, c))
    for k in range(steps):
        L = L.copy()
        if k != 3:
            cells = rng.random((n, c)) < 0.15
            L[cells] += rng.normal(0, 2, cells.sum())
            np.clip(L, -l_max, l_max, out=L)
            L[0, :3] = [0.0, -0.0, l_max]
        yield L


@pytest.mark.parametrize("n", [1, 4, 12])
def test_cell_caches_equal_cellwise_cache(n):
    rng = np.random.default_rng(n)
    for beta in (0.5, 1.0, 2):
        slow_both, slow_eta, slow_entropy = CellwiseCache(probability, functools.partial(R.uncertainty_cells, beta_eta=beta)), CellwiseCache(functools.partial(R.uncertainty_cells, beta_eta=beta)), CellwiseCache(entropy)
        fast_both, fast_eta, fast_entropy = LogOddsCells(True, beta), LogOddsCells(False, beta), EntropyCells()
        for L in walk(rng, n, 97, 12):
            for fast, slow in ((fast_both, slow_both), (fast_eta, slow_eta)):
                got, want = fast(L), slow(L)
                assert len(got) == len(want) and all(same(g, w) and not g.flags.writeable for g, w in zip(got, want))
            P = probability(L)
            P[0, :4] = [0.0, 1.0, 1e-320, 1 - 1e-17]
            assert same(fast_entropy(P)[0], slow_entropy(P)[0])
            assert same(fast_entropy(P[0])[0], entropy(P[0]))  # a new shape starts over


def test_scan_increments_equal_the_bincount_form():
    rng = np.random.default_rng(3)
    for n, c in ((1, 7), (4, 625), (9, 50)):
        for _ in range(20):
            m = int(rng.integers(0, 400))
            auv, cell = rng.integers(0, n, m), rng.integers(0, c, m)
            p_d = np.where(rng.random(m) < 0.2, 0.5, rng.uniform(0.5, 0.99, m))
            p_f = np.where(p_d == 0.5, 0.5, rng.uniform(0.01, 0.5, m))
            scan = SonarScan(auv, cell, rng.random(m), p_d, p_f, rng.random(m) < 0.4, np.zeros(n, dtype=int))
            q, observed = scan_increments(scan, n, c)
            flat = auv * c + cell
            want = np.bincount(flat, increment(scan.outcome, p_d, p_f), minlength=n * c).reshape(n, c)
            seen = np.zeros(n * c, dtype=bool)
            seen[flat] = True
            assert same(q, want) and same(observed, seen.reshape(n, c))


@pytest.mark.parametrize("n", [1, 2, 4, 9, 32])
def test_consensus_step_equals_mix_and_clamp(n):
    rng = np.random.default_rng(n)
    l_max = 9.210340371976184
    for _ in range(20):
        L, q = rng.normal(0, 5, (n, 60)), np.where(rng.random((n, 60)) < 0.3, rng.normal(0, 3, (n, 60)), 0.0)
        stamp = rng.integers(-1, 3, (n, 60))
        heard = rng.random((n, n)) < rng.choice([0.0, 0.5, 1.0])
        np.fill_diagonal(heard, True)
        others, _ = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None])
        want = L + q
        if others.shape[1]:
            want = _mix(want, stamp, others, 1.0 / n)
        assert same(_consensus_step(L, q, stamp, others, 1.0 / n, l_max), _clamp(want, l_max))


@pytest.mark.parametrize("n", [1, 3, 4, 12, 32])
def test_team_map_and_flags_equal_the_numpy_forms(n):
    rng = np.random.default_rng(n)
    for _ in range(30):
        P = rng.random((n, 80))
        P[:, ::5] = rng.choice([0.0, 0.01, 0.99, 1.0], size=P[:, ::5].shape)
        active = rng.random(n) < rng.choice([0.0, 0.6, 1.0])
        chosen = P if active.all() or not active.any() else P[active]
        P_bar = team_map(P, active)
        assert same(P_bar, np.add.reduce(chosen, axis=0) / len(chosen))
        assert all_decided(P_bar, 0.99, 0.01) == (not undeclared(P_bar, 0.01, 0.99).any())
        assert all_decided(np.array([0.0, 1.0]), 0.99, 0.01) and not all_decided(np.array([0.0, 0.01]), 0.99, 0.01)


def test_metrics_record_equals_the_numpy_form():
    rng = np.random.default_rng(5)
    true_cells = np.array([3, 17, 40])
    m = EpisodeMetrics(true_cells, p_plus=0.99, avoid_radius=2.0)
    collisions, found = 0, None
    for step in range(1, 60):
        P_bar = np.clip(rng.random(50) + step / 40, 0, 1)
        distances = pair_distances(np.column_stack([rng.uniform(0, 6, 5), rng.uniform(0, 6, 5)]))
        m.record(step, P_bar, distances)
        collisions += int(np.count_nonzero((distances < 2.0) & np.triu(np.ones((5, 5), dtype=bool), 1)))
        if found is None and (P_bar[true_cells] > 0.99).all():
            found = step
        assert m.entropy[-1] == float(entropy(P_bar).sum()) and m.collisions == collisions and m.steps_to_all_targets == found


@pytest.mark.parametrize("n", [1, 2, 4, 9])
def test_step_terms_and_weighing_equal_the_reward_functions(n):
    rng = np.random.default_rng(n)
    rows = {name: k for k, name in enumerate(R.TERMS)}
    weights = rng.normal(0, 2, (len(R.TERMS), 1))
    for _ in range(40):
        P_prev = rng.choice([0.5, 0.98, 0.99, 0.995], size=(n, 30))
        P = rng.choice([0.5, 0.98, 0.99, 0.995], size=(n, 30))
        distances = pair_distances(rng.uniform(0, rng.choice([3.0, 30.0]), (n, 2)))
        active = rng.random(n) < rng.choice([0.5, 1.0])
        eta_prev, eta = rng.choice([0.0, 1e-13, 0.4], n), rng.random(n)
        raw = np.zeros((len(R.TERMS), n))
        near = R.step_terms(raw, rows["declare"], rows["dispersion"], rows["uncertainty"], rows["collision"], P_prev, P, 0.99, distances, 8.0, 1.0, active, eta_prev, eta)
        assert near == bool((distances < 1.0).any())
        if near:
            raw[rows["collision"]] = R.collision(distances, 1.0, 0.25)
        want = np.zeros_like(raw)
        want[rows["declare"]] = R.new_declarations(P_prev, P, 0.99)
        want[rows["dispersion"]] = R.dispersion(distances, 8.0, active)
        want[rows["collision"]] = R.collision(distances, 1.0, 0.25)
        want[rows["uncertainty"]] = R.uncertainty_reduction(eta_prev, eta)
        assert same(raw, want)
        raw[rows["time"]] = rng.normal()
        want = raw.copy()
        want[:, ~active] = 0.0
        weighed, reward = R.weigh_rows(weights, raw, active)
        assert same(raw, want) and same(weighed, weights * want) and same(reward, (weights * want).sum(axis=0))


def exact_once_dense_numpy(L, evidence, evidence_step, q, observed, heard, step, l_max):
    """TeamBelief._exact_once_dense as numpy took it (before the kernel)."""
    n = len(q)
    own = np.arange(n)
    held = evidence.copy()
    evidence.reshape(n * n, -1)[:: n + 1] += q
    evidence_step.reshape(-1)[:: n + 1][observed.any(axis=1)] = step
    offered = np.where(heard[:, :, None], evidence_step[None, :, :], NEVER - 1)
    source = offered.argmax(axis=1)
    evidence, evidence_step = evidence[source, own[None, :]], evidence_step[source, own[None, :]]
    fresh = np.subtract(evidence, held, out=held).sum(axis=1)
    return _clamp(L + fresh, l_max), evidence, evidence_step


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_exact_once_dense_step_equals_the_numpy_form(n):
    rng = np.random.default_rng(n)
    c, l_max = 40, 9.210340371976184
    L, evidence, steps = rng.normal(0, 5, (n, c)), np.zeros((n, n, c)), np.full((n, n), NEVER, dtype=np.int64)
    slow = (L.copy(), evidence.copy(), steps.copy())
    for step in range(1, 40):
        observed = rng.random((n, c)) < rng.choice([0.0, 0.1])
        q = np.where(observed, rng.normal(0, 2, (n, c)), 0.0)
        heard = rng.random((n, n)) < rng.choice([0.0, 0.5, 1.0])
        np.fill_diagonal(heard, True)
        slow = exact_once_dense_numpy(*slow, q, observed, heard, step, l_max)
        L, evidence, steps = _exact_once_dense_step(L, evidence, steps, q, observed, heard, step, l_max)
        assert same(L, slow[0]) and same(evidence, slow[1]) and same(steps, slow[2])


@pytest.mark.parametrize("n", [1, 2, 4, 9])
def test_hearing_equals_the_numpy_form(n):
    rng = np.random.default_rng(n)
    for _ in range(40):
        positions = rng.uniform(0, 20, (n, 3))
        active = rng.random(n) < rng.choice([0.5, 1.0])
        loss = float(rng.choice([0.0, 0.3]))
        seed = int(rng.integers(1 << 30))
        d = pair_distances(positions)
        want = d <= 8.0
        if not active.all():
            want &= active[:, None] & active[None, :]
        draws = np.random.default_rng(seed)
        if loss > 0:
            want &= draws.random(want.shape) >= loss
        want.ravel()[:: n + 1] = True
        got_rng = np.random.default_rng(seed)
        assert same(neighbours(positions, 8.0, active, loss, got_rng), want)
        assert got_rng.random() == draws.random()  # the same draws taken
