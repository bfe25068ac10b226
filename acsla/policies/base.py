"""One interface for every searcher: the evaluator, the renderer and the training code call it.

A policy is reset with the task at the start of an episode (for the scenario and the sonar model)
and then asked, once per decision step, for one heading change per AUV given a TeamView.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from acsla.autopilot import wrap
from acsla.scenario import Scenario
from acsla.task import CooperativeSearch, TeamView


class Policy(Protocol):
    name: str

    def reset(self, task: CooperativeSearch) -> None:
        """A new episode begins."""

    def act(self, view: TeamView) -> np.ndarray:
        """(N,) heading changes in radians."""


def separated(view: TeamView, desired: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Desired headings bent away from neighbours closer than the separation radius, so the
    planners keep R_a between AUVs: a push of gain * (1 - d / radius) along the line between them."""
    cfg = scenario.planners
    xy = view.positions[:, :2]
    rel = xy[:, None, :] - xy[None, :, :]  # [i, j]: from j to i
    dist = np.linalg.norm(rel, axis=-1)
    np.fill_diagonal(dist, np.inf)
    push = np.clip(1.0 - dist / cfg.separation_radius, 0.0, None)  # a failed hull is still in the way
    away = (rel / np.maximum(dist, 1e-6)[..., None] * push[..., None]).sum(axis=1)
    vec = np.column_stack([np.cos(desired), np.sin(desired)]) + cfg.separation_gain * away
    return np.arctan2(vec[:, 1], vec[:, 0])


def steer(view: TeamView, desired: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Heading changes towards the (separated) desired headings, within ±θ_max."""
    theta = scenario.team.max_turn
    return np.clip(wrap(separated(view, desired, scenario) - view.headings), -theta, theta)


def towards(view: TeamView, points: np.ndarray) -> np.ndarray:
    """Headings from each AUV to a point each."""
    d = points - view.positions[:, :2]
    return np.arctan2(d[:, 1], d[:, 0])


def heading_to(view: TeamView, i: int, point: np.ndarray) -> float:
    """AUV i's heading to one point (towards() for one AUV, the same bits)."""
    d = point - view.positions[i, :2]
    return float(np.arctan2(d[1], d[0]))
