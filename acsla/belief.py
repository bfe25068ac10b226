"""Per-AUV probability maps in log-odds form (SPEC §3, formulas 7-10).

L = ln((1 - P) / P): L -> -inf means P -> 1 (a target), L -> +inf means P -> 0 (empty). A look
with outcome O adds q = ln(p_f / p_d) if O = 1, q = ln((1 - p_f) / (1 - p_d)) if O = 0, the exact
linear form of Bayes' rule (formula 8). Maps are clamped to |L| <= L_max so a belief can always be
revised. Every function takes arrays with any leading batch shape (..., AUVs, cells).
"""
from __future__ import annotations


import numba
import numpy as np

from acsla.sonar import SonarScan


def log_odds(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return np.log1p(-p) - np.log(p)


def probability(L: np.ndarray) -> np.ndarray:
    """P = 1 / (1 + e^L), computed without overflow for large |L|."""
    L = np.asarray(L, dtype=float)
    e = np.exp(-np.abs(L))
    return np.where(L >= 0, e, 1.0) / (1 + e)  # e / (1 + e) or 1 / (1 + e), one division


class _CompiledCells:
    """Elementwise functions of a map recomputed only on the cells that changed since the last
    call: the same bits as the functions over the whole array (each cell's value depends on that
    cell only), at the cost of the changed cells (a map changes on a tenth of its cells a step);
    the values returned are read-only and shared with the cache. For one fixed set of functions
    whose only transcendentals are numpy's exp or log: a compiled kernel finds the changed cells and lays out
    their arguments, numpy takes the exp/log of them all in one call, and a second kernel finishes
    the formulas there (the same operations in the same order as the numpy form, so the same bits)
    into copies of the last values."""

    def __init__(self):
        self._x: np.ndarray | None = None  # the last x; NaN (unequal to anything) before a first call
        self._values: tuple[np.ndarray, ...] = ()

    def _start(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """x as a contiguous float array, and whether every cell is new (a first call or a new shape)."""
        x = np.ascontiguousarray(x, dtype=float)
        first = self._x is None or self._x.shape != x.shape
        if first:
            self._x = np.full(x.shape, np.nan)
        return x, first

    def _store(self, values: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        for v in values:
            v.flags.writeable = False
        self._values = values
        return values


class LogOddsCells(_CompiledCells):
    """probability(L) (if `probability`) and, if `beta_eta` is given, exp(-β_η |L|) (η's terms,
    reward.uncertainty_cells) of maps L, in that order: the values of probability(L) and
    uncertainty_cells(L, β_η) over the whole map."""

    def __init__(self, probability: bool = True, beta_eta: float | None = None):
        super().__init__()
        self.probability, self.beta_eta = probability, beta_eta

    def __call__(self, L: np.ndarray) -> tuple[np.ndarray, ...]:
        L, first = self._start(L)
        eta = self.beta_eta is not None
        changed, exps = _log_odds_exp_args(L.reshape(-1), self._x.reshape(-1), self.probability, eta, float(-self.beta_eta) if eta else 0.0)
        np.exp(exps, out=exps)  # numpy's exp, as probability() and uncertainty_cells() take it
        new = tuple(np.empty(L.shape) for _ in range(self.probability + eta)) if first else tuple(v.copy() for v in self._values)
        _log_odds_put(L.reshape(-1), changed, exps, new[0].reshape(-1) if self.probability else exps, new[-1].reshape(-1) if eta else exps, self.probability, eta)
        return self._store(new)


class EntropyCells(_CompiledCells):
    """entropy(P) per cell, recomputed where P changed."""

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray]:
        P, first = self._start(P)
        changed, args = _entropy_log_args(P.reshape(-1), self._x.reshape(-1))
        logs = np.log(args)  # numpy's log, as entropy() takes it
        new = np.empty(P.shape) if first else self._values[0].copy()
        _entropy_put(args, logs, changed, new.reshape(-1))
        return self._store((new,))


@numba.njit(cache=True, nogil=True)
def _changed_cells(x, last):  # pragma: no cover - compiled
    """The flat indices where x != last (NaN always counts as changed, as with !=), ascending;
    last takes x's values there."""
    count = 0
    for cell in range(x.size):
        if x[cell] != last[cell]:
            count += 1
    changed = np.empty(count, dtype=np.int64)
    j = 0
    for cell in range(x.size):
        if x[cell] != last[cell]:
            changed[j] = cell
            last[cell] = x[cell]
            j += 1
    return changed


@numba.njit(cache=True, nogil=True)
def _log_odds_exp_args(L, last, with_p, with_eta, neg_beta):  # pragma: no cover - compiled
    """The changed cells (_changed_cells), and the exps' arguments there: -|L| (probability's) then
    -β_η * |L| (η's)."""
    changed = _changed_cells(L, last)
    m = changed.size
    out = np.empty(m * (int(with_p) + int(with_eta)))
    j = 0
    if with_p:
        for c in range(m):
            out[j] = -abs(L[changed[c]])
            j += 1
    if with_eta:
        for c in range(m):
            out[j] = neg_beta * abs(L[changed[c]])
            j += 1
    return changed, out


@numba.njit(cache=True, nogil=True)
def _log_odds_put(L, changed, exps, P, eta, with_p, with_eta):  # pragma: no cover - compiled
    """probability(): (e if L >= 0 else 1.0) / (1 + e); η's terms: the exp itself."""
    m = changed.size
    j = 0
    if with_p:
        for c in range(m):
            cell = changed[c]
            e = exps[j]
            P[cell] = (e if L[cell] >= 0 else 1.0) / (1.0 + e)
            j += 1
    if with_eta:
        for c in range(m):
            eta[changed[c]] = exps[j]
            j += 1


@numba.njit(cache=True, nogil=True)
def _entropy_log_args(P, last):  # pragma: no cover - compiled
    """The changed cells (_changed_cells), and entropy()'s clamped P then Q = 1 - P there (in
    np.maximum / np.minimum's order, NaN kept as they keep it): the logs' arguments."""
    changed = _changed_cells(P, last)
    m = changed.size
    out = np.empty(2 * m)
    for c in range(m):
        p = P[changed[c]]
        q = 1.0 - p
        q = 1e-300 if q < 1e-300 else q
        q = 1.0 if q > 1.0 else q
        p = 1e-300 if p < 1e-300 else p
        p = 1.0 if p > 1.0 else p
        out[c], out[m + c] = p, q
    return changed, out


@numba.njit(cache=True, nogil=True)
def _entropy_put(args, logs, changed, out):  # pragma: no cover - compiled
    """-(P log P + Q log Q) at the changed cells, from the clamped P, Q and their logs."""
    m = changed.size
    for c in range(m):
        out[changed[c]] = -(args[c] * logs[c] + args[m + c] * logs[m + c])


def increment(outcome: np.ndarray, p_d: np.ndarray, p_f: np.ndarray) -> np.ndarray:
    """Formula 10's q for each look."""
    return np.where(outcome, np.log(p_f) - np.log(p_d), np.log1p(-p_f) - np.log1p(-p_d))


def bayes_posterior(P: np.ndarray, outcome: np.ndarray, p_d: np.ndarray, p_f: np.ndarray) -> np.ndarray:
    """Formula 8, in probability form; the tests check it against the log-odds update."""
    hit = p_d * P / (p_d * P + p_f * (1 - P))
    miss = (1 - p_d) * P / ((1 - p_d) * P + (1 - p_f) * (1 - P))
    return np.where(outcome, hit, miss)


def scan_increments(scan: SonarScan, num_auvs: int, num_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """One step's increments per AUV and cell, (N, C), and which cells each AUV observed.
    increment()'s logs are taken by numpy, each only on the looks whose outcome uses it."""
    hits, misses = _split_looks(scan.outcome, scan.p_d, scan.p_f)
    np.log(hits, out=hits)  # [log p_f of the hits, then log p_d]
    np.log1p(misses, out=misses)  # [log1p(-p_f) of the misses, then log1p(-p_d)]
    return _add_looks(scan.auv, scan.cell, scan.outcome, hits, misses, num_auvs, num_cells)


@numba.njit(cache=True, nogil=True)
def _split_looks(outcome, p_d, p_f):  # pragma: no cover - compiled
    """The arguments of increment()'s logs, in look order: (p_f, then p_d) of the looks with
    O = 1 and (-p_f, then -p_d) of those with O = 0."""
    m = outcome.size
    hit = 0
    for look in range(m):
        if outcome[look]:
            hit += 1
    hits, misses = np.empty(2 * hit), np.empty(2 * (m - hit))
    h = o = 0
    for look in range(m):
        if outcome[look]:
            hits[h], hits[hit + h] = p_f[look], p_d[look]
            h += 1
        else:
            misses[o], misses[m - hit + o] = -p_f[look], -p_d[look]
            o += 1
    return hits, misses


@numba.njit(cache=True, nogil=True)
def _add_looks(auv, cell, outcome, hits, misses, num_auvs, num_cells):  # pragma: no cover - compiled
    """Each look's q (formula 10: the difference of its two logs) added to its (AUV, cell) from
    0.0 in scan order, as np.bincount adds its weights, and the observed mask."""
    q = np.zeros((num_auvs, num_cells))
    observed = np.zeros((num_auvs, num_cells), dtype=np.bool_)
    hit, miss = hits.size // 2, misses.size // 2
    h = o = 0
    for look in range(outcome.size):
        if outcome[look]:
            value = hits[h] - hits[hit + h]
            h += 1
        else:
            value = misses[o] - misses[miss + o]
            o += 1
        i, c = auv[look], cell[look]
        q[i, c] += value
        observed[i, c] = True
    return q, observed


def undeclared(P: np.ndarray, p_minus: float, p_plus: float) -> np.ndarray:
    """Cells not declared yet. SPEC §2 declares a target at P > P⁺ and empty at P < P⁻, so a cell
    exactly on a threshold is still open: the episode's end, the planners and the observation all
    use this one rule."""
    return (P >= p_minus) & (P <= p_plus)


def entropy(P: np.ndarray) -> np.ndarray:
    """Binary entropy per cell (nats); 0 at P = 0 or 1."""
    P = np.asarray(P, dtype=float)
    Q = np.minimum(np.maximum(1.0 - P, 1e-300), 1.0)  # np.clip's values, without its overhead
    P = np.minimum(np.maximum(P, 1e-300), 1.0)
    return -(P * np.log(P) + Q * np.log(Q))


def looks_to_declare(prior: float, threshold: float, p_d: float, p_f: float, target: bool) -> int:
    """Appendix C's m_min: looks of the right outcome needed to cross P+ (target) or P- (empty)."""
    L0 = log_odds(prior)
    if target:  # O = 1 every time; cross L(P+) from above
        return int(np.ceil((log_odds(threshold) - L0) / (np.log(p_f) - np.log(p_d))))
    return int(np.ceil((log_odds(threshold) - L0) / (np.log1p(-p_f) - np.log1p(-p_d))))
