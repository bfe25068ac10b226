"""The scenario: every parameter of the world (SPEC §1–2), loaded from YAML and validated once.

`load_scenario("paper")` reads the shipped default, a path reads a user's file, and keyword
overrides change single fields (`num_auvs=3`, `sonar__d_max=20`, or `{"sonar.d_max": 20}`).
A bad value raises ConfigError whose message is one line naming the field and the rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from acsla import paths
from acsla.config import ConfigError, apply_overrides, build, read_yaml, require_positive, to_dict

# The survey route's fields (Observation.route*) belong to a trained policy, not to the world: a
# policy flies with the values it was trained with (acsla.searchers.scenario_for), and no baseline
# reads them, so a results folder does not compare them.
ROUTE_FIELDS = ("route", "route_length", "route_width", "route_fade", "route_switch", "route_endgame")
ROUTE_SWITCHES = ("reach", "pass")
ROUTE_ENDGAMES = ("none", "reacquire")
LANE_ENDGAMES = ("nearest", "greedy", "lookahead")  # planners.lawnmower_endgame: the nearest undecided cell (acsla.lanes.reacquisition_goals), or that planner's plan
LANE_GATHERS = ("none", "meet", "owners", "meet_owners")  # planners.lawnmower_gather: how the re-acquiring AUVs bring their maps together once every lane is flown (acsla.lanes.reacquisition_goals)
LANE_SPLITS = ("none", "rows")  # planners.lane_split: one lane per AUV and pass (autopilot.lane_routes), or acsla.lane_split's
MAX_AUVS = 32  # a 100 m region with 32 AUVs is a real survey
HULL_DRAFT = 0.25  # m the hull, its fins and sonar reach below the hull centre (models/auv; tested)
HULL_MAX_TURN_RATE_DEG = 32.0  # deg/s the hull sustains at its 40 N·m yaw limit (models/auv; tested)


def _inside(prefix: str, name: str, value: float, low: float, high: float) -> None:
    """The open interval (low, high)."""
    if not low < value < high:
        raise ConfigError(f"{prefix}.{name}", f"must be in ({low:g}, {high:g}), got {value}")


_positive = require_positive


@dataclass(frozen=True)
class Region:
    size: tuple[float, float] = (25.0, 25.0)  # m, x by y; the region is [0, size_x] x [0, size_y]
    cells: tuple[int, int] = (25, 25)  # grid cells along x and y

    def check(self, prefix: str) -> None:
        _positive(prefix, size_x=self.size[0], size_y=self.size[1])
        if min(self.cells) < 1:
            raise ConfigError(f"{prefix}.cells", f"must be >= 1 along each axis, got {list(self.cells)}")

    @property
    def cell_size(self) -> tuple[float, float]:
        return self.size[0] / self.cells[0], self.size[1] / self.cells[1]

    @property
    def num_cells(self) -> int:
        return self.cells[0] * self.cells[1]


@dataclass(frozen=True)
class Seabed:
    # .npy array of depths (m, positive down) or an image (bright = shallow); row 0 is y = 0 for
    # arrays and the top (y = max) for images. Relative paths: the scenario's folder, then assets/.
    heightmap: str = "seabed/slope_ridges.npy"
    depth_range: tuple[float, float] | None = (5.0, 15.0)  # rescale to [shallowest, deepest]; null: as given
    clearance: float = 1.0  # m of water required between a hull and the seabed or a rock top

    def check(self, prefix: str) -> None:
        if self.depth_range is not None and not 0 < self.depth_range[0] < self.depth_range[1]:
            raise ConfigError(f"{prefix}.depth_range", f"must be [shallow, deep] with 0 < shallow < deep, got {list(self.depth_range)}")
        if self.clearance < 0:
            raise ConfigError(f"{prefix}.clearance", f"must be >= 0, got {self.clearance}")


@dataclass(frozen=True)
class Obstacle:
    x: float
    y: float
    radius: float  # m, horizontal semi-axis of the rock
    height: float  # m, how far the rock rises above the seabed at (x, y)

    def check(self, prefix: str) -> None:
        _positive(prefix, radius=self.radius, height=self.height)


@dataclass(frozen=True)
class Targets:
    count: int = 3
    half_size: tuple[float, float, float] = (0.3, 0.3, 0.15)  # m, box half-extents of a target

    def check(self, prefix: str) -> None:
        if self.count < 0:
            raise ConfigError(f"{prefix}.count", f"must be >= 0, got {self.count}")
        _positive(prefix, half_size=min(self.half_size))


@dataclass(frozen=True)
class Start:
    positions: list[tuple[float, float]] | None = None  # explicit [x, y] per AUV; else a cluster:
    centre: tuple[float, float] = (6.0, 6.0)  # m, centre of the starting cluster (a square grid)
    spacing: float = 2.5  # m between neighbours in the cluster
    heading_deg: float = 45.0  # initial heading of every AUV (0 = +x, counter-clockwise)
    jitter: float = 0.0  # m, uniform random offset per axis per episode (seeded)
    within_communication: bool = True  # require every pair to start within R_c (SPEC §1)

    def check(self, prefix: str) -> None:
        _positive(prefix, spacing=self.spacing)
        if self.jitter < 0:
            raise ConfigError(f"{prefix}.jitter", f"must be >= 0, got {self.jitter}")


@dataclass(frozen=True)
class Team:
    num_auvs: int = 4
    start: Start = field(default_factory=Start)
    speed: float = 0.5  # m/s, cruise speed u
    max_turn_deg: float = 30.0  # theta_max per decision step
    depth: float = 2.0  # m below the surface, h
    sensing_radius: float = 6.0  # R_s, m
    communication_radius: float = 8.0  # R_c, m
    avoidance_radius: float = 2.0  # R_a, m
    boundary_margin: float = 3.0  # m; nearer the edge than this, headings that leave are turned back

    def check(self, prefix: str) -> None:
        if not 1 <= self.num_auvs <= MAX_AUVS:
            raise ConfigError(f"{prefix}.num_auvs", f"must be between 1 and {MAX_AUVS}, got {self.num_auvs}")
        _positive(
            prefix,
            speed=self.speed,
            depth=self.depth,
            sensing_radius=self.sensing_radius,
            communication_radius=self.communication_radius,
            avoidance_radius=self.avoidance_radius,
            boundary_margin=self.boundary_margin,
        )
        if not 0 < self.max_turn_deg <= 180:
            raise ConfigError(f"{prefix}.max_turn_deg", f"must be in (0, 180], got {self.max_turn_deg}")

    @property
    def max_turn(self) -> float:
        return math.radians(self.max_turn_deg)


@dataclass(frozen=True)
class Sonar:
    d_min: float = 4.0  # m; closer than this the sonar is at its best
    d_max: float = 15.0  # m; farther than this it sees nothing
    k1: float = 0.01  # fall-off of p_d with range, 1/m^2
    k2: float = 0.01  # rise of p_f with range, 1/m^2
    p_d_best: float = 0.95
    p_f_best: float = 0.05
    cone_half_angle_deg: float = 60.0  # from straight down
    occlusion_tolerance: float = 0.05  # m; a hit this much short of the cell's seabed point is occlusion

    def check(self, prefix: str) -> None:
        _positive(prefix, d_min=self.d_min, occlusion_tolerance=self.occlusion_tolerance)
        if not self.d_max > self.d_min:
            raise ConfigError(f"{prefix}.d_max", f"must be > d_min ({self.d_min}), got {self.d_max}")
        if self.k1 < 0 or self.k2 < 0:
            raise ConfigError(f"{prefix}.k1" if self.k1 < 0 else f"{prefix}.k2", "must be >= 0")
        _inside(prefix, "p_d_best", self.p_d_best, 0.5, 1)
        _inside(prefix, "p_f_best", self.p_f_best, 0, 0.5)
        _inside(prefix, "cone_half_angle_deg", self.cone_half_angle_deg, 0, 90)


# Named physics settings. `reference` is the setting every figure before 2026-12-17 came from:
# implicitfast at 10 ms, the yaw servo MuJoCo's clamped velocity servo. `fast` (the default) flies
# the same hull (same MJCF, same fluid model, same servo gains and torque limit) with the Euler
# integrator at 20 ms: the yaw servo is split into implicit joint damping plus a motor, switched to
# the torque limit where the velocity servo would clamp (world.py _split_yaw_servo), and armature on
# roll and pitch keeps their light, heavily fluid-damped modes stable under explicit fluid forces.
# `fine` is `reference` at 5 ms, the converged vehicle the fidelity tests compare with: at 10 ms the
# reference's light roll mode can go unstable in a diving turn (a hull rolled far over), which
# neither `fine` nor `fast` does. A scenario names a preset (physics.preset); fields it also
# gives explicitly override the preset's.
PHYSICS_PRESETS: dict[str, dict[str, Any]] = {
    "reference": {"integrator": "implicitfast", "yaw_servo": "velocity", "timestep": 0.01, "substeps": 100, "control_every": 10, "roll_armature": 0.0, "pitch_armature": 0.0},
    "fine": {"integrator": "implicitfast", "yaw_servo": "velocity", "timestep": 0.005, "substeps": 200, "control_every": 20, "roll_armature": 0.0, "pitch_armature": 0.0},
    "fast": {"integrator": "euler", "yaw_servo": "split", "timestep": 0.02, "substeps": 50, "control_every": 5, "roll_armature": 1.5, "pitch_armature": 1.0},
}
INTEGRATORS = ("implicitfast", "euler")
# Euler steps the fluid forces explicitly; their stiffest (heave and roll) grow with speed and go
# unstable near 0.028 m of travel per step (1.4 m/s at 20 ms): keep a margin below that.
EULER_MAX_STRIDE = 0.02  # m
YAW_SERVOS = ("velocity", "split")


@dataclass(frozen=True)
class Physics:
    preset: str = "fast"  # which of PHYSICS_PRESETS the fields below came from (recorded, not re-applied)
    integrator: str = "euler"  # MuJoCo integrator: implicitfast or euler
    yaw_servo: str = "split"  # velocity: MuJoCo's clamped velocity servo; split: the same servo as implicit damping + motor (see world.py)
    timestep: float = 0.02  # s, MuJoCo step
    substeps: int = 50  # MuJoCo steps per decision step (decision period = timestep * substeps)
    control_every: int = 5  # MuJoCo steps between autopilot updates
    roll_armature: float = 1.5  # kg m^2 added to each hull's roll dof (numerical: slows a mode far faster than a decision step)
    pitch_armature: float = 1.0  # kg m^2 added to each hull's pitch dof
    water_density: float = 1025.0  # kg/m^3
    water_viscosity: float = 0.0009  # MuJoCo's viscosity (Stokes term)

    def check(self, prefix: str) -> None:
        if self.preset not in PHYSICS_PRESETS:
            raise ConfigError(f"{prefix}.preset", f"must be one of {', '.join(PHYSICS_PRESETS)}, got {self.preset!r}")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"{prefix}.integrator", f"must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")
        if self.yaw_servo not in YAW_SERVOS:
            raise ConfigError(f"{prefix}.yaw_servo", f"must be one of {', '.join(YAW_SERVOS)}, got {self.yaw_servo!r}")
        if self.integrator == "euler" and self.yaw_servo == "velocity":
            raise ConfigError(f"{prefix}.yaw_servo", "velocity needs integrator implicitfast: Euler treats the stiff servo gain explicitly and goes unstable; use split")
        _positive(prefix, timestep=self.timestep, water_density=self.water_density)
        if self.water_viscosity < 0:
            raise ConfigError(f"{prefix}.water_viscosity", f"must be >= 0, got {self.water_viscosity}")
        for name in ("roll_armature", "pitch_armature"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{prefix}.{name}", f"must be >= 0, got {getattr(self, name)}")
        for name in ("substeps", "control_every"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{prefix}.{name}", f"must be >= 1, got {getattr(self, name)}")
        if self.substeps % self.control_every:
            raise ConfigError(f"{prefix}.control_every", f"must divide substeps ({self.substeps}), got {self.control_every}")

    @property
    def decision_period(self) -> float:
        return self.timestep * self.substeps


@dataclass(frozen=True)
class Autopilot:
    depth_gain: float = 0.5  # 1/s: commanded heave rate per metre of depth error
    max_heave_rate: float = 0.3  # m/s
    depth_hold: bool = True  # off: the heave servo holds zero vertical speed command only via buoyancy

    def check(self, prefix: str) -> None:
        _positive(prefix, depth_gain=self.depth_gain, max_heave_rate=self.max_heave_rate)


@dataclass(frozen=True)
class Mission:
    # Waypoints per AUV ([[x, y], ...] each); null: lanes across the region split among the AUVs.
    waypoints: list[list[tuple[float, float]]] | None = None
    lane_spacing: float = 5.0  # m between lanes of the default pattern (with 2+ AUVs at most planners.lane_overlap x R_c)
    acceptance_radius: float = 1.0  # m; a waypoint this close counts as reached
    lookahead: float = 2.0  # m, line-of-sight look-ahead distance

    def check(self, prefix: str) -> None:
        _positive(prefix, lane_spacing=self.lane_spacing, acceptance_radius=self.acceptance_radius, lookahead=self.lookahead)
        for i, route in enumerate(self.waypoints or []):
            if not route:
                raise ConfigError(f"{prefix}.waypoints[{i}]", "must hold at least one [x, y] waypoint")


ROCK_CELLS = ("empty", "prior")


@dataclass(frozen=True)
class Belief:
    prior: float = 0.5  # P_{g,0}
    p_plus: float = 0.99  # declared a target above this
    p_minus: float = 0.01  # declared empty below this
    l_max: float = 9.210340371976184  # |log-odds| clamp, ln 1e4: a belief can always be revised
    # Cells whose centre a rock covers: "empty" starts them decided empty (log-odds l_max), since
    # the rocks are charted and no target is ever placed under one; "prior" gives them P_{g,0} like
    # any cell (no sonar sees under a rock, so they are never decided and no episode ends).
    rock_cells: str = "empty"

    def check(self, prefix: str) -> None:
        _inside(prefix, "prior", self.prior, 0, 1)
        if self.rock_cells not in ROCK_CELLS:
            raise ConfigError(f"{prefix}.rock_cells", f"must be one of {', '.join(ROCK_CELLS)}, got {self.rock_cells!r}")
        _inside(prefix, "p_plus", self.p_plus, 0.5, 1)
        _inside(prefix, "p_minus", self.p_minus, 0, 0.5)
        _positive(prefix, l_max=self.l_max)
        edge = math.log((1 - self.p_plus) / self.p_plus)
        if self.l_max <= abs(edge) or self.l_max <= abs(math.log((1 - self.p_minus) / self.p_minus)):
            raise ConfigError(f"{prefix}.l_max", f"must exceed the thresholds' log-odds ({abs(edge):.3f}) or nothing can be declared, got {self.l_max}")


@dataclass(frozen=True)
class Dropout:
    auv: int  # which AUV fails
    step: int  # from this decision step on it neither senses, moves nor communicates

    def check(self, prefix: str) -> None:
        if self.auv < 0 or self.step < 0:
            raise ConfigError(prefix, f"auv and step must be >= 0, got auv={self.auv}, step={self.step}")


@dataclass(frozen=True)
class Fusion:
    mode: str = "consensus"  # consensus (the paper's formulas 13-14) or exact_once
    link_loss: float = 0.0  # probability that one message (one directed link, one step) is lost
    dropouts: list[Dropout] = field(default_factory=list)

    def check(self, prefix: str) -> None:
        if self.mode not in ("consensus", "exact_once"):
            raise ConfigError(f"{prefix}.mode", f"must be consensus or exact_once, got {self.mode!r}")
        if not 0 <= self.link_loss < 1:
            raise ConfigError(f"{prefix}.link_loss", f"must be in [0, 1), got {self.link_loss}")


@dataclass(frozen=True)
class Episode:
    k_max: int = 1000  # decision steps before the episode is truncated

    def check(self, prefix: str) -> None:
        if self.k_max < 1:
            raise ConfigError(f"{prefix}.k_max", f"must be >= 1, got {self.k_max}")


@dataclass(frozen=True)
class Reward:
    """SPEC §6's weights; every term is also reported separately."""

    beta1: float = 1.0  # per new declaration (r_t1)
    beta2: float = 2.0  # per declared true target at the end, when all were found (r_t2)
    beta3: float = 2.0  # per missed target at the end (r_t3, negative)
    beta4: float = 0.05  # dispersion, per step, times (1 - share of others within R_c)
    beta5: float = 0.5  # collision, times the sum of 1/d^2 over AUVs closer than R_a
    beta6: float = 0.01  # time bonus at the end, per step saved
    beta7: float = 5.0  # uncertainty reduction, relative, per step
    gamma1: float = 0.5  # extra time bonus per step finished before k1
    gamma2: float = 0.25  # extra time bonus per step finished before k2
    k1: int = 200
    k2: int = 400
    beta_eta: float = 0.5  # eta = mean exp(-beta_eta |L|)
    # m; closer pairs count as this close in the collision term. Hulls pass through each other in
    # the simulation, and formula 27's 1/d^2 is unbounded: without a floor one near pass can cost
    # more than a whole search earns.
    collision_floor: float = 0.5
    # Whose evidence r_s credits: "team" (SPEC §6: the change of the AUV's fused map, the
    # teammates' shared looks included) or "own" (beyond the paper: only the change its own scan
    # made, a difference reward that does not pay an AUV for what the others found).
    credit: str = "team"

    def check(self, prefix: str) -> None:
        if self.credit not in CREDITS:
            raise ConfigError(f"{prefix}.credit", f"must be one of {', '.join(CREDITS)}, got {self.credit!r}")
        for name in ("beta1", "beta2", "beta3", "beta4", "beta5", "beta6", "beta7", "gamma1", "gamma2"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{prefix}.{name}", f"must be >= 0 (the signs are in the formulas), got {getattr(self, name)}")
        if not 0 < self.k1 < self.k2:
            raise ConfigError(f"{prefix}.k1", f"must satisfy 0 < k1 < k2 ({self.k2}), got {self.k1}")
        _positive(prefix, beta_eta=self.beta_eta, collision_floor=self.collision_floor)


CREDITS = ("team", "own")


@dataclass(frozen=True)
class Observation:
    position_sigma: float = 1.0  # cells, width of the own-position bump
    neighbour_sigma: float = 1.0  # cells, width of each neighbour's bump on the cooperation map
    # The egocentric view (beyond the paper): the map's uncertainty, the region's extent and the
    # heard teammates, centred on the AUV and turned to its heading, so "what lies ahead" is the
    # same pattern wherever the AUV is.
    ego_cells: int = 25  # the view is ego_cells x ego_cells
    ego_resolution: float = 2.0  # m per view cell (25 x 2 m sees the whole 25 m region from anywhere)
    # The survey plan as a fifth egocentric channel (beyond the paper; false: the four channels):
    # the next route_length metres of the AUV's own lawnmower lanes (acsla/lanes.py) from the point
    # its line-of-sight guidance aims at, a line route_width m wide (Gaussian sigma) fading by
    # route_fade along it, so the direction of travel shows; empty once its lanes are flown (when
    # planners.lawnmower_reacquire). A reactive policy then knows its lane and where along the
    # route it is, which the map alone does not tell.
    route: bool = False
    route_length: float = 12.0  # m of route shown ahead of the aim point
    route_width: float = 1.0  # m, the line's Gaussian sigma
    route_fade: float = 0.7  # the line's value falls from 1 at the aim point to 1 - route_fade at route_length
    # When the shown route moves on to its next waypoint: reach (within mission.acceptance_radius,
    # as the lawnmower's guide) or pass (also once the AUV is less than that short of it along the
    # leg, however far to the side: a policy that cuts a lane's corner is not sent back to it).
    route_switch: str = "reach"
    # Once an AUV's lanes are flown (planners.lawnmower_reacquire): none, the route is empty (the
    # map alone guides the endgame); reacquire, a line from the AUV to the cell the lawnmower's
    # re-acquisition would go for (acsla.lanes.reacquisition_goals), re-chosen every step.
    route_endgame: str = "none"

    def check(self, prefix: str) -> None:
        _positive(prefix, position_sigma=self.position_sigma, neighbour_sigma=self.neighbour_sigma, ego_cells=self.ego_cells, ego_resolution=self.ego_resolution, route_length=self.route_length, route_width=self.route_width)
        if not 0 <= self.route_fade < 1:
            raise ConfigError(f"{prefix}.route_fade", f"must be in [0, 1), got {self.route_fade}")
        if self.route_switch not in ROUTE_SWITCHES:
            raise ConfigError(f"{prefix}.route_switch", f"must be one of {', '.join(ROUTE_SWITCHES)}, got {self.route_switch!r}")
        if self.route_endgame not in ROUTE_ENDGAMES:
            raise ConfigError(f"{prefix}.route_endgame", f"must be one of {', '.join(ROUTE_ENDGAMES)}, got {self.route_endgame!r}")


@dataclass(frozen=True)
class Planners:
    """Parameters of the classic planners (acsla/policies)."""

    separation_radius: float = 3.0  # m; closer neighbours push an AUV's desired heading away
    separation_gain: float = 2.0  # strength of that push against a unit desired heading
    random_turn_probability: float = 0.1  # random search: chance per step of picking a new heading
    lane_quality: float = 0.8  # lawnmower: the swath is where p_d - 0.5 is at least this share of its value straight down
    lane_overlap: float = 0.9  # lawnmower: lane spacing = overlap x (sum of the two half-swaths), at most overlap x R_c
    lawnmower_reacquire: bool = True  # lawnmower: once its lanes are flown an AUV goes over the cells still undecided (false: flies its lanes again, as before)
    lawnmower_endgame: str = "nearest"  # lawnmower, once an AUV's lanes are flown (lawnmower_reacquire): nearest, over the nearest undecided cell; greedy or lookahead, that planner's plan for the AUVs re-acquiring (the others fly their lanes)
    lawnmower_holes_first: bool = False  # lawnmower and observation.route_endgame: once every lane is flown, the cells no working map has decided each get the nearest AUV first (acsla.lanes.reacquisition_goals); false: every AUV takes the nearest cell its own map leaves open
    lawnmower_holes_early: bool = False  # with lawnmower_holes_first, while lanes are still flown: the holes farther than R_s from every lane leg still ahead already go to the AUVs whose lanes are flown (false: holes wait for every lane)
    lawnmower_gather: str = "none"  # lawnmower and observation.route_endgame, once every lane is flown: none, each AUV to its nearest open cell (as before); meet, while more cells than a sensing disc holds are open on the team map but decided on some map and the AUVs without a hole are not one R_c network, those head for their centroid; owners, each AUV first to the nearest cell its own map keeps open on the team map (the highest map on a mean below one half, the lowest above); meet_owners, both (acsla.lanes.reacquisition_goals)
    lawnmower_switch: str = "reach"  # lawnmower: its guide moves on at a waypoint reached, or also once passed along the leg (pass; observation.route_switch)
    lane_split: str = "none"  # lawnmower and observation.route: none, one lane per AUV and pass (a crowded team's lanes re-spaced to one per AUV); rows, the leftover lanes cut along their length among the team (acsla/lane_split.py)
    coverage_arrive: float = 1.0  # m; coverage control: closer to the centroid than this, aim past it
    greedy_horizon: int = 3  # decision steps looked ahead per candidate turn
    greedy_candidates: int = 7  # evenly spaced heading changes in [-theta_max, theta_max]
    greedy_min_gain: float = 0.05  # nats; below this the greedy planner heads for the frontier
    lookahead_horizon: int = 4  # look-ahead planner: decision steps looked ahead per turn sequence (a turn, a second turn, then straight on); >= 2
    lookahead_candidates: int = 7  # evenly spaced heading changes in [-theta_max, theta_max] at each of its two decisions (K^2 sequences)
    lookahead_min_value: float = 1.0  # log-odds (summed over cells, capped at what each needs); below this it heads for the frontier
    lookahead_cluster_radius: float = 3.0  # m; a frontier goal is worth the open cells this close to it (0: every goal worth 1, nearest by travel time)
    lookahead_team_need: bool = False  # a cell needs what the least decided map within R_c needs (true), or what the AUV's own map needs (false)
    lookahead_swap_goals: bool = False  # frontier goals swapped between AUVs while a swap shortens their summed travel time
    lookahead_courier: bool = True  # an AUV with nothing to look at heads for the nearest teammate out of R_c whose decisions differ from its own (false: flies on, as before)

    def check(self, prefix: str) -> None:
        _positive(prefix, separation_radius=self.separation_radius, lane_overlap=self.lane_overlap, coverage_arrive=self.coverage_arrive)
        if self.separation_gain < 0 or self.greedy_min_gain < 0:
            raise ConfigError(f"{prefix}.separation_gain" if self.separation_gain < 0 else f"{prefix}.greedy_min_gain", "must be >= 0")
        if not 0 <= self.random_turn_probability <= 1:
            raise ConfigError(f"{prefix}.random_turn_probability", f"must be in [0, 1], got {self.random_turn_probability}")
        if self.lawnmower_switch not in ROUTE_SWITCHES:
            raise ConfigError(f"{prefix}.lawnmower_switch", f"must be one of {', '.join(ROUTE_SWITCHES)}, got {self.lawnmower_switch!r}")
        if self.lawnmower_endgame not in LANE_ENDGAMES:
            raise ConfigError(f"{prefix}.lawnmower_endgame", f"must be one of {', '.join(LANE_ENDGAMES)}, got {self.lawnmower_endgame!r}")
        if self.lawnmower_holes_early and not self.lawnmower_holes_first:
            raise ConfigError(f"{prefix}.lawnmower_holes_early", "needs lawnmower_holes_first (it sends the holes early, which only holes first sends at all)")
        if self.lawnmower_gather not in LANE_GATHERS:
            raise ConfigError(f"{prefix}.lawnmower_gather", f"must be one of {', '.join(LANE_GATHERS)}, got {self.lawnmower_gather!r}")
        if self.lane_split not in LANE_SPLITS:
            raise ConfigError(f"{prefix}.lane_split", f"must be one of {', '.join(LANE_SPLITS)}, got {self.lane_split!r}")
        if not 0 < self.lane_quality <= 1:
            raise ConfigError(f"{prefix}.lane_quality", f"must be in (0, 1], got {self.lane_quality}")
        if self.greedy_horizon < 1 or self.greedy_candidates < 2:
            raise ConfigError(f"{prefix}.greedy_horizon", "greedy_horizon must be >= 1 and greedy_candidates >= 2")
        if self.lookahead_horizon < 2:
            raise ConfigError(f"{prefix}.lookahead_horizon", f"must be >= 2 (two decisions), got {self.lookahead_horizon}")
        if self.lookahead_candidates < 2:
            raise ConfigError(f"{prefix}.lookahead_candidates", f"must be >= 2, got {self.lookahead_candidates}")
        if self.lookahead_min_value < 0 or self.lookahead_cluster_radius < 0:
            raise ConfigError(f"{prefix}.lookahead_min_value" if self.lookahead_min_value < 0 else f"{prefix}.lookahead_cluster_radius", "must be >= 0")


@dataclass(frozen=True)
class Scenario:
    name: str = "custom"
    seed: int = 0
    region: Region = field(default_factory=Region)
    seabed: Seabed = field(default_factory=Seabed)
    obstacles: list[Obstacle] = field(default_factory=list)
    targets: Targets = field(default_factory=Targets)
    team: Team = field(default_factory=Team)
    sonar: Sonar = field(default_factory=Sonar)
    physics: Physics = field(default_factory=Physics)
    autopilot: Autopilot = field(default_factory=Autopilot)
    mission: Mission = field(default_factory=Mission)
    belief: Belief = field(default_factory=Belief)
    fusion: Fusion = field(default_factory=Fusion)
    episode: Episode = field(default_factory=Episode)
    reward: Reward = field(default_factory=Reward)
    observation: Observation = field(default_factory=Observation)
    planners: Planners = field(default_factory=Planners)

    def check(self, prefix: str) -> None:
        """Cross-field rules: these need the region, the seabed and the team together."""
        p = f"{prefix}." if prefix else ""
        if self.targets.count > self.region.num_cells:
            raise ConfigError(f"{p}targets.count", f"more targets ({self.targets.count}) than cells ({self.region.num_cells})")
        cell = self.region.cell_size
        if self.targets.half_size[0] >= cell[0] / 2 or self.targets.half_size[1] >= cell[1] / 2:
            raise ConfigError(f"{p}targets.half_size", f"a target must fit inside its cell ({cell[0]:g} x {cell[1]:g} m), got half-size {list(self.targets.half_size[:2])}")
        if self.seabed.clearance < HULL_DRAFT:
            raise ConfigError(f"{p}seabed.clearance", f"must be at least the hull's draft below its centre ({HULL_DRAFT} m: hull, fins, sonar), got {self.seabed.clearance}")
        sx, sy = self.region.size
        inside = lambda x, y: 0 <= x <= sx and 0 <= y <= sy  # noqa: E731
        team, start = self.team, self.team.start
        starts = start_positions(self)
        if start.positions is not None and len(start.positions) != team.num_auvs:
            raise ConfigError(f"{p}team.start.positions", f"needs one [x, y] per AUV ({team.num_auvs}), got {len(start.positions)}")
        for i, (x, y) in enumerate(starts):
            if not inside(x, y):
                raise ConfigError(f"{p}team.start", f"AUV {i} starts at ({x:.2f}, {y:.2f}), outside the region [0, {sx}] x [0, {sy}]")
        # Jitter moves each start by up to `jitter` per axis: check the worst case.
        slack = start.jitter
        for i, (x, y) in enumerate(starts):
            edge = min(x, y, sx - x, sy - y) - slack
            if edge < team.boundary_margin - 1e-9:
                raise ConfigError(f"{p}team.start", f"AUV {i} may start {edge:.2f} m from an edge, inside the boundary margin ({team.boundary_margin} m) where the guard cannot turn it back in time")
        gaps = np.where(np.eye(len(starts), dtype=bool), np.inf, np.linalg.norm(starts[:, None] - starts[None], axis=-1))
        if len(starts) > 1 and gaps.min() - 2 * math.sqrt(2) * slack < team.avoidance_radius - 1e-9:
            i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
            raise ConfigError(f"{p}team.start", f"AUVs {i} and {j} may start {gaps[i, j] - 2 * math.sqrt(2) * slack:.2f} m apart, closer than avoidance_radius ({team.avoidance_radius} m)")
        spread = np.where(np.isinf(gaps), 0.0, gaps).max() + 2 * math.sqrt(2) * slack
        if start.within_communication and len(starts) > 1 and spread > team.communication_radius + 1e-9:
            raise ConfigError(f"{p}team.start", f"AUVs may start {spread:.2f} m apart, beyond communication_radius ({team.communication_radius} m); SPEC §1 starts them all in range (set start.within_communication: false to allow it)")
        rate = self.team.max_turn_deg / self.decision_period
        if rate > HULL_MAX_TURN_RATE_DEG:
            raise ConfigError(f"{p}team.max_turn_deg", f"{self.team.max_turn_deg}° per {self.decision_period:g} s step is {rate:.1f}°/s, faster than the hull can turn ({HULL_MAX_TURN_RATE_DEG}°/s)")
        stride = self.team.speed * self.physics.timestep
        if self.physics.integrator == "euler" and stride > EULER_MAX_STRIDE:
            raise ConfigError(f"{p}physics.timestep", f"Euler moves the hull {stride:.3f} m per step at team.speed {self.team.speed} m/s, more than the {EULER_MAX_STRIDE} m its fluid forces stay stable at (the explicit drag stiffens with speed); use timestep <= {EULER_MAX_STRIDE / self.team.speed:.4f} or physics.preset reference")
        travel = self.team.speed * self.decision_period
        need_margin = travel * (1 + 2 / self.team.max_turn)
        if self.team.boundary_margin < need_margin:
            raise ConfigError(f"{p}team.boundary_margin", f"must hold a step of travel plus a turning circle, u*T*(1 + 2/theta_max) = {need_margin:.2f} m, got {self.team.boundary_margin}")
        if 2 * self.team.boundary_margin >= min(sx, sy):
            raise ConfigError(f"{p}team.boundary_margin", f"must be less than half the region's width ({min(sx, sy) / 2}), got {self.team.boundary_margin}")
        for i, rock in enumerate(self.obstacles):
            if not inside(rock.x, rock.y):
                raise ConfigError(f"{p}obstacles[{i}]", f"({rock.x}, {rock.y}) lies outside the region")
        for i, route in enumerate(self.mission.waypoints or []):
            for x, y in route:
                if not inside(x, y):
                    raise ConfigError(f"{p}mission.waypoints[{i}]", f"waypoint ({x}, {y}) lies outside the region")
        if self.mission.waypoints is not None and len(self.mission.waypoints) != self.team.num_auvs:
            raise ConfigError(f"{p}mission.waypoints", f"needs one route per AUV ({self.team.num_auvs}), got {len(self.mission.waypoints)}")
        for i, drop in enumerate(self.fusion.dropouts):
            if drop.auv >= self.team.num_auvs:
                raise ConfigError(f"{p}fusion.dropouts[{i}].auv", f"must name one of the {self.team.num_auvs} AUVs (0-{self.team.num_auvs - 1}), got {drop.auv}")
        from acsla.grid import cells_clear_of

        free = len(cells_clear_of(self.region, tuple(self.obstacles)))
        if self.targets.count > free:
            raise ConfigError(f"{p}targets.count", f"more targets ({self.targets.count}) than cells clear of rocks ({free})")
        # The seabed must be readable and deep enough everywhere for the cruise depth.
        from acsla.seabed import SeabedMap

        seabed = SeabedMap.from_scenario(self)
        need = self.team.depth + self.seabed.clearance
        if seabed.min_depth <= need:
            raise ConfigError(
                f"{p}team.depth",
                f"AUV depth {self.team.depth} m plus clearance {self.seabed.clearance} m must stay above the seabed everywhere (shallowest {seabed.min_depth:.2f} m)",
            )
        for i, rock in enumerate(self.obstacles):
            top = seabed.depth_at(np.array([rock.x]), np.array([rock.y]))[0] - rock.height
            if top <= need:
                raise ConfigError(f"{p}obstacles[{i}].height", f"rock top at {top:.2f} m depth comes within clearance of the AUV depth ({self.team.depth} m)")

    @property
    def decision_period(self) -> float:
        return self.physics.decision_period

    @property
    def lane_gap_limit(self) -> float:
        """The widest gap between neighbouring lanes at which a team flying them abreast still
        shares maps: planners.lane_overlap x R_c, a margin for AUVs lagging along their lanes
        (unbounded for one AUV). A scenario rule, so that the autopilot's mission lanes (world
        layer) and the lawnmower (policies) read one value without either knowing the other."""
        return math.inf if self.team.num_auvs == 1 else self.planners.lane_overlap * self.team.communication_radius

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)


