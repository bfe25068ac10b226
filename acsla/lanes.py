"""The lawnmower survey's plan, below the task: lane positions from the sonar's swath, and the
line-of-sight guide that flies them abreast. The lawnmower planner flies it; the observation
(observation.route) shows each AUV its own lanes ahead, from the same guide."""
from __future__ import annotations

import math

import numpy as np

from acsla.autopilot import LineOfSight, lane_routes
from acsla.belief import undeclared
from acsla.lane_split import row_routes
from acsla.scenario import Scenario
from acsla.seabed import SeabedMap

# The planners.* fields that shape the lane plan, and so observation.route's lanes as well as the
# lawnmower's (lawnmower_reacquire: whether a lap's end empties the route; lane_split: how a crowded
# team shares the lanes); acsla.policies.OWN_FIELDS lists them among the lawnmower's, and
# acsla.evaluate keeps them compared while a route policy's rows are there.
ROUTE_PLANNER_FIELDS = ("lane_quality", "lane_overlap", "lawnmower_reacquire", "lane_split", "lawnmower_holes_first", "lawnmower_holes_early", "lawnmower_gather")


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


def survey_guide(scenario: Scenario, seabed: SeabedMap, sonar_origins: np.ndarray, passing: bool = False) -> tuple[np.ndarray, LineOfSight]:
    """The lanes at the sonars' mean depth (`sonar_origins` (N, 3) at the episode's start) and the
    team's routes over them under line-of-sight guidance (`passing`: LineOfSight's switching):
    planners.lane_split none flies them abreast one lane per AUV (autopilot.lane_routes), rows cuts
    them among a crowded team from where each AUV starts (acsla.lane_split)."""
    lanes = lane_positions(scenario, seabed, float(-sonar_origins[:, 2].mean()))
    m = scenario.mission
    routes = row_routes(scenario, lanes, sonar_origins[:, :2]) if scenario.planners.lane_split == "rows" else lane_routes(scenario, lanes)
    return lanes, LineOfSight(routes, m.lookahead, m.acceptance_radius, passing)


def legs_ahead(guide: LineOfSight, xy: np.ndarray, auvs: np.ndarray) -> np.ndarray:
    """(K, 2, 2) the legs the AUVs `auvs` have still to fly on their lanes, from where each is."""
    legs = []
    for j in auvs:  # a loop over AUVs
        route = guide.routes[j]
        points = np.vstack([xy[j, :2], route[guide.index[j]:]])
        legs += [[a, b] for a, b in zip(points[:-1], points[1:])]
    return np.array(legs, dtype=float).reshape(-1, 2, 2)


def _segment_distance(points: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """(M,) distance from each point to the nearest of `legs` (K, 2, 2); inf without legs."""
    if len(legs) == 0:
        return np.full(len(points), np.inf)
    a, d = legs[:, 0], legs[:, 1] - legs[:, 0]
    t = np.clip(((points[:, None] - a[None]) * d[None]).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)[None], 0, 1)
    return np.linalg.norm(points[:, None] - (a[None] + t[..., None] * d[None]), axis=2).min(axis=1)


