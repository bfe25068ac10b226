"""How a search is scored (SPEC §8): team-map entropy, search time, and set accuracy of the targets."""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from acsla.belief import CellwiseCache, entropy, undeclared


def team_map(P: np.ndarray, active: np.ndarray) -> np.ndarray:
    """P̄: the mean of the working AUVs' maps (a failed AUV's frozen map would only drag it back)."""
    chosen = P if active.all() or not active.any() else P[active]
    return np.add.reduce(chosen, axis=0) / len(chosen)  # chosen.mean(axis=0), the same bits


def team_entropy(P_bar: np.ndarray) -> float:
    return float(entropy(P_bar).sum())


def all_decided(P_bar: np.ndarray, p_plus: float, p_minus: float) -> bool:
    return not undeclared(P_bar, p_minus, p_plus).any()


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


@functools.lru_cache(maxsize=64)
def _upper(n: int) -> np.ndarray:
    """(n, n) bool, the pairs i < j (np.triu's mask, built once per team size)."""
    mask = np.triu(np.ones((n, n), dtype=bool), 1)
    mask.setflags(write=False)
    return mask


@dataclass
class EpisodeMetrics:
    """Accumulates one episode's figures step by step."""

    true_cells: np.ndarray
    p_plus: float
    avoid_radius: float
    entropy: list[float] = field(default_factory=list)
    collisions: int = 0  # (pair, step) events closer than R_a
    steps_to_all_targets: int | None = None  # first step at which every true target was declared
    _entropy_cells: CellwiseCache = field(default_factory=lambda: CellwiseCache(entropy), repr=False)  # of P̄, where it changed

    def record(self, step: int, P_bar: np.ndarray, distances: np.ndarray) -> None:
        self.entropy.append(float(self._entropy_cells(P_bar)[0].sum()))  # team_entropy(P_bar)
        self.collisions += int(np.count_nonzero((distances < self.avoid_radius) & _upper(len(distances))))
        if self.steps_to_all_targets is None and (P_bar[self.true_cells] > self.p_plus).all():
            self.steps_to_all_targets = step

    def summary(self, steps: int, truncated: bool, P_bar: np.ndarray) -> dict[str, float]:
        out = {"search_time": float(steps), "hit_k_max": float(truncated), "collisions": float(self.collisions)}
        out["steps_to_all_targets"] = float(self.steps_to_all_targets) if self.steps_to_all_targets is not None else float("nan")
        out["final_entropy"] = self.entropy[-1] if self.entropy else team_entropy(P_bar)
        out.update(set_scores(P_bar > self.p_plus, self.true_cells))
        return out
