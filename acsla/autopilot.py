"""Low-level control: hold speed and depth, follow a commanded heading, keep inside the region.

A decision step asks each AUV for a heading change Δψ (SPEC §1). The autopilot turns that into a
nominal heading, keeps the result inside the region (the boundary guard below), and then, every
`control_every` physics steps, sets the MuJoCo servos: surge speed, yaw rate and heave rate. The yaw
rate setpoint never exceeds θ_max per decision period, so the hull cannot turn faster than the
paper's kinematic model allows; velocity servos lag their setpoints, never overshoot them (with
the fast physics the yaw servo is split, WorldPhysics.command_yaw, and behaves the same way).

Boundary behaviour: an AUV within `boundary_margin` of an edge whose nominal heading points out
across that edge has the outward component of its heading mirrored (a billiard reflection), and
turns towards the reflected heading at the normal rate limit, always the same way round until it
no longer points out. The scenario requires the margin to hold one decision step of travel plus a
full turning circle (u·T + 2·u·T/θ_max, 2.4 m with the defaults; the default margin is 3 m), so
a hull heading into an edge or a corner turns back before it reaches it.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from acsla.scenario import Scenario
from acsla.world import HEAVE_GROUP, HoldLaw, WorldPhysics


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles into [-π, π)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def reflect_at_boundary(xy: np.ndarray, heading: np.ndarray, size: tuple[float, float], margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Headings with the outward component mirrored for AUVs near an edge, and where that happened."""
    xy = np.asarray(xy, dtype=float)
    heading = np.broadcast_to(np.asarray(heading, dtype=float), xy.shape[:1])
    goal, guarded = np.empty(heading.size), np.empty(heading.size, dtype=bool)
    _reflect_rows(xy, heading, float(size[0]), float(size[1]), float(margin), goal, guarded)
    return goal, guarded


class Autopilot:
    """Speed, depth and heading hold for every AUV of one world, vectorised over the AUVs."""

    def __init__(self, scenario: Scenario, physics: WorldPhysics):
        self.physics = physics
        self.size = scenario.region.size
        self.margin = scenario.team.boundary_margin
        self.speed = scenario.team.speed
        self.depth = scenario.team.depth
        self.max_turn = scenario.team.max_turn
        self.max_rate = self.max_turn / scenario.decision_period
        self.control_period = scenario.physics.timestep * scenario.physics.control_every
        self.ticks_per_step = scenario.physics.substeps // scenario.physics.control_every
        self.tick = 0  # control ticks since the last command
        self.depth_gain = scenario.autopilot.depth_gain
        self.max_heave_rate = scenario.autopilot.max_heave_rate
        self.depth_hold = scenario.autopilot.depth_hold
        physics.enable_actuator_group(HEAVE_GROUP, self.depth_hold)
        self.nominal = physics.auv_headings()
        self.guard_turn = np.zeros(physics.num_auvs)  # -1/+1 while the boundary guard turns an AUV
        self.active = np.ones(physics.num_auvs, dtype=bool)  # a failed AUV holds still at depth

    def reset(self) -> None:
        self.nominal = self.physics.auv_headings()
        self.guard_turn[:] = 0
        self.active[:] = True
        self.tick = 0

    def command(self, heading_change: np.ndarray) -> np.ndarray:
        """Set the nominal headings for the next decision step; returns the Δψ actually applied.

        Δψ is clipped to ±θ_max and applied to the hull's actual heading (what a policy sees), and
        the boundary guard may replace it; the yaw-rate limit bounds the real turn per step by θ_max.
        When the guard takes over, the AUV turns the way round that swings it towards the region's
        centre (which sheds the outward component on the way and, near a corner, turns away from
        the other edge too) until it reaches the mirrored heading, and keeps that way round for as
        long as the guard holds, so it cannot dither.
        """
        base = self.physics.auv_headings()  # Δψ is relative to where the hull points now
        xy = self.physics.auv_positions()
        change = np.asarray(heading_change, dtype=float)
        if change.shape != base.shape:  # one Δψ for all (broadcast_to costs more than the guard's maths)
            change = np.broadcast_to(change, base.shape)
        self.nominal, applied = _command(change, base, xy, float(self.size[0]), float(self.size[1]), float(self.margin), float(self.max_turn), self.guard_turn)
        self.tick = 0
        return applied

    def hold(self) -> HoldLaw:
        """The control ticks' law for this decision step (acsla.firmware.hold_setpoints, ticked by
        WorldPhysics.step): speed, depth and the nominal heading by time-to-go guidance, the
        constant rate that closes the remaining error by the end of the decision step (at least
        one control period ahead), within ±θ_max / T."""
        return HoldLaw(self.nominal, self.active, self.ticks_per_step, self.control_period, self.max_rate, self.speed, self.depth, self.depth_gain, self.max_heave_rate)


