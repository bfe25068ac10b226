"""One world in motion: physics + autopilot + sonar, advanced one decision step at a time.

This is the physical layer's face to the search layer above it: `reset` starts an episode
(AUV starts, target cells), `step(heading_change)` flies one decision period and returns the
sonar's observations. Randomness comes from three numpy Generators spawned from one seed: the
episode layout (targets, start jitter), the sonar's outcome draws, and message losses. So the
same seed gives the same episode bit for bit, and the next episode's layout does not depend on
how many looks the previous one took.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from acsla.autopilot import Autopilot
from acsla.grid import cells_clear_of
from acsla.scenario import Scenario, load_scenario, start_positions
from acsla.seabed import SeabedMap
from acsla.sonar import Sonar, SonarScan
from acsla.world import WorldPhysics, make_physics


class World:
    def __init__(self, scenario: Scenario | str = "paper", seed: int | None = None):
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.seabed = SeabedMap.from_scenario(self.scenario)
        self.physics: WorldPhysics = make_physics(self.scenario)
        self.autopilot = Autopilot(self.scenario, self.physics)
        self.physics.controller = self.autopilot
        self.sonar = Sonar(self.scenario, self.physics, self.seabed)
        self.seed(self.scenario.seed if seed is None else seed)
        self.free_cells = cells_clear_of(self.scenario.region, tuple(self.scenario.obstacles))
        self.step_count = 0
        self.reset()

    def seed(self, seed: int) -> None:
        """Restart the three random streams (layout, sensing, communication) from one seed."""
        layout, sensing, comms = np.random.SeedSequence(seed).spawn(3)
        self.layout_rng = np.random.default_rng(layout)
        self.sensing_rng = np.random.default_rng(sensing)
        self.comms_rng = np.random.default_rng(comms)

    @property
    def num_auvs(self) -> int:
        return self.physics.num_auvs

    def reset(self, seed: int | None = None) -> None:
        """New episode: hulls at rest at their starts, targets on fresh random cells."""
        if seed is not None:
            self.seed(seed)
        team = self.scenario.team
        physics = self.physics
        with physics.reset_context():
            xy = start_positions(self.scenario)
            if team.start.jitter > 0:  # the scenario checked that the worst case stays valid
                xy = xy + self.layout_rng.uniform(-team.start.jitter, team.start.jitter, xy.shape)
            physics.place_auvs(xy, team.depth, np.full(team.num_auvs, np.radians(team.start.heading_deg)))
            cells = np.sort(self.layout_rng.choice(self.free_cells, size=self.scenario.targets.count, replace=False))
            centres = self.sonar.cell_xy[cells]
            floor = self.seabed.floor_z(centres[:, 0], centres[:, 1])
            physics.place_targets(np.column_stack([centres, floor + physics.target_half_height]))
        self.sonar.set_targets(cells)
        physics.reset_control_phase()
        self.autopilot.reset()
        self.step_count = 0

    @property
    def target_cells(self) -> np.ndarray:
        return self.sonar.target_cells

    def begin_step(self, heading_change: np.ndarray) -> np.ndarray:
        """Set this decision step's headings (the physics steps follow); returns the Δψ applied."""
        return self.autopilot.command(heading_change)

    def end_step(self) -> SonarScan:
        """Close a decision step whose physics has run: count it and take the sonar scan."""
        self.step_count += 1
        return self.scan()

    def run_physics(self, pauses: int = 1, on_pause: Callable[[], None] | None = None) -> None:
        """The decision period's physics steps; with `on_pause`, split into `pauses` equal runs with
        the callback after each (a video writes its frames there)."""
        substeps = self.scenario.physics.substeps
        if pauses <= 1:  # the usual call: the split below is [substeps]
            if substeps:
                self.physics.step(substeps)
                if on_pause is not None:
                    on_pause()
            return
        for n in np.diff(np.linspace(0, substeps, max(pauses, 1) + 1).round().astype(int)):
            if n:
                self.physics.step(int(n))
                if on_pause is not None:
                    on_pause()

    def advance(self, heading_change: np.ndarray, pauses: int = 1, on_pause: Callable[[], None] | None = None) -> np.ndarray:
        """Fly one decision period with these heading changes (no scan); returns the Δψ applied."""
        applied = self.begin_step(heading_change)
        self.run_physics(pauses, on_pause)
        self.step_count += 1
        return applied

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: AUVs still working. A failed AUV stops sensing and holds still at depth."""
        return self.autopilot.active

    def fail(self, auv: int) -> None:
        self.autopilot.active[auv] = False

    def scan(self) -> SonarScan:
        return self.sonar.scan(self.sensing_rng, self.active)

    def step(self, heading_change: np.ndarray) -> SonarScan:
        """One decision step: physics substeps with the autopilot, then one sonar scan."""
        self.advance(heading_change)
        return self.scan()
