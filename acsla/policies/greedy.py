"""Greedy expected-information-gain planner with a frontier fallback: the strong non-learned
reference a learned policy must beat.

Each step the AUVs plan in turn. For every candidate heading change an AUV predicts its sonar
positions over the next `greedy_horizon` steps (constant speed, the turn, then straight on), and
scores the mutual information between target presence and the predicted looks, counting each cell
once at its best look, on its own fused map, ignoring cells that AUVs earlier in the turn order
have claimed. It takes the best candidate and claims those cells. When no candidate is worth
`greedy_min_gain` nats, it heads for the nearest undecided cell nobody has claimed.
"""
from __future__ import annotations

import numpy as np

from acsla.belief import entropy, undeclared
from acsla.policies.base import heading_to, steer
from acsla.task import CooperativeSearch, TeamView


def look_information(P: np.ndarray, p_d: np.ndarray, p_f: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
    """Mutual information (nats) between θ_g and one look's outcome O; `prior` is entropy(P) when
    the caller has it (a planner gathers it from one entropy map instead of once per look)."""
    p1 = p_d * P + p_f * (1 - P)
    post1 = p_d * P / np.maximum(p1, 1e-300)
    post0 = (1 - p_d) * P / np.maximum(1 - p1, 1e-300)
    return (entropy(P) if prior is None else prior) - p1 * entropy(post1) - (1 - p1) * entropy(post0)


class GreedyInformation:
    name = "greedy"

    def reset(self, task: CooperativeSearch) -> None:
        self.task = task
        sc = task.scenario
        self.scenario = sc
        self.turns = np.linspace(-sc.team.max_turn, sc.team.max_turn, sc.planners.greedy_candidates)
        self.travel = sc.team.speed * sc.decision_period
        self.cell_xy = task.world.sonar.cell_xy
        self.size = np.asarray(sc.region.size)

    def _predicted_sonar(self, xy: np.ndarray, heading: np.ndarray, sonar: np.ndarray) -> np.ndarray:
        """(A, K, H, 3) sonar positions of A AUVs for every candidate turn over the horizon."""
        h = self.scenario.planners.greedy_horizon
        ahead = np.hypot(sonar[:, 0] - xy[:, 0], sonar[:, 1] - xy[:, 1])[:, None, None]  # the sonar sits this far ahead of the hull centre
        first = heading[:, None] + self.turns / 2  # (A, K): mid-turn heading over the first step
        then = (heading[:, None] + self.turns)[..., None]
        steps = np.arange(1, h + 1)
        dx = self.travel * (np.cos(first)[..., None] + np.cos(then) * (steps - 1))
        dy = self.travel * (np.sin(first)[..., None] + np.sin(then) * (steps - 1))
        px = xy[:, 0, None, None] + dx + ahead * np.cos(then)
        py = xy[:, 1, None, None] + dy + ahead * np.sin(then)
        return np.stack([px, py, np.broadcast_to(sonar[:, 2, None, None], px.shape)], axis=-1)

    def act(self, view: TeamView) -> np.ndarray:
        return steer(view, self.desired(view), self.scenario)

    def desired(self, view: TeamView, planning: np.ndarray | None = None) -> np.ndarray:
        """(N,) desired headings: greedy's plan for the active AUVs among `planning` (a mask;
        None: all), in index order, each claiming cells for the next; the others keep theirs."""
        sc = self.scenario
        c = view.P.shape[1]
        k, horizon = len(self.turns), sc.planners.greedy_horizon
        sonar = view.sonars
        claimed = np.zeros(c, dtype=bool)
        desired = view.headings.copy()
        undecided = undeclared(view.P, sc.belief.p_minus, sc.belief.p_plus)
        prior = entropy(view.P)  # (N, cells), gathered per look below
        active = np.flatnonzero(view.active if planning is None else view.active & planning)
        if active.size == 0:
            return desired
        # Every active AUV's predicted looks in one footprint query (claims do not change them).
        points = self._predicted_sonar(view.positions[active, :2], view.headings[active], sonar[active])  # (A, K, H, 3)
        origin, cells, p_ds, p_fs = self.task.expected_footprint(points.reshape(-1, 3))
        looks = points.shape[1] * points.shape[2]
        bounds = np.searchsorted(origin, np.arange(len(active) + 1) * looks)
        inside = ((points[..., :2] >= 0) & (points[..., :2] <= self.size)).all(axis=(2, 3))  # (A, K) turns that stay in the region
        for a, i in enumerate(active):  # a loop over AUVs (<= 32): each claims cells for the next
            part = slice(bounds[a], bounds[a + 1])
            cell, p_d, p_f = cells[part], p_ds[part], p_fs[part]
            info = np.where(claimed[cell], 0.0, look_information(view.P[i, cell], p_d, p_f, prior[i, cell]))
            best = np.zeros(k * c)  # each turn's best look per cell, on a flat index (ufunc.at is many times faster on one)
            np.maximum.at(best, (origin[part] - a * looks) // horizon * c + cell, info)
            best = best.reshape(k, c)
            gain = np.where(inside[a], best.sum(axis=1), -np.inf)
            choice = int(gain.argmax())
            if gain[choice] >= sc.planners.greedy_min_gain:
                desired[i] = view.headings[i] + self.turns[choice]
                claimed |= best[choice] > 0
                continue
            # Frontier: the nearest undecided cell that nobody has claimed.
            frontier = np.flatnonzero(undecided[i] & ~claimed)
            if frontier.size == 0:
                continue
            d = np.linalg.norm(self.cell_xy[frontier] - view.positions[i, :2], axis=1)
            goal = frontier[d.argmin()]
            desired[i] = heading_to(view, i, self.cell_xy[goal])
            claimed |= np.linalg.norm(self.cell_xy - self.cell_xy[goal], axis=1) <= sc.team.sensing_radius
        return desired
