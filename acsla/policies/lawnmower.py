"""Lawnmower coverage: north-south lanes spaced by the sonar's swath at the local depth, flown
abreast by the team in boustrophedon passes (autopilot.lane_routes) under the world layer's
line-of-sight guidance, then a re-acquisition phase as a real survey flies it: an AUV whose lanes
are flown goes back to the cells its map still holds undecided, passing over each one (straight
down the terrain hides nothing), the nearest first, one AUV per cell's neighbourhood. Cells the
lanes left open (shadowed flanks, a lost AUV's lanes) are covered there."""
from __future__ import annotations

import math

import numpy as np

from acsla.autopilot import LineOfSight, lane_routes
from acsla.belief import undeclared
from acsla.policies.base import steer, towards
from acsla.scenario import Scenario
from acsla.seabed import SeabedMap
from acsla.task import CooperativeSearch, TeamView


def swath_half_width(scenario: Scenario, water_below: np.ndarray) -> np.ndarray:
    """Horizontal reach of a good look with `water_below` metres between sonar and seabed.

    A look counts as good where p_d - 0.5 keeps `lane_quality` of its value straight down, and it
    must lie within R_s, the cone and D_max.
    """
    s = scenario.sonar
    dz = np.maximum(np.asarray(water_below, dtype=float), 1e-6)
    extra = math.log(1 / scenario.planners.lane_quality) / s.k1 if s.k1 > 0 else np.inf
    good = np.minimum(s.d_min + np.sqrt(np.maximum(dz - s.d_min, 0) ** 2 + extra), s.d_max)
    reach = np.sqrt(np.maximum(good**2 - dz**2, 0))
    return np.minimum.reduce([reach, np.full_like(dz, scenario.team.sensing_radius), dz * math.tan(math.radians(s.cone_half_angle_deg))])


def lane_positions(scenario: Scenario, seabed: SeabedMap, sonar_depth: float) -> np.ndarray:
    """Lane x positions from west to east, each spaced by the narrower of the two swaths.

    A team flies its lanes abreast, so neighbouring AUVs are one lane apart: where the swath is
    wider than the communication range allows, the lanes are re-spaced evenly to at most
    scenario.lane_gap_limit (or the AUVs would never share a map), and to no more than the swaths
    allow anywhere along the way.
    """
    sx, sy = scenario.region.size
    ys = np.linspace(0, sy, 101)

    def half(x: float) -> float:  # the narrowest swath along the lane (the deepest point rules)
        depth = seabed.depth_at(np.full_like(ys, x), ys)
        return max(float(swath_half_width(scenario, depth - sonar_depth).min()), 0.5 * min(scenario.region.cell_size))

    overlap = scenario.planners.lane_overlap

    def step(x: float) -> float:  # the widest gap to the next lane that the two swaths cover
        return overlap * (half(x) + half(min(x + half(x), sx)))

    margin = scenario.team.boundary_margin
    lanes = [min(max(margin, half(0.0)), sx - margin)]
    while lanes[-1] + half(lanes[-1]) < sx and lanes[-1] < sx - margin:
        lanes.append(min(lanes[-1] + step(lanes[-1]), sx - margin))
    link = scenario.lane_gap_limit
    if len(lanes) > 1 and np.diff(lanes).max() > link:
        count = int(np.ceil((lanes[-1] - lanes[0]) / link)) + 1
        while True:  # ends: step(x) >= lane_overlap x one cell
            even = np.linspace(lanes[0], lanes[-1], count)
            if all(b - a <= step(a) + 1e-9 for a, b in zip(even[:-1], even[1:])):
                return even
            count += 1
    return np.array(lanes)


class Lawnmower:
    name = "lawnmower"

    def reset(self, task: CooperativeSearch) -> None:
        self.scenario = task.scenario
        sonar_depth = float(-task.world.physics.sonar_origins()[:, 2].mean())
        self.lanes = lane_positions(task.scenario, task.world.seabed, sonar_depth)
        m = task.scenario.mission
        self.guide = LineOfSight(lane_routes(task.scenario, self.lanes), m.lookahead, m.acceptance_radius)
        self.cell_xy = task.world.sonar.cell_xy

    def act(self, view: TeamView) -> np.ndarray:
        dpsi = self.guide.heading_change(view.positions[:, :2], view.headings)
        desired = view.headings + dpsi
        reacquiring = np.flatnonzero((self.guide.laps > 0) & view.active & self.scenario.planners.lawnmower_reacquire)
        if reacquiring.size:
            desired[reacquiring] = self._reacquire(view, reacquiring)[reacquiring]
        return steer(view, desired, self.scenario)

    def _reacquire(self, view: TeamView, auvs: np.ndarray) -> np.ndarray:
        """Headings over the nearest undecided cell of each AUV's own map (the team map's when
        its own is decided), each AUV claiming a sensing radius around its goal for itself."""
        b = self.scenario.belief
        undecided = undeclared(view.P, b.p_minus, b.p_plus)
        team = view.P[view.active].mean(axis=0)
        team_open = undeclared(team, b.p_minus, b.p_plus)
        goals = view.positions[:, :2].copy()
        claimed = np.zeros(view.P.shape[1], dtype=bool)
        for i in auvs:  # a loop over AUVs, each claiming cells for the next
            own = undecided[i] if undecided[i].any() else team_open
            open_cells = np.flatnonzero(own & ~claimed)
            if open_cells.size == 0:
                open_cells = np.flatnonzero(own)
            if open_cells.size == 0:
                goals[i] = view.positions[i, :2] + np.column_stack([np.cos(view.headings), np.sin(view.headings)])[i]
                continue
            d = np.linalg.norm(self.cell_xy[open_cells] - view.positions[i, :2], axis=1)
            goals[i] = self.cell_xy[open_cells[d.argmin()]]
            claimed |= np.linalg.norm(self.cell_xy - goals[i], axis=1) <= self.scenario.team.sensing_radius
        return towards(view, goals)
