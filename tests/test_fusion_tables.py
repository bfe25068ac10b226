"""The fusion's link-table arithmetic against the dense formulas (N x N x cells) it replaced:
the same bits, in both modes, with losses, dropouts and saturated maps."""
import numpy as np
import pytest

import acsla.fusion as F
from acsla.fusion import NEVER, TeamBelief, consensus_weights, heard_sum, heard_table


class DenseTeam:
    """SPEC §4 written out over every (i, j) pair and cell, summing over j in ascending order."""

    def __init__(self, n, c, mode, l_max, prior):
        self.n, self.c, self.mode, self.l_max = n, c, mode, l_max
        self.L = np.full((n, c), prior)
        self.stamp = np.full((n, c), NEVER, dtype=np.int64)
        self.evidence = np.zeros((n, n, c))
        self.evidence_step = np.full((n, n), NEVER, dtype=np.int64)

    def update(self, q, observed, heard, step):
        n = self.n
        self.stamp[observed] = step
        if self.mode == "consensus":
            L = self.L.copy()
            for i in range(n):
                acc = np.zeros(self.c)
                for j in range(n):
                    acc = acc + np.where(heard[i, j], q[j], 0.0)
                L[i] = L[i] + acc
            w = consensus_weights(heard)
            np.fill_diagonal(w, 0.0)
            mixed = L.copy()
            for i in range(n):
                acc = np.zeros(self.c)
                for j in range(n):
                    acc = acc + w[i, j] * ((self.stamp[i] != self.stamp[j]) * (L[j] - L[i]))
                mixed[i] = L[i] + acc
            self.L = np.clip(mixed, -self.l_max, self.l_max)
        else:
            own = np.arange(n)
            sensed = observed.any(axis=1)
            held = self.evidence.copy()
            self.evidence[own, own] += q
            self.evidence_step[own, own] = np.where(sensed, step, self.evidence_step[own, own])
            source = np.zeros((n, n), dtype=int)
            for i in range(n):
                for o in range(n):
                    best = None
                    for j in range(n):
                        if heard[i, j] and (best is None or self.evidence_step[j, o] > self.evidence_step[best, o]):
                            best = j
                    source[i, o] = best
            self.evidence = self.evidence[source, own[None, :]]
            self.evidence_step = self.evidence_step[source, own[None, :]]
            fresh = np.zeros((n, self.c))
            for i in range(n):
                for o in range(n):
                    fresh[i] = fresh[i] + (self.evidence[i, o] - held[i, o])
            self.L = np.clip(self.L + fresh, -self.l_max, self.l_max)
        new = self.stamp.copy()
        for i in range(n):
            for j in range(n):
                if heard[i, j]:
                    new[i] = np.maximum(new[i], self.stamp[j])
        self.stamp = new


def test_heard_table_lists_each_row_in_ascending_order():
    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(1, 33))
        heard = rng.random((n, n)) < rng.random()
        table, real = heard_table(heard, -1)
        for i in range(n):
            assert table[i][real[i]].tolist() == np.flatnonzero(heard[i]).tolist()
            assert (table[i][~real[i]] == -1).all()


@pytest.mark.parametrize("dense_up_to", [8, 0])  # as shipped; the link paths at every size
@pytest.mark.parametrize("mode", ["consensus", "exact_once"])
@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 8, 12])
def test_link_tables_match_the_dense_formulas_bit_for_bit(mode, n, dense_up_to, monkeypatch):
    monkeypatch.setattr(F, "DENSE_SUM_UP_TO", dense_up_to)
    rng = np.random.default_rng(n)
    c, l_max = 40, 6.0
    fast, slow = TeamBelief(n, c, mode, l_max, 0.3), DenseTeam(n, c, mode, l_max, 0.3)
    active = np.ones(n, dtype=bool)
    for step in range(1, 60):
        if step == 20:
            active[n // 2] = False
        observed = (rng.random((n, c)) < 0.2) & active[:, None]
        q = np.where(observed, rng.normal(0.0, 1.5, (n, c)), 0.0)
        heard = (rng.random((n, n)) < rng.choice([0.2, 0.6, 1.0])) & active[:, None] & active[None, :]
        np.fill_diagonal(heard, True)
        fast.update(q, observed, heard, step)
        slow.update(q, observed, heard, step)
        assert np.array_equal(fast.L, slow.L), step
        assert np.array_equal(fast.stamp, slow.stamp), step
        if mode == "exact_once":
            assert np.array_equal(fast.evidence, slow.evidence) and np.array_equal(fast.evidence_step, slow.evidence_step)
    assert np.abs(fast.L).max() == l_max  # some cells saturated on the way


@pytest.mark.parametrize("n", [1, 3, 8, 9, 16, 32])
def test_heard_sum_dense_and_sparse_paths_agree_with_the_pairwise_sum(n, monkeypatch):
    rng = np.random.default_rng(n)
    for _ in range(10):
        q = np.where(rng.random((n, 50)) < 0.3, rng.normal(0.0, 2.0, (n, 50)), 0.0)
        heard = rng.random((n, n)) < rng.random()
        np.fill_diagonal(heard, True)
        slow = np.zeros((n, 50))
        for j in range(n):
            slow = slow + np.where(heard[:, j, None], q[j], 0.0)
        assert np.array_equal(heard_sum(heard, q), slow)
        monkeypatch.setattr(F, "DENSE_SUM_UP_TO", 0)  # the sparse path at every size
        assert np.array_equal(heard_sum(heard, q), slow)
        monkeypatch.setattr(F, "DENSE_SUM_UP_TO", 8)
