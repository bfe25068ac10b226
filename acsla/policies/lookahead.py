"""Look-ahead planner: greedy's successor as the learners' teacher (issue #16).

What it changes against greedy (acsla/policies/greedy.py), each where greedy is weak:

- Value of looks: the expected drift of each cell's log-odds towards its truth (summed over
  looks, so a second look counts), capped at what the cell still needs to be decided (so a cell
  nearly decided is worth little), weighted by P and 1 - P; instead of the mutual information of
  the single best look.
- Two decisions: every pair of turns (K^2 sequences: a turn this step, another the next, then
  straight on over `lookahead_horizon` steps) instead of one turn then straight.
- Claims as evidence: an AUV's chosen looks reduce what the cells still need for the AUVs after
  it in the turn order, rather than removing the cells outright.
- Frontier by value per time: when no sequence is worth `lookahead_min_value`, an AUV heads for
  the open cell with the most open, unclaimed cells within `lookahead_cluster_radius` per second
  of travel, the travel timed with the turn-rate limit (travel.py); the best (AUV, goal) pair is
  assigned first, each goal claims its cluster so the next AUV picks another, and an AUV keeps
  its goal while it stays open (greedy's goals swap between AUVs from one step to the next).
- Optionally (`lookahead_team_need`), a cell's need is the largest over the AUVs within R_c,
  whose maps the look reaches this step, so an AUV also looks for its neighbours' maps.
"""
from __future__ import annotations

import numpy as np

from acsla.belief import log_odds
from acsla.policies.base import steer, towards
from acsla.policies.travel import turn_then_straight_time
from acsla.task import CooperativeSearch, TeamView