# --- the guard's arithmetic, compiled (a dozen numpy calls on a few AUVs cost more than the maths);
# operation for operation the numpy expressions it replaced (np.clip, np.where, np.mod, wrap) ----
@numba.njit(cache=True, nogil=True)
def _reflect(x, y, heading, sx, sy, margin):  # pragma: no cover - compiled
    """reflect_at_boundary for one AUV: (the mirrored heading, whether it was mirrored)."""
    cx, cy = math.cos(heading), math.sin(heading)
    out_x = (x < margin and cx < 0) or (x > sx - margin and cx > 0)
    out_y = (y < margin and cy < 0) or (y > sy - margin and cy > 0)
    return math.atan2(-cy if out_y else cy, -cx if out_x else cx), out_x or out_y


@numba.njit(cache=True, nogil=True)
def _reflect_rows(xy, heading, sx, sy, margin, goal, guarded):  # pragma: no cover - compiled
    for i in range(heading.size):
        goal[i], guarded[i] = _reflect(xy[i, 0], xy[i, 1], heading[i], sx, sy, margin)


@numba.njit(cache=True, nogil=True)
def _command(heading_change, base, xy, sx, sy, margin, max_turn, guard_turn):  # pragma: no cover - compiled
    """Autopilot.command's headings: returns (nominal, applied); guard_turn updated in place."""
    n = base.size
    nominal, applied = np.empty(n), np.empty(n)
    for i in range(n):
        dpsi = min(max(heading_change[i], -max_turn), max_turn)
        goal, guarded = _reflect(xy[i, 0], xy[i, 1], base[i] + dpsi, sx, sy, margin)
        inward = math.atan2(sy / 2 - xy[i, 1], sx / 2 - xy[i, 0])
        towards = 1.0 if math.sin(inward - base[i]) >= 0 else -1.0
        side = towards if guard_turn[i] == 0 else guard_turn[i]  # keep the way round while guarded
        guard_turn[i] = side if guarded else 0.0
        arc = (side * (goal - base[i])) % (2 * np.pi)  # from base to the goal, going round `side`
        applied[i] = side * min(arc, max_turn) if guarded else dpsi
        nominal[i] = (base[i] + applied[i] + np.pi) % (2 * np.pi) - np.pi
    return nominal, applied


