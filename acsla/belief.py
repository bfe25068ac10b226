"""Per-AUV probability maps in log-odds form (SPEC §3, formulas 7-10).

L = ln((1 - P) / P): L -> -inf means P -> 1 (a target), L -> +inf means P -> 0 (empty). A look
with outcome O adds q = ln(p_f / p_d) if O = 1, q = ln((1 - p_f) / (1 - p_d)) if O = 0, the exact
linear form of Bayes' rule (formula 8). Maps are clamped to |L| <= L_max so a belief can always be
revised. Every function takes arrays with any leading batch shape (..., AUVs, cells).
"""
from __future__ import annotations

from typing import Callable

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


class CellwiseCache:
    """f(x) for elementwise functions f, recomputed only on the cells where x changed since the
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


def increment(outcome: np.ndarray, p_d: np.ndarray, p_f: np.ndarray) -> np.ndarray:
    """Formula 10's q for each look."""
    return np.where(outcome, np.log(p_f) - np.log(p_d), np.log1p(-p_f) - np.log1p(-p_d))


def bayes_posterior(P: np.ndarray, outcome: np.ndarray, p_d: np.ndarray, p_f: np.ndarray) -> np.ndarray:
    """Formula 8, in probability form; the tests check it against the log-odds update."""
    hit = p_d * P / (p_d * P + p_f * (1 - P))
    miss = (1 - p_d) * P / ((1 - p_d) * P + (1 - p_f) * (1 - P))
    return np.where(outcome, hit, miss)


def scan_increments(scan: SonarScan, num_auvs: int, num_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """One step's increments per AUV and cell, (N, C), and which cells each AUV observed."""
    flat = scan.auv * num_cells + scan.cell
    # bincount sums repeated (AUV, cell) pairs in scan order, as np.add.at would, but faster
    q = np.bincount(flat, increment(scan.outcome, scan.p_d, scan.p_f), minlength=num_auvs * num_cells).reshape(num_auvs, num_cells)
    observed = np.zeros(num_auvs * num_cells, dtype=bool)
    observed[flat] = True
    return q, observed.reshape(num_auvs, num_cells)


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
