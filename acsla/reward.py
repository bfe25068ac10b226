"""SPEC §6's reward terms, each a pure function of arrays so it can be checked by hand.

Shapes: P and L are (N, C) per-AUV maps, positions (N, 2); every term returns (N,).
"""
from __future__ import annotations

import numba
import numpy as np

from acsla.grid import pair_distances  # noqa: F401 (the terms below take its output)
from acsla.scenario import Reward

TERMS = ("declare", "all_found", "missed", "dispersion", "collision", "time", "uncertainty")


def new_declarations(P_prev: np.ndarray, P: np.ndarray, p_plus: float) -> np.ndarray:
    """r_t1: cells of each AUV's map that crossed P+ this step."""
    return ((P >= p_plus) & (P_prev < p_plus)).sum(axis=-1).astype(float)


def end_of_search(P: np.ndarray, target_cells: np.ndarray, p_plus: float) -> tuple[np.ndarray, np.ndarray]:
    """r_t2 and r_t3 at the episode's end, per AUV map: the found count if all were found, else
    minus the number missed."""
    found = (P[:, target_cells] >= p_plus).sum(axis=-1)
    everything = found == len(target_cells)
    return np.where(everything, found, 0).astype(float), np.where(everything, 0, found - len(target_cells)).astype(float)


def dispersion(distances: np.ndarray, comm_radius: float, active: np.ndarray) -> np.ndarray:
    """1 - c_i, c_i the share of the other (active) AUVs within R_c of AUV i."""
    everyone = active.all()
    others = (len(active) if everyone else int(active.sum())) - 1
    if others <= 0:
        return np.ones(len(distances))
    close = distances <= comm_radius
    if not everyone:
        close &= active[None, :]
    return 1.0 - close.sum(axis=1) / others


def collision(distances: np.ndarray, avoid_radius: float, floor: float) -> np.ndarray:
    """Formula 27 without its weight: -Σ_j 1/max(d_ij, floor)² over AUVs closer than R_a."""
    near = distances < avoid_radius
    if not near.any():  # the usual case: -(a sum of +0.0) is -0.0
        return np.full(len(distances), -0.0)
    return -np.where(near, 1.0 / np.maximum(distances, floor) ** 2, 0.0).sum(axis=1)


def time_bonus(k_end: int, k_max: int, cfg: Reward) -> float:
    """r_c / β6 at the end: steps saved, with extra weight before k1 and k2."""
    return (k_max - k_end) + cfg.gamma1 * max(cfg.k1 - k_end, 0) + cfg.gamma2 * max(cfg.k2 - k_end, 0)


def uncertainty(L: np.ndarray, beta_eta: float) -> np.ndarray:
    """η = mean_g exp(-β_η |L|): 1 for a blank map, -> 0 as every cell is decided."""
    return mean_over_cells(uncertainty_cells(L, beta_eta))


def mean_over_cells(terms: np.ndarray) -> np.ndarray:
    """terms.mean(axis=-1), the same bits (a sum, then one division), without np.mean's overhead."""
    return np.add.reduce(terms, axis=-1) / terms.shape[-1]


def uncertainty_cells(L: np.ndarray, beta_eta: float) -> np.ndarray:
    """exp(-β_η |L|) per cell, η's terms (elementwise: a cache may recompute only changed cells)."""
    return np.exp(-beta_eta * np.abs(L))


def uncertainty_reduction(eta_prev: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """r_s / β7 = (η_{k-1} - η_k) / η_{k-1}."""
    return (eta_prev - eta) / np.maximum(eta_prev, 1e-12)


def weights(cfg: Reward) -> dict[str, float]:
    """Each term's weight β."""
    return {"declare": cfg.beta1, "all_found": cfg.beta2, "missed": cfg.beta3, "dispersion": cfg.beta4, "collision": cfg.beta5, "time": cfg.beta6, "uncertainty": cfg.beta7}


def weigh(raw: dict[str, np.ndarray], cfg: Reward) -> dict[str, np.ndarray]:
    """The weighted terms; their sum is the reward."""
    w = weights(cfg)
    return {name: w[name] * raw[name] for name in TERMS}


# --- the task's per-step terms, compiled: the functions above, cell by cell and pair by pair in
# the same operations (counts are exact; each division as numpy's), without a dozen small numpy
# calls a step ---------------------------------------------------------------------------------
@numba.njit(cache=True, nogil=True)
def step_terms(raw, declare, dispersion_row, uncertainty_row, collision_row, P_prev, P, p_plus, distances, comm_radius, avoid_radius, active, eta_prev, eta):  # pragma: no cover - compiled
    """Fills raw[declare] (new_declarations), raw[dispersion_row] (dispersion),
    raw[uncertainty_row] (uncertainty_reduction) and, when no pair is closer than avoid_radius,
    raw[collision_row] with collision()'s -0.0; returns whether some pair is (then collision() is
    the caller's)."""
    n, c = P.shape
    for i in range(n):
        count = 0
        for cell in range(c):
            if P[i, cell] >= p_plus and P_prev[i, cell] < p_plus:
                count += 1
        raw[declare, i] = float(count)
    working = 0
    for j in range(n):
        if active[j]:
            working += 1
    others = working - 1
    near = False
    for i in range(n):
        close = 0
        for j in range(n):
            d = distances[i, j]
            if d <= comm_radius and active[j]:
                close += 1
            if d < avoid_radius:
                near = True
        raw[dispersion_row, i] = 1.0 if others <= 0 else 1.0 - close / others
    for i in range(n):
        floor = eta_prev[i] if not eta_prev[i] < 1e-12 else 1e-12  # np.maximum(eta_prev, 1e-12)
        raw[uncertainty_row, i] = (eta_prev[i] - eta[i]) / floor
    if not near:
        for i in range(n):
            raw[collision_row, i] = -0.0
    return near


@numba.njit(cache=True, nogil=True)
def weigh_rows(weights, raw, active):  # pragma: no cover - compiled
    """A failed AUV's column of raw zeroed (it earns nothing); the weighted terms (weights (terms,
    1) times raw) and their sum per AUV, term by term in row order as numpy's sum over axis 0."""
    terms, n = raw.shape
    weighed = np.empty((terms, n))
    reward = np.empty(n)
    for i in range(n):
        if not active[i]:
            for t in range(terms):
                raw[t, i] = 0.0
        for t in range(terms):
            weighed[t, i] = weights[t, 0] * raw[t, i]
        total = weighed[0, i]
        for t in range(1, terms):
            total += weighed[t, i]
        reward[i] = total
    return weighed, reward
