"""Lawnmower coverage: north-south lanes spaced by the sonar's swath at the local depth, flown
abreast by the team in boustrophedon passes (autopilot.lane_routes) under the world layer's
line-of-sight guidance, then a re-acquisition phase as a real survey flies it: an AUV whose lanes
are flown goes back to the cells its map still holds undecided, passing over each one (straight
down the terrain hides nothing), the nearest first, one AUV per cell's neighbourhood. Cells the
lanes left open (shadowed flanks, a lost AUV's lanes) are covered there. With
planners.lawnmower_endgame greedy or lookahead, that planner flies the re-acquiring AUVs instead
(planning them alone, in index order: the AUVs still on their lanes take no part in its claims)."""
from __future__ import annotations

import numpy as np

from acsla.lanes import legs_ahead, reacquisition_goals, survey_guide
from acsla.policies.base import steer, towards
from acsla.policies.greedy import GreedyInformation
from acsla.policies.lookahead import LookaheadPlanner
from acsla.task import CooperativeSearch, TeamView


class Lawnmower:
    name = "lawnmower"

    def reset(self, task: CooperativeSearch) -> None:
        self.scenario = task.scenario
        self.lanes, self.guide = survey_guide(task.scenario, task.world.seabed, task.world.physics.sonar_origins(), task.scenario.planners.lawnmower_switch == "pass")
        self.cell_xy = task.world.sonar.cell_xy
        self.endgame = {"greedy": GreedyInformation, "lookahead": LookaheadPlanner}.get(task.scenario.planners.lawnmower_endgame, lambda: None)()
        if self.endgame is not None:
            self.endgame.reset(task)

    def act(self, view: TeamView) -> np.ndarray:
        dpsi = self.guide.heading_change(view.positions[:, :2], view.headings)
        desired = view.headings + dpsi
        reacquiring = np.flatnonzero((self.guide.laps > 0) & view.active & self.scenario.planners.lawnmower_reacquire)
        if reacquiring.size and self.endgame is not None:
            mask = np.zeros(len(desired), dtype=bool)
            mask[reacquiring] = True
            desired[reacquiring] = self.endgame.desired(view, mask)[reacquiring]
        elif reacquiring.size:
            desired[reacquiring] = self._reacquire(view, reacquiring)[reacquiring]
        return steer(view, desired, self.scenario)

    def _reacquire(self, view: TeamView, auvs: np.ndarray) -> np.ndarray:
        """Headings over the nearest undecided cell of each AUV's own map (the team map's when
        its own is decided), each AUV claiming a sensing radius around its goal for itself."""
        still = np.flatnonzero((self.guide.laps == 0) & view.active)
        ahead = legs_ahead(self.guide, view.positions, still) if still.size and self.scenario.planners.lawnmower_holes_early else None
        return towards(view, reacquisition_goals(self.scenario, self.cell_xy, view.P, view.positions, view.headings, view.active, auvs, ahead))
