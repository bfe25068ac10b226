"""How a search is scored (SPEC §8): team-map entropy, search time, and set accuracy of the targets."""
from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from acsla.belief import EntropyCells, entropy


def team_map(P: np.ndarray, active: np.ndarray) -> np.ndarray:
    """P̄: the mean of the working AUVs' maps (a failed AUV's frozen map would only drag it back)."""
    return _team_map(P, active)


@numba.njit(cache=True, nogil=True)
def _team_map(P, active):  # pragma: no cover - compiled
    """np.add.reduce(chosen, axis=0) / len(chosen), chosen the active rows (all if none is): the
    same bits, numpy adding the rows of a C-ordered array one after the other per cell."""
    n, c = P.shape
    working = 0
    for i in range(n):
        if active[i]:
            working += 1
    everyone = working == n or working == 0
    out = np.empty(c)
    first = True
    for i in range(n):
        if not (everyone or active[i]):
            continue
        if first:
            out[:] = P[i]
            first = False
        else:
            for cell in range(c):
                out[cell] += P[i, cell]
    count = n if everyone else working
    for cell in range(c):
        out[cell] /= count
    return out


def team_entropy(P_bar: np.ndarray) -> float:
    return float(entropy(P_bar).sum())


def all_decided(P_bar: np.ndarray, p_plus: float, p_minus: float) -> bool:
    """No cell undeclared (belief.undeclared's rule)."""
    return not _any_undeclared(P_bar, p_minus, p_plus)


@numba.njit(cache=True, nogil=True)
def _any_undeclared(P, p_minus, p_plus):  # pragma: no cover - compiled
    for p in P.ravel():
        if p >= p_minus and p <= p_plus:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _close_pairs(distances, radius):  # pragma: no cover - compiled
    """Pairs i < j closer than radius."""
    n = distances.shape[0]
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if distances[i, j] < radius:
                count += 1
    return count


@numba.njit(cache=True, nogil=True)
def _all_above(P, cells, p):  # pragma: no cover - compiled
    """(P[cells] > p).all()."""
    for cell in cells:
        if not P[cell] > p:
            return False
    return True


def set_scores(declared: np.ndarray, true_cells: np.ndarray) -> dict[str, float]:
    """Accuracy |D ∩ T| / |D ∪ T| (1 when both are empty), recall, false declarations, exact success."""
    d, t = set(np.flatnonzero(declared).tolist()), set(np.asarray(true_cells).tolist())
    union = d | t
    hits = len(d & t)
    return {
        "accuracy": hits / len(union) if union else 1.0,
        "recall": hits / len(t) if t else 1.0,
        "false_declarations": float(len(d - t)),
        "exact": float(d == t),
    }


@dataclass
class EpisodeMetrics:
    """Accumulates one episode's figures step by step."""

    true_cells: np.ndarray
    p_plus: float
    avoid_radius: float
    entropy: list[float] = field(default_factory=list)
    collisions: int = 0  # (pair, step) events closer than R_a
    steps_to_all_targets: int | None = None  # first step at which every true target was declared
    _entropy_cells: EntropyCells = field(default_factory=EntropyCells, repr=False)  # of P̄, where it changed

    def record(self, step: int, P_bar: np.ndarray, distances: np.ndarray) -> None:
        self.entropy.append(float(self._entropy_cells(P_bar)[0].sum()))  # team_entropy(P_bar)
        self.collisions += _close_pairs(distances, self.avoid_radius)
        if self.steps_to_all_targets is None and _all_above(P_bar, self.true_cells, self.p_plus):
            self.steps_to_all_targets = step

    def summary(self, steps: int, truncated: bool, P_bar: np.ndarray) -> dict[str, float]:
        out = {"search_time": float(steps), "hit_k_max": float(truncated), "collisions": float(self.collisions)}
        out["steps_to_all_targets"] = float(self.steps_to_all_targets) if self.steps_to_all_targets is not None else float("nan")
        out["final_entropy"] = self.entropy[-1] if self.entropy else team_entropy(P_bar)
        out.update(set_scores(P_bar > self.p_plus, self.true_cells))
        return out
