"""SPEC §6's reward terms, each a pure function of arrays so it can be checked by hand.

Shapes: P and L are (N, C) per-AUV maps, positions (N, 2); every term returns (N,).
"""
from __future__ import annotations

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