def reacquisition_goals(scenario: Scenario, cell_xy: np.ndarray, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, active: np.ndarray, auvs: np.ndarray, ahead: np.ndarray | None = None) -> np.ndarray:
    """(N, 2) where the re-acquisition phase sends each AUV of `auvs` (the others: where they are):
    the nearest cell its own map `P` holds undecided (the team map's when its own is decided), each
    AUV in turn claiming a sensing radius around its goal for itself; with nothing open, a metre
    ahead. With planners.lawnmower_holes_first, once every working AUV is in this phase, the
    cells no working map has decided go first, each to the nearest AUV; with
    planners.lawnmower_holes_early too, while lanes are still flown (`ahead`: the legs they have
    left, legs_ahead), the holes farther than R_s from every such leg already do. With
    planners.lawnmower_gather meet, once every working AUV is in this phase, while the team map
    lacks more decisions that some map holds than a sensing disc has cells (sharing, not looking,
    is then what it needs) and the AUVs left (without a hole) are not one R_c network, those
    head for their centroid, to meet; with owners (or meet_owners, after the meeting rule), an
    AUV whose map keeps cells open on the team map (the highest map where the mean is below one
    half, the lowest above) goes for the nearest of those first. The lawnmower flies to
    these goals, and observation.route_endgame shows them."""
    b = scenario.belief
    undecided = undeclared(P, b.p_minus, b.p_plus)
    team = P[active].mean(axis=0)
    team_open = undeclared(team, b.p_minus, b.p_plus)
    goals = xy[:, :2].copy()
    claimed = np.zeros(P.shape[1], dtype=bool)
    every_lane_flown = len(auvs) == active.sum()
    if scenario.planners.lawnmower_holes_first and every_lane_flown:  # once every lane is flown (before, the lanes' own path holds most holes)
        auvs = _holes_first(scenario, cell_xy, undecided, xy, active, auvs, goals, claimed)
    elif scenario.planners.lawnmower_holes_first and scenario.planners.lawnmower_holes_early and ahead is not None and len(auvs):  # lanes still flown: only the holes no leg ahead passes within R_s
        holes = (undecided | ~active[:, None]).all(axis=0)
        off = np.zeros_like(holes)
        off[holes] = _segment_distance(cell_xy[holes], ahead) > scenario.team.sensing_radius
        auvs = _holes_first(scenario, cell_xy, undecided, xy, active, auvs, goals, claimed, off)
    gather = scenario.planners.lawnmower_gather
    if gather in ("meet", "meet_owners") and every_lane_flown and len(auvs) and _unshared(scenario, undecided, team_open, active) and not _connected(xy, auvs, scenario.team.communication_radius):
        goals[auvs] = xy[auvs, :2].mean(axis=0)
        return goals
    owner = _owners(P, team, team_open, active) if gather in ("owners", "meet_owners") and every_lane_flown else None
    for i in auvs:  # a loop over AUVs, each claiming cells for the next
        own = undecided[i] if undecided[i].any() else team_open
        if owner is not None and (owner == i).any():
            own = owner == i
        open_cells = np.flatnonzero(own & ~claimed)
        if open_cells.size == 0:
            open_cells = np.flatnonzero(own)
        if open_cells.size == 0:
            goals[i] = xy[i, :2] + np.column_stack([np.cos(headings), np.sin(headings)])[i]
            continue
        d = np.linalg.norm(cell_xy[open_cells] - xy[i, :2], axis=1)
        goals[i] = cell_xy[open_cells[d.argmin()]]
        claimed |= np.linalg.norm(cell_xy - goals[i], axis=1) <= scenario.team.sensing_radius
    return goals


def _owners(P: np.ndarray, team: np.ndarray, team_open: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(cells,) the working AUV whose map keeps each cell open on the team map (the mean of the
    maps): on a mean below one half the highest map, above it the lowest; -1 where decided."""
    working = np.flatnonzero(active)
    high = working[P[working].argmax(axis=0)]
    low = working[P[working].argmin(axis=0)]
    return np.where(team_open, np.where(team < 0.5, high, low), -1)


def _unshared(scenario: Scenario, undecided: np.ndarray, team_open: np.ndarray, active: np.ndarray) -> bool:
    """Whether more cells are open on the team map while some working map decides them than a
    sensing disc holds (then sharing, not looking, is what the team map lacks)."""
    decided_somewhere = (~undecided & active[:, None]).any(axis=0)
    disc = math.pi * scenario.team.sensing_radius**2 / float(np.prod(scenario.region.cell_size))
    return int((team_open & decided_somewhere).sum()) > disc


def _connected(xy: np.ndarray, auvs: np.ndarray, radius: float) -> bool:
    """Whether the AUVs `auvs` form one network of links within `radius` (relays included)."""
    working = np.asarray(auvs, dtype=int)
    if working.size <= 1:
        return True
    near = np.linalg.norm(xy[working, None, :2] - xy[None, working, :2], axis=2) <= radius
    reached = near[0].copy()
    while True:  # grows by one hop per pass, at most N passes
        grown = near[reached].any(axis=0) | reached
        if (grown == reached).all():
            return bool(reached.all())
        reached = grown


def _holes_first(scenario: Scenario, cell_xy: np.ndarray, undecided: np.ndarray, xy: np.ndarray, active: np.ndarray, auvs: np.ndarray, goals: np.ndarray, claimed: np.ndarray, holes: np.ndarray | None = None) -> np.ndarray:
    """planners.lawnmower_holes_first: the cells no working map has decided (holes: nobody has
    seen them well enough, so no sharing will decide them) each get the nearest AUV first, the
    closest (AUV, hole) pair at a time, each claiming R_s around its hole. Fills `goals` and
    `claimed` for those AUVs and returns the others, which go on to the nearest cell as before."""
    holes = (undecided | ~active[:, None]).all(axis=0) if holes is None else holes
    rest = [int(i) for i in auvs]
    while rest:  # a loop over AUVs (<= 32), one hole cluster each
        cells = np.flatnonzero(holes & ~claimed)
        if cells.size == 0:
            break
        d = np.linalg.norm(cell_xy[cells][None, :, :] - xy[rest, None, :2], axis=2)  # (AUVs, holes)
        a, h = np.unravel_index(int(d.argmin()), d.shape)
        i = rest.pop(a)
        goals[i] = cell_xy[cells[h]]
        claimed |= np.linalg.norm(cell_xy - goals[i], axis=1) <= scenario.team.sensing_radius
    return np.array(rest, dtype=int)