class LineOfSight:
    """Waypoint following by line-of-sight guidance; routes repeat from the start when done."""

    def __init__(self, routes: list[np.ndarray], lookahead: float, acceptance_radius: float, passing: bool = False):
        self.routes = [np.asarray(r, dtype=float).reshape(-1, 2) for r in routes]
        self.lookahead = lookahead
        self.acceptance = acceptance_radius
        self.passing = passing  # also switch once less than acceptance_radius short of it along the leg
        self.index = np.zeros(len(self.routes), dtype=int)
        self.laps = np.zeros(len(self.routes), dtype=int)  # times each route was flown to its end
        self.previous: list[np.ndarray | None] = [None] * len(self.routes)

    def reset(self) -> None:
        self.index[:] = 0
        self.laps[:] = 0
        self.previous = [None] * len(self.routes)

    def heading_change(self, xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """Δψ per AUV that steers towards the look-ahead point on its current route leg."""
        aims = self.aim_points(xy)
        desired = np.empty(len(self.routes))
        for i, aim in enumerate(aims):  # scalar arctan2 per AUV, as it always was (the same bits)
            desired[i] = np.arctan2(aim[1] - xy[i, 1], aim[0] - xy[i, 0])
        return wrap(desired - heading)

    def aim_points(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) look-ahead points on each AUV's current leg, after passing the waypoints reached
        (this advances the guide: call it once per decision step)."""
        aims = np.empty((len(self.routes), 2))
        for i, route in enumerate(self.routes):  # a loop over AUVs, not over cells
            target = route[self.index[i]]
            if np.linalg.norm(target - xy[i]) < self.acceptance or (self.passing and self._short_of(i, target, xy[i]) < self.acceptance):
                self.previous[i] = target
                self.laps[i] += self.index[i] == len(route) - 1
                self.index[i] = (self.index[i] + 1) % len(route)
                target = route[self.index[i]]
            start = self.previous[i] if self.previous[i] is not None else xy[i]
            leg = target - start
            length = np.linalg.norm(leg)
            if length < 1e-9:
                aims[i] = target
            else:
                along = np.clip(np.dot(xy[i] - start, leg) / length, 0.0, length)
                aims[i] = start + leg / length * min(along + self.lookahead, length)
        return aims

    def _short_of(self, i: int, target: np.ndarray, xy: np.ndarray) -> float:
        """How far AUV i still is from `target` along its leg (negative once past it)."""
        start = self.previous[i] if self.previous[i] is not None else None
        if start is None:
            return np.inf  # no leg yet: the first waypoint must be reached
        leg = target - start
        length = float(np.linalg.norm(leg))
        return float(np.dot(target - xy, leg) / length) if length > 1e-9 else 0.0

    def ahead(self, aims: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
        """The next `length` metres of each route from its aim point, up to the route's end (not
        into another lap): (N, M, 2) polyline vertices and (N, M) bool, False past a route's last
        vertex (M = 2 + the most waypoints any route has ahead)."""
        lines = []
        for i, route in enumerate(self.routes):
            points, left = [aims[i]], length
            for waypoint in route[self.index[i]:]:
                step = float(np.linalg.norm(waypoint - points[-1]))
                if step >= left:
                    points.append(points[-1] + (waypoint - points[-1]) * (left / step))
                    break
                points.append(waypoint)
                left -= step
            lines.append(points)
        m = max(len(p) for p in lines)
        vertices, real = np.zeros((len(lines), m, 2)), np.zeros((len(lines), m), dtype=bool)
        for i, points in enumerate(lines):
            vertices[i, : len(points)] = points
            vertices[i, len(points):] = points[-1]
            real[i, : len(points)] = True
        return vertices, real


def lane_routes(scenario: Scenario, lanes: np.ndarray | None = None) -> list[np.ndarray]:
    """Boustrophedon passes flown abreast, one route per AUV.

    Each pass takes n adjacent north-south lanes, AUV i the i-th from the west; passes go from
    west to east and alternate direction, and the last one is shifted back onto the eastern lanes
    so that every pass is full. Neighbours thus stay one lane apart for the whole mission: the
    lanes' spacing decides whether they can share maps (a team split into separate strips never
    does, and its team map never converges). Fewer lanes than AUVs are re-spaced to one lane per
    AUV. Without `lanes`, they lie at most `mission.lane_spacing` apart, and no further than
    `scenario.lane_gap_limit`. Lanes and their ends stay inside the boundary margin, where no heading is
    turned back by the guard.
    """
    sx, sy = scenario.region.size
    n = scenario.team.num_auvs
    inset = scenario.team.boundary_margin
    if lanes is None:
        spacing = min(scenario.mission.lane_spacing, scenario.lane_gap_limit)
        count = max(int(np.ceil((sx - 2 * inset) / spacing)) + 1, n)
        lanes = np.linspace(inset, sx - inset, count)
    lanes = np.sort(np.clip(np.asarray(lanes, dtype=float), inset, sx - inset))
    if len(lanes) < n:
        lanes = np.linspace(lanes.min(), lanes.max(), n) if len(lanes) > 1 else np.linspace(inset, sx - inset, n)
    passes = [min(p * n, len(lanes) - n) for p in range(int(np.ceil(len(lanes) / n)))]  # first lane of each pass
    routes: list[list[tuple[float, float]]] = [[] for _ in range(n)]
    for p, first in enumerate(passes):
        ys = (inset, sy - inset) if p % 2 == 0 else (sy - inset, inset)
        for i, route in enumerate(routes):
            route += [(lanes[first + i], ys[0]), (lanes[first + i], ys[1])]
    return [np.array(r) for r in routes]


def mission_routes(scenario: Scenario) -> list[np.ndarray]:
    if scenario.mission.waypoints is not None:
        return [np.asarray(r, dtype=float) for r in scenario.mission.waypoints]
    return lane_routes(scenario)
