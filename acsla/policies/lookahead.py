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
- Courier (`lookahead_courier`): an AUV with nothing to look at and no open cell left to go for
  heads for the nearest teammate out of R_c whose map differs from its own in what it decides
  (greedy's idle AUVs fly on): under exact-once sharing the last decisions then reach every map
  sooner, and the team map is their mean.
- Optionally (`lookahead_swap_goals`), frontier goals are swapped between two AUVs while a swap
  shortens their summed travel time, so a kept goal does not stay with the farther AUV.
- Optionally (`lookahead_team_need`), a cell's need is the largest over the AUVs within R_c,
  whose maps the look reaches this step, so an AUV also looks for its neighbours' maps.
"""
from __future__ import annotations

import numpy as np

from acsla.belief import log_odds, undeclared
from acsla.policies.base import heading_to, steer
from acsla.policies.travel import swap_improved, turn_then_straight_time
from acsla.task import CooperativeSearch, TeamView


def look_drifts(p_d: np.ndarray, p_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A look's expected log-odds drift towards the truth (a KL divergence between the outcome's
    laws): if the cell is empty, and if it holds a target. Weak, long-range looks drift little."""
    ratio_on, ratio_off = np.log(p_d / p_f), np.log((1 - p_d) / (1 - p_f))  # two logs, not four
    return -(p_f * ratio_on + (1 - p_f) * ratio_off), p_d * ratio_on + (1 - p_d) * ratio_off


class LookaheadPlanner:
    name = "lookahead"

    def reset(self, task: CooperativeSearch) -> None:
        self.task = task
        sc = self.scenario = task.scenario
        cfg = sc.planners
        turns = np.linspace(-sc.team.max_turn, sc.team.max_turn, cfg.lookahead_candidates)
        self.first, self.second = (a.ravel() for a in np.meshgrid(turns, turns, indexing="ij"))  # (K^2,) each
        self.k = len(turns)  # sequences per first turn
        self.travel = sc.team.speed * sc.decision_period
        self.cell_xy = task.world.sonar.cell_xy
        self.size = np.asarray(sc.region.size)
        # A goal's cluster (radius 0: the cell alone) as a stencil of grid offsets, and the radius a
        # goal claims: O(cells) memory, where a (cells x cells) table is GBs at 100 m.
        (nx, ny), (cw, ch) = sc.region.cells, sc.region.cell_size
        radius = max(cfg.lookahead_cluster_radius, 1e-9)
        self.reach = (int(radius // ch), int(radius // cw))
        oy, ox = np.mgrid[-self.reach[0]: self.reach[0] + 1, -self.reach[1]: self.reach[1] + 1]
        keep = np.linalg.norm(np.stack([ox * cw, oy * ch], axis=-1), axis=-1) <= radius
        self.cluster = list(zip(oy[keep].tolist(), ox[keep].tolist()))
        self.grid = (ny, nx)
        self.claim_radius = max(cfg.lookahead_cluster_radius, sc.team.sensing_radius)
        self.goals: dict[int, int] = {}  # AUV -> its frontier goal cell, kept while open
        self.l_empty, self.l_target = float(log_odds(sc.belief.p_minus)), float(log_odds(sc.belief.p_plus))

    def _claimed_by(self, goal: int) -> np.ndarray:
        """The cells a frontier goal claims: within max(cluster radius, R_s) of it."""
        return np.linalg.norm(self.cell_xy - self.cell_xy[goal], axis=1) <= self.claim_radius

    def _cluster_sizes(self, cells: np.ndarray) -> np.ndarray:
        """For each of `cells`, how many of `cells` lie within the cluster radius of it (the
        stencil summed over the grid)."""
        (ny, nx), (ry, rx) = self.grid, self.reach
        padded = np.zeros((ny + 2 * ry, nx + 2 * rx), dtype=np.int64)
        padded[ry: ry + ny, rx: rx + nx].flat[cells] = 1
        counts = np.zeros((ny, nx), dtype=np.int64)
        for dy, dx in self.cluster:  # a few dozen offsets
            counts += padded[ry + dy: ry + dy + ny, rx + dx: rx + dx + nx]
        return counts.ravel()[cells]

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

    def _drifts(self, points: np.ndarray) -> tuple[np.ndarray, ...]:
        """Every distinct predicted look of `points` (A, S, H, 3) in one footprint query: per AUV,
        its K first-step looks (one per first turn, shared by that turn's K sequences: a fifth of
        the looks), then the S looks of each later step. Returns, per (look, cell) pair, the look
        within its AUV's block, the cell, the drift if empty and if a target; and the (A, H + 1)
        pair bounds of each AUV's steps."""
        a, s, h = points.shape[:3]
        k = self.k
        block = k + (h - 1) * s  # distinct looks per AUV
        distinct = np.concatenate([points[:, ::k, 0], points[:, :, 1:].transpose(0, 2, 1, 3).reshape(a, -1, 3)], axis=1)
        origin, cells, p_d, p_f = self.task.expected_footprint(distinct.reshape(-1, 3))
        towards_empty, towards_target = look_drifts(p_d, p_f)
        steps = np.concatenate([[0], k + s * np.arange(h)])  # each step's first look within a block
        bounds = np.searchsorted(origin, (np.arange(a)[:, None] * block + steps).ravel()).reshape(a, h + 1)
        return origin % block, cells, towards_empty, towards_target, bounds

    def _evidence(self, look: np.ndarray, compact: np.ndarray, weight: np.ndarray, bounds: np.ndarray, m: int) -> np.ndarray:
        """(S, m) one drift summed over each sequence's looks at each of m cells: the first step's
        sums repeated over each first turn's K sequences, then each later step's added in order
        (the same sums, bit for bit, as one bincount over the sequences' looks in step order)."""
        k, s = self.k, len(self.first)

        def sums(step: int, rows: int, first: int) -> np.ndarray:  # float even when no look of this step sees a cell
            part = slice(bounds[step], bounds[step + 1])
            return np.bincount((look[part] - first) * m + compact[part], weight[part], minlength=rows * m).astype(float, copy=False).reshape(rows, m)

        total = np.repeat(sums(0, k, 0), k, axis=0)
        for step in range(1, len(bounds) - 1):  # a loop over the horizon's later steps (<= a few)
            total += sums(step, s, k + (step - 1) * s)
        return total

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
        return steer(view, self.desired(view), self.scenario)

    def desired(self, view: TeamView, planning: np.ndarray | None = None) -> np.ndarray:
        """(N,) desired headings: the plan for the active AUVs among `planning` (a mask; None:
        all), in index order, each claiming evidence for the next; the others keep theirs."""
        sc, cfg = self.scenario, self.scenario.planners
        c = view.P.shape[1]
        desired = view.headings.copy()
        active = np.flatnonzero(view.active if planning is None else view.active & planning)
        if active.size == 0:
            return desired
        need0, need1 = self._needs(view)
        claimed0, claimed1 = np.zeros(c), np.zeros(c)  # evidence AUVs earlier in the turn order will gather
        frontier: list[int] = []
        open_cells: dict[int, np.ndarray] = {}
        points = self._predicted_sonar(view.positions[active, :2], view.headings[active], view.sonars[active])  # (A, S, H, 3)
        look, cells, towards_empty, towards_target, bounds = self._drifts(points)
        inside = ((points[..., :2] >= 0) & (points[..., :2] <= self.size)).all(axis=(2, 3))  # (A, S)
        for a, i in enumerate(active):  # a loop over AUVs (<= 32): each claims evidence for the next
            part = slice(bounds[a, 0], bounds[a, -1])
            seen = np.zeros(c, dtype=bool)  # only the cells its looks reach: a tenth to a third of the map
            seen[cells[part]] = True
            cols = np.flatnonzero(seen)
            compact = (np.cumsum(seen) - 1)[cells[part]]  # each pair's column among `cols`
            m, edges = len(cols), bounds[a] - bounds[a, 0]
            e0 = self._evidence(look[part], compact, towards_empty[part], edges, m)
            e1 = self._evidence(look[part], compact, towards_target[part], edges, m)
            left0 = np.maximum(need0[i, cols] - claimed0[cols], 0.0)
            left1 = np.maximum(need1[i, cols] - claimed1[cols], 0.0)
            P = view.P[i, cols]
            value = (1 - P) * np.minimum(e0, left0) + P * np.minimum(e1, left1)  # (S, seen cells)
            gain = np.where(inside[a], value.sum(axis=1), -np.inf)
            choice = int(gain.argmax())
            if gain[choice] >= cfg.lookahead_min_value:
                desired[i] = view.headings[i] + self.first[choice]
                claimed0[cols] += e0[choice]
                claimed1[cols] += e1[choice]
                continue
            frontier.append(i)
            # undecided on its map, not to be settled by looks claimed above
            open_cells[i] = (need0[i] > claimed0) & (need1[i] > claimed1)
        goals = self._assign(view, frontier, open_cells)
        for i, goal in goals.items():
            desired[i] = heading_to(view, i, self.cell_xy[goal])
        if cfg.lookahead_courier:
            for i, mate in self._couriers(view, [i for i in frontier if i not in goals]).items():
                desired[i] = heading_to(view, i, view.positions[mate, :2])
        return desired

    def _couriers(self, view: TeamView, idle: list[int]) -> dict[int, int]:
        """For AUVs with nothing left to look at: the nearest working teammate (by travel time) out
        of communication range whose map decides some cell its own leaves open, or the reverse, so
        that the last decisions travel to every map instead of being looked for again."""
        sc, b = self.scenario, self.scenario.belief
        if not idle:
            return {}
        decided = ~undeclared(view.P, b.p_minus, b.p_plus)  # (N, C)
        xy = view.positions[:, :2]
        rate = sc.team.max_turn / sc.decision_period
        out: dict[int, int] = {}
        for i in idle:
            far = np.linalg.norm(xy - xy[i], axis=1) > sc.team.communication_radius
            mates = np.flatnonzero(far & view.active & (decided != decided[i]).any(axis=1))
            if mates.size:
                time = turn_then_straight_time(xy[i], float(view.headings[i]), xy[mates], sc.team.speed, rate)
                out[i] = int(mates[time.argmin()])
        return out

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
                taken |= self._claimed_by(g)
        rate = sc.team.max_turn / sc.decision_period
        rest = [i for i in frontier if i not in goals]
        while rest:
            best = (-np.inf, -1, -1)
            for i in rest:
                cells = np.flatnonzero(open_cells[i] & ~taken)
                if cells.size == 0:
                    continue
                value = self._cluster_sizes(cells)
                time = turn_then_straight_time(view.positions[i, :2], float(view.headings[i]), self.cell_xy[cells], sc.team.speed, rate)
                score = value / (time + sc.decision_period)
                k = int(score.argmax())
                if score[k] > best[0]:
                    best = (score[k], i, int(cells[k]))
            if best[1] < 0:
                break
            _, i, g = best
            goals[i] = g
            taken |= self._claimed_by(g)
            rest.remove(i)
        if sc.planners.lookahead_swap_goals and len(goals) > 1:  # kept goals may have fallen to the wrong AUV
            auvs, cells = list(goals), np.array(list(goals.values()))
            times = np.array([turn_then_straight_time(view.positions[i, :2], float(view.headings[i]), self.cell_xy[cells], sc.team.speed, rate) for i in auvs])
            allowed = np.array([open_cells[i][cells] for i in auvs])
            goals = dict(zip(auvs, cells[swap_improved(times, allowed)].tolist()))
        self.goals = goals
        return goals