class LookaheadPlanner:
    name = "lookahead"

    def reset(self, task: CooperativeSearch) -> None:
        self.task = task
        sc = self.scenario = task.scenario
        cfg = sc.planners
        turns = np.linspace(-sc.team.max_turn, sc.team.max_turn, cfg.lookahead_candidates)
        self.first, self.second = (a.ravel() for a in np.meshgrid(turns, turns, indexing="ij"))  # (K^2,) each
        self.travel = sc.team.speed * sc.decision_period
        self.cell_xy = task.world.sonar.cell_xy
        self.size = np.asarray(sc.region.size)
        apart = np.linalg.norm(self.cell_xy[:, None] - self.cell_xy[None], axis=-1)  # (C, C) m
        self.near = apart <= max(cfg.lookahead_cluster_radius, 1e-9)  # a goal's cluster (radius 0: the cell alone)
        self.claims = apart <= max(cfg.lookahead_cluster_radius, sc.team.sensing_radius)
        self.goals: dict[int, int] = {}  # AUV -> its frontier goal cell, kept while open
        self.l_empty, self.l_target = float(log_odds(sc.belief.p_minus)), float(log_odds(sc.belief.p_plus))

    def _predicted_sonar(self, xy: np.ndarray, heading: np.ndarray, sonar: np.ndarray) -> np.ndarray:
        """(A, S, H, 3) sonar positions of A AUVs for every turn sequence over the horizon."""
        h = self.scenario.planners.lookahead_horizon
        ahead = np.hypot(sonar[:, 0] - xy[:, 0], sonar[:, 1] - xy[:, 1])[:, None, None]
        end = np.empty((len(xy), len(self.first), h))  # heading at the end of each step
        end[..., 0] = heading[:, None] + self.first
        end[..., 1:] = (end[..., 0] + self.second)[..., None]
        mid = end.copy()  # heading over each step: half-way through its turn
        mid[..., 0] -= self.first / 2
        mid[..., 1] -= self.second / 2
        px = xy[:, 0, None, None] + self.travel * np.cumsum(np.cos(mid), axis=-1) + ahead * np.cos(end)
        py = xy[:, 1, None, None] + self.travel * np.cumsum(np.sin(mid), axis=-1) + ahead * np.sin(end)
        return np.stack([px, py, np.broadcast_to(sonar[:, 2, None, None], px.shape)], axis=-1)

    def _needs(self, view: TeamView) -> tuple[np.ndarray, np.ndarray]:
        """(N, C) log-odds each AUV's map still needs to decide 'empty' and to decide 'target'
        (L = ln((1 - P) / P): empty is L >= ln(99), a target L <= -ln(99))."""
        L = view.L
        if self.scenario.planners.lookahead_team_need:  # the least decided map within R_c
            xy = view.positions[:, :2]
            near = np.linalg.norm(xy[:, None] - xy[None], axis=-1) <= self.scenario.team.communication_radius
            near &= view.active[None, :]
            np.fill_diagonal(near, True)
            low = np.where(near[..., None], L[None], np.inf).min(axis=1)
            high = np.where(near[..., None], L[None], -np.inf).max(axis=1)
        else:
            low = high = L
        return np.maximum(self.l_empty - low, 0.0), np.maximum(high - self.l_target, 0.0)

    def act(self, view: TeamView) -> np.ndarray:
        sc, cfg = self.scenario, self.scenario.planners
        n, c = view.P.shape
        s, horizon = len(self.first), cfg.lookahead_horizon
        desired = view.headings.copy()
        active = np.flatnonzero(view.active)
        if active.size == 0:
            return steer(view, desired, sc)
        need0, need1 = self._needs(view)
        claimed0, claimed1 = np.zeros(c), np.zeros(c)  # evidence AUVs earlier in the turn order will gather
        frontier: list[int] = []
        open_cells: dict[int, np.ndarray] = {}
        points = self._predicted_sonar(view.positions[active, :2], view.headings[active], view.sonars[active])  # (A, S, H, 3)
        origin, cells, p_d, p_f = self.task.expected_footprint(points.reshape(-1, 3))
        # A look's expected log-odds drift towards the truth (a KL divergence): if the cell is
        # empty, and if it holds a target. Weak, long-range looks drift little either way.
        ratio_on, ratio_off = np.log(p_d) - np.log(p_f), np.log1p(-p_d) - np.log1p(-p_f)
        towards_empty = -(p_f * ratio_on + (1 - p_f) * ratio_off)
        towards_target = p_d * ratio_on + (1 - p_d) * ratio_off
        looks = s * horizon
        bounds = np.searchsorted(origin, np.arange(len(active) + 1) * looks)
        inside = ((points[..., :2] >= 0) & (points[..., :2] <= self.size)).all(axis=(2, 3))  # (A, S)
        for a, i in enumerate(active):  # a loop over AUVs (<= 8): each claims evidence for the next
            part = slice(bounds[a], bounds[a + 1])
            index = (origin[part] - a * looks) // horizon * c + cells[part]  # (sequence, cell), flat
            e0 = np.bincount(index, towards_empty[part], minlength=s * c).reshape(s, c)
            e1 = np.bincount(index, towards_target[part], minlength=s * c).reshape(s, c)
            left0 = np.maximum(need0[i] - claimed0, 0.0)
            left1 = np.maximum(need1[i] - claimed1, 0.0)
            P = view.P[i]
            value = (1 - P) * np.minimum(e0, left0) + P * np.minimum(e1, left1)  # (S, C)
            gain = np.where(inside[a], value.sum(axis=1), -np.inf)
            choice = int(gain.argmax())
            if gain[choice] >= cfg.lookahead_min_value:
                desired[i] = view.headings[i] + self.first[choice]
                claimed0 += e0[choice]
                claimed1 += e1[choice]
                continue
            frontier.append(i)
            open_cells[i] = (left0 > 0) & (left1 > 0)  # undecided on its map, not to be settled by looks claimed above
        for i, goal in self._assign(view, frontier, open_cells).items():
            desired[i] = towards(view, np.repeat(self.cell_xy[goal][None], n, axis=0))[i]
        return steer(view, desired, sc)

    def _assign(self, view: TeamView, frontier: list[int], open_cells: dict[int, np.ndarray]) -> dict[int, int]:
        """Goals for the AUVs with nothing worth looking at nearby: an AUV keeps last step's goal
        while it is open (so goals do not swap between AUVs from step to step); the others, best
        first, take the open cell with the most open cells within the cluster radius per second
        of travel. Each goal claims the cells within R_s of it, so no two AUVs share a cluster."""
        sc = self.scenario
        taken = np.zeros(len(self.cell_xy), dtype=bool)
        goals: dict[int, int] = {}
        for i in frontier:
            g = self.goals.get(i)
            if g is not None and open_cells[i][g] and not taken[g]:
                goals[i] = g
                taken |= self.claims[g]
        rate = sc.team.max_turn / sc.decision_period
        rest = [i for i in frontier if i not in goals]
        while rest:
            best = (-np.inf, -1, -1)
            for i in rest:
                cells = np.flatnonzero(open_cells[i] & ~taken)
                if cells.size == 0:
                    continue
                value = self.near[np.ix_(cells, cells)].sum(axis=1)
                time = turn_then_straight_time(view.positions[i, :2], float(view.headings[i]), self.cell_xy[cells], sc.team.speed, rate)
                score = value / (time + sc.decision_period)
                k = int(score.argmax())
                if score[k] > best[0]:
                    best = (score[k], i, int(cells[k]))
            if best[1] < 0:
                break
            _, i, g = best
            goals[i] = g
            taken |= self.claims[g]
            rest.remove(i)
        self.goals = goals
        return goals