def start_positions(scenario: Scenario) -> np.ndarray:
    """The nominal (x, y) start of every AUV, before any per-episode jitter: the explicit list,
    or a compact square grid around `centre` (rows filled west to east, south to north)."""
    start, n = scenario.team.start, scenario.team.num_auvs
    if start.positions is not None:
        return np.asarray(start.positions, dtype=float).reshape(-1, 2)
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    k = np.arange(n)
    offsets = np.column_stack([k % cols - (cols - 1) / 2, k // cols - (rows - 1) / 2]) * start.spacing
    return np.asarray(start.centre, dtype=float) + offsets


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in paths.SCENARIOS.glob("*.yaml"))


def _resolve_heightmap(data: dict[str, Any], source: Path | None) -> None:
    """Make a relative heightmap path absolute: the scenario's folder first, then assets/."""
    seabed = data.get("seabed", {})
    if not isinstance(seabed, dict):
        return  # build() reports the wrong type
    raw = seabed.get("heightmap", Seabed().heightmap)
    if not isinstance(raw, str):
        return
    path = Path(raw).expanduser()
    if not path.is_absolute():
        for base in ([source.parent] if source else []) + [paths.ASSETS]:
            if (base / path).exists():
                path = (base / path).resolve()
                break
    data["seabed"] = {**seabed, "heightmap": str(path)}


def as_recorded(data: dict[str, Any]) -> dict[str, Any]:
    """A recorded scenario in today's terms: one written before a field existed ran what that
    field's older behaviour was. Before the physics presets: the reference setting; before the
    lawnmower's re-acquisition phase: lanes flown again; before belief.rock_cells, with rocks on
    the chart: the prior under them too (without rocks the field changes nothing); the first
    lookahead planner's records: no courier."""
    data = dict(data)
    physics = data.get("physics")
    if isinstance(physics, dict) and "preset" not in physics:
        data["physics"] = {**PHYSICS_PRESETS["reference"], "preset": "reference", **physics}
    planners = data.get("planners")
    if isinstance(planners, dict) and "lawnmower_reacquire" not in planners:
        data["planners"] = {**planners, "lawnmower_reacquire": False}
    if isinstance(planners, dict) and "lookahead_horizon" in planners and "lookahead_courier" not in planners:
        data["planners"] = {**data["planners"], "lookahead_courier": False}  # the first lookahead had no courier
    belief = data.get("belief")
    if data.get("obstacles") and isinstance(belief, dict) and "rock_cells" not in belief:
        data["belief"] = {**belief, "rock_cells": "prior"}
    return data


def with_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """A recorded scenario with every field it lacks at today's default: a field added since it
    was written (and not mapped by as_recorded) changes nothing it ran."""

    def fill(d: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
        out = dict(d)
        for key, value in defaults.items():
            if key not in out:
                out[key] = value
            elif isinstance(value, dict) and isinstance(out[key], dict):
                out[key] = fill(out[key], value)
        return out

    return fill(data, Scenario().to_dict())


def _expand_physics_preset(data: dict[str, Any], overrides: dict[str, Any]) -> None:
    """Fill the physics fields from the named preset. A preset named in the overrides replaces the
    scenario's physics fields (the overrides' own fields still win); a preset named only in the
    scenario (or the default) fills just the fields the scenario leaves out."""
    physics = data.setdefault("physics", {})
    if not isinstance(physics, dict):
        return  # build() reports the wrong type
    given = apply_overrides({}, Scenario, overrides).get("physics", {})
    if isinstance(given, dict) and "preset" in given:
        name, replace = given["preset"], True
    else:
        name, replace = physics.get("preset", Physics.preset), False
    if name not in PHYSICS_PRESETS:
        raise ConfigError("physics.preset", f"must be one of {', '.join(PHYSICS_PRESETS)}, got {name!r}")
    for key, value in PHYSICS_PRESETS[name].items():
        if replace or key not in physics:
            physics[key] = value
    physics["preset"] = name


def load_scenario(scenario: str | Path | Scenario = "paper", overrides: dict[str, Any] | None = None, **kwargs: Any) -> Scenario:
    """A validated Scenario from a shipped name, a YAML path, or an existing Scenario plus overrides."""
    overrides = {**(overrides or {}), **kwargs}
    if isinstance(scenario, Scenario):
        data, source = scenario.to_dict(), None
    else:
        text = str(scenario)
        path = Path(text)
        if path.suffix in (".yaml", ".yml") or path.exists():
            source = path
        else:
            source = paths.SCENARIOS / f"{text}.yaml"
            if not source.exists():
                raise ConfigError("scenario", f"no shipped scenario {text!r} and no file of that name (shipped: {', '.join(shipped_scenarios())})")
        data = read_yaml(source)
        data.setdefault("name", source.stem)
    _expand_physics_preset(data, overrides)
    apply_overrides(data, Scenario, overrides)
    _resolve_heightmap(data, source)
    return build(Scenario, data)
