"""Ray-cast sonar (SPEC §2): which cells each AUV sees, at what range, and what it reports.

For every cell whose centre lies within R_s (horizontally) of an AUV's sonar and inside its
downward cone, one ray goes from the sonar site to the cell's seabed point. Both the radius and
the cone are measured from the sonar site (0.45 m ahead of the hull centre, under the bow), and
the cone's axis is straight down: the righting moment keeps the hull level to well under a
degree, so the site's own axis and the vertical coincide. The range is the ray's first hit on the
seabed, the rocks, the targets and the other hulls: the seabed's triangulation is traced by a compiled kernel
(acsla/seabed_rays.py), and MuJoCo's ray query runs only for the rays that pass within the bounding
sphere of another geom the sonar sees (cast_mujoco, the reference, queries MuJoCo for everything,
the ray-only seabed mesh included). A ray stopped short by anything but the cell's own seabed point
or its own target is occluded. Detection (p_d) and false-alarm
(p_f) probabilities follow formula 1-5 of the paper as a function of that range; each observed
cell's outcome O is drawn from the caller's numpy Generator.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from acsla.grid import cell_centres
from acsla.scenario import Scenario
from acsla.scenario import Sonar as SonarConfig
from acsla.seabed import SeabedMap
from acsla.seabed_rays import SeabedTracer
from acsla.world import SONAR_GEOM_GROUPS, WorldPhysics

AIM_NUDGE = 1e-3  # m, see Sonar.__init__
WINDOW_SLACK = 0.01  # m: a point's own cell is found by floor(x / dx), its sample point nudged by AIM_NUDGE
OCCLUDER_MARGIN = 1e-3  # m on the bounding radii: the sphere test only picks the rays MuJoCo checks


def detection_probabilities(ranges: np.ndarray, cfg: SonarConfig) -> tuple[np.ndarray, np.ndarray]:
    """p_d and p_f at the given slant ranges; beyond d_max both are 0.5 (no information)."""
    d = np.asarray(ranges, dtype=float)
    excess = np.maximum(d - cfg.d_min, 0.0) ** 2
    p_d = 0.5 + (cfg.p_d_best - 0.5) * np.exp(-cfg.k1 * excess)
    p_f = 0.5 - (0.5 - cfg.p_f_best) * np.exp(-cfg.k2 * excess)
    blind = d > cfg.d_max
    return np.where(blind, 0.5, p_d), np.where(blind, 0.5, p_f)


@dataclass(frozen=True)
class SonarScan:
    """One decision step's observations, flat over (AUV, cell) pairs: the belief layer's input."""

    auv: np.ndarray  # (M,) int, which AUV observed
    cell: np.ndarray  # (M,) int, flat cell index (row-major: iy * nx + ix)
    range: np.ndarray  # (M,) m along the ray
    p_d: np.ndarray  # (M,)
    p_f: np.ndarray  # (M,)
    outcome: np.ndarray  # (M,) bool, O = 1
    occluded: np.ndarray  # (N,) int, rays per AUV stopped early by something else

    def for_auv(self, i: int) -> SonarScan:
        keep = self.auv == i
        return SonarScan(self.auv[keep], self.cell[keep], self.range[keep], self.p_d[keep], self.p_f[keep], self.outcome[keep], self.occluded)

    @property
    def num_observations(self) -> int:
        return int(self.auv.size)


class Sonar:
    """The sonars of all AUVs in one world."""

    def __init__(self, scenario: Scenario, physics: WorldPhysics, seabed: SeabedMap):
        self.cfg = scenario.sonar
        self.physics = physics
        self.region = scenario.region
        self.cell_xy = cell_centres(scenario.region)
        self.num_cells = len(self.cell_xy)
        # Each cell's sample point is its centre nudged a hair inside one triangle of the seabed
        # mesh: with grids that put vertices on cell centres, a ray aimed exactly at a vertex can
        # slip between the triangles that share it.
        aim = self.cell_xy + np.array([AIM_NUDGE, 0.5 * AIM_NUDGE])
        self.cell_points = np.column_stack([aim, seabed.floor_z(aim[:, 0], aim[:, 1])])
        self.sensing_radius = scenario.team.sensing_radius
        self.cos_cone = np.cos(np.radians(self.cfg.cone_half_angle_deg))
        self.cutoff = self.cfg.d_max + self.cfg.occlusion_tolerance
        # The cells that can lie within R_s of a point, as column and row offsets from the point's
        # own cell: the tests then run on this window instead of the whole grid (the same cells
        # result). A cell's sample point has its column's x and its row's y.
        nx = scenario.region.cells[0]
        self._column_x = self.cell_points[:nx, 0].copy()
        self._row_y = self.cell_points[::nx, 1].copy()
        self._floor = self.cell_points[:, 2].copy()  # flat, by cell
        # Of the window of cells around the point's own cell, only the offsets whose sample point
        # can come within R_s of some point in that cell (the others never pass the test), in the
        # window's row-major order: (K,) column and row offsets.
        reach = [np.arange(-r, r + 1) for r in (int(np.ceil(self.sensing_radius / size)) + 1 for size in scenario.region.cell_size)]
        column, row = np.meshgrid(*reach)
        gaps = [np.maximum((np.abs(o) - 0.5) * size - WINDOW_SLACK, 0.0) for o, size in zip((column, row), scenario.region.cell_size)]
        reachable = gaps[0] ** 2 + gaps[1] ** 2 <= self.sensing_radius**2
        self._offsets = column[reachable], row[reachable]
        self.target_cells = np.zeros(0, dtype=int)
        self.truth = np.zeros(self.num_cells, dtype=bool)
        self._geom_cell = np.full(physics.model.ngeom, -1)  # target geom -> its cell
        self.tracer = SeabedTracer(seabed)
        self.occluders = Occluders(physics)

    def set_targets(self, cells: np.ndarray) -> None:
        """Ground truth for the outcome draws: which cells hold a target (and whose geom it is)."""
        self.target_cells = np.asarray(cells, dtype=int)
        self.truth[:] = False
        self.truth[self.target_cells] = True
        self._geom_cell[:] = -1
        self._geom_cell[self.physics.target_geom] = self.target_cells

    def candidates(self, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(AUV, cell) pairs inside the sensing radius and the cone, as two index arrays sorted by
        AUV, then cell. `origins` may be any points (M, 3): the planners ask about future ones."""
        auv, cell, _ = self.footprint(origins)
        return auv, cell

    def footprint(self, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The candidates and each pair's straight-line distance to the cell's seabed point (the
        slant the cone test measures, equal to the norm of the pair's offset bit for bit)."""
        o = np.ascontiguousarray(origins, dtype=float)
        return _footprint(o, self._offsets[0], self._offsets[1], self.region.cells[0], self.region.cells[1], self.region.cell_size[0], self.region.cell_size[1],
                          self._column_x, self._row_y, self._floor, self.sensing_radius, self.sensing_radius**2, self.cos_cone, self.cutoff)

    def cast(self, origins: np.ndarray, auv: np.ndarray, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ray-trace (AUV, cell) pairs: hit distance, hit geom, and the distance the ray should reach.

        The same answer as cast_mujoco at a fraction of its cost: the seabed's first hit comes
        from the seabed tracer, and only rays that pass near another geom go to MuJoCo (which then
        sees everything but the seabed mesh); the nearer hit wins."""
        starts, delta, expected, unit = _rays(np.ascontiguousarray(origins, dtype=float), auv, cell, self.cell_points)
        dist = self.tracer.first_hit_along(starts, delta)
        geom = np.full(auv.size, self.physics.seabed_mesh_geom, dtype=np.int32)
        near = self.occluders.near(origins, starts, auv, unit, dist)
        if near.size:
            near_dist, near_geom = self._multi_ray(origins, auv[near], unit[near], self.occluders.groups)
            closer = (near_geom >= 0) & (near_dist < dist[near])
            dist[near[closer]], geom[near[closer]] = near_dist[closer], near_geom[closer]
        return dist, geom, expected

    def cast_mujoco(self, origins: np.ndarray, auv: np.ndarray, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """cast through MuJoCo alone (seabed mesh included): the reference the tracer must match."""
        delta = self.cell_points[cell] - origins[auv]
        expected = np.linalg.norm(delta, axis=-1)
        dist, geom = self._multi_ray(origins, auv, delta / expected[:, None], SONAR_GEOM_GROUPS)
        return dist, geom, expected

    def _multi_ray(self, origins: np.ndarray, auv: np.ndarray, unit: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's first hits of rays sorted by AUV, one batched call per AUV (rays share an
        origin); each AUV's own hull is not seen."""
        dist = np.empty(auv.size)
        geom = np.empty(auv.size, dtype=np.int32)
        m, d = self.physics.model.ptr, self.physics.data.ptr
        bounds = np.searchsorted(auv, np.arange(self.physics.num_auvs + 1)).tolist()  # Python ints: a loop over a few AUVs
        for i in range(self.physics.num_auvs):
            lo, hi = bounds[i], bounds[i + 1]
            if lo == hi:
                continue
            vec = np.ascontiguousarray(unit[lo:hi]).ravel()
            mujoco.mj_multiRay(m, d, origins[i], vec, groups, 1, int(self.physics.hull_body[i]), geom[lo:hi], dist[lo:hi], None, hi - lo, self.cutoff)
        return dist, geom

    def scan(self, rng: np.random.Generator, active: np.ndarray | None = None) -> SonarScan:
        """Observations of every (active) AUV; a failed sonar reports nothing."""
        origins = self.physics.sonar_origins()
        auv, cell = self.candidates(origins)
        if active is not None and not active.all():
            keep = active[auv]
            auv, cell = auv[keep], cell[keep]
        dist, geom, expected = self.cast(origins, auv, cell)
        auv, cell, rng_d, target, occluded = _visible(auv, cell, dist, geom, expected, self.physics.seabed_mesh_geom, self.cfg.occlusion_tolerance, self.cfg.d_max, self._geom_cell, self.truth, self.physics.num_auvs)
        p_d, p_f = detection_probabilities(rng_d, self.cfg)
        outcome = rng.random(rng_d.size) < np.where(target, p_d, p_f)
        return SonarScan(auv, cell, rng_d, p_d, p_f, outcome, occluded)


class Occluders:
    """Bounding spheres of the geoms a sonar ray can meet besides the seabed: one per body (an
    AUV's hull and fins, a target) and one per geom of the world body (the rocks)."""

    def __init__(self, physics: WorldPhysics):
        m = physics.model
        self.physics = physics
        self.groups = SONAR_GEOM_GROUPS.copy()
        self.groups[m.geom_group[physics.seabed_mesh_geom]] = 0  # the tracer stands in for the mesh
        group = m.geom_group
        seen = np.flatnonzero((group < len(self.groups)) & (self.groups[np.minimum(group, len(self.groups) - 1)] > 0))
        body = m.geom_bodyid[seen]
        self.world_geoms = seen[body == 0]
        self.bodies = np.unique(body[body != 0])
        reach = np.linalg.norm(m.geom_pos[seen], axis=1) + m.geom_rbound[seen]  # from the body's origin
        body_radius = np.array([reach[body == b].max() for b in self.bodies])
        self.radius = np.concatenate([body_radius, m.geom_rbound[self.world_geoms]]) + OCCLUDER_MARGIN
        self.body = np.concatenate([self.bodies, np.zeros(len(self.world_geoms), dtype=int)])
        self._own = self.body[None, :] == physics.hull_body[:, None]  # (N, S) each AUV's own hull

    def centres(self) -> np.ndarray:
        d = self.physics.data
        return np.concatenate([d.xpos[self.bodies], d.geom_xpos[self.world_geoms]])

    def near(self, origins: np.ndarray, starts: np.ndarray, auv: np.ndarray, unit: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Indices of the rays (from starts = origins[auv] along unit, this long) that pass within
        a sphere of another body than their own AUV's hull. A ray within rounding of a sphere's
        surface may go either way: the spheres carry OCCLUDER_MARGIN, so it passes clear of the
        geom and MuJoCo would find no hit on it."""
        return _near(self.centres(), self.radius, self._own, origins, starts, auv, unit, length)

@numba.njit(cache=True, nogil=True)
def _near(centres, radius, own, origins, starts, auv, unit, length):  # pragma: no cover - compiled
    """Occluders.near: rays whose segment's nearest point to a sphere (not their own hull's) lies
    within its radius. Each AUV's rays are tested only against the spheres within reach of its
    longest ray (a millimetre to spare, far beyond the test's rounding): the rest cannot pass."""
    n, s = origins.shape[0], centres.shape[0]
    longest = np.zeros(n)
    for r in range(auv.size):
        longest[auv[r]] = max(longest[auv[r]], length[r])
    gap2 = np.empty((n, s))  # squared distance of the sonar to each centre minus the radius squared
    reach = np.empty((n, s), np.int64)  # per AUV, the spheres its rays can meet, in order
    count = np.zeros(n, np.int64)
    for i in range(n):
        for j in range(s):
            dx, dy, dz = centres[j, 0] - origins[i, 0], centres[j, 1] - origins[i, 1], centres[j, 2] - origins[i, 2]
            square = dx * dx + dy * dy + dz * dz
            gap2[i, j] = np.inf if own[i, j] else square - radius[j] * radius[j]
            if not own[i, j] and np.sqrt(square) - radius[j] <= longest[i] + 1e-3:
                reach[i, count[i]] = j
                count[i] += 1
    rays = np.empty(auv.size, np.int64)
    found = 0
    for r in range(auv.size):
        a = auv[r]
        ux, uy, uz = unit[r, 0], unit[r, 1], unit[r, 2]
        base = ux * starts[r, 0] + uy * starts[r, 1] + uz * starts[r, 2]
        for k in range(count[a]):
            j = reach[a, k]
            along = ux * centres[j, 0] + uy * centres[j, 1] + uz * centres[j, 2] - base  # projection on the ray
            t = min(max(along, 0.0), length[r])
            if gap2[a, j] + t * (t - 2.0 * along) <= 0:
                rays[found] = r
                found += 1
                break
    return rays[:found]


# --- a scan's array glue, compiled (a few hundred rays: numpy's per-call cost was the cost); each
# the numpy expression it replaced, operation for operation, so every scan is the same bits -----
@numba.njit(cache=True, nogil=True)
def _rays(origins, auv, cell, cell_points):  # pragma: no cover - compiled
    """Sonar.cast's rays: starts = origins[auv], delta = cell_points[cell] - starts, expected =
    np.linalg.norm(delta, axis=-1) (numpy's reduce over the 3 squares: (x² + y²) + z²) and
    unit = delta / expected."""
    m = auv.size
    starts, delta, unit = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    expected = np.empty(m)
    for r in range(m):
        a, c = auv[r], cell[r]
        for k in range(3):
            starts[r, k] = origins[a, k]
            delta[r, k] = cell_points[c, k] - origins[a, k]
        x, y, z = delta[r, 0], delta[r, 1], delta[r, 2]
        norm = np.sqrt((x * x + y * y) + z * z)
        expected[r] = norm
        for k in range(3):
            unit[r, k] = delta[r, k] / norm
    return starts, delta, expected, unit


@numba.njit(cache=True, nogil=True)
def _visible(auv, cell, dist, geom, expected, seabed_geom, tolerance, d_max, geom_cell, truth, num_auvs):  # pragma: no cover - compiled
    """Sonar.scan's sorting of the cast rays: a ray sees its cell if it ends on the cell's seabed
    point (within the tolerance) or on the cell's own target; a ray stopped by another geom counts
    as occluded for its AUV. Returns the visible pairs within d_max (auv, cell, range, whether the
    cell holds a target) in ray order, and the occluded counts per AUV."""
    m = auv.size
    keep = np.empty(m, np.int64)
    occluded = np.zeros(num_auvs, np.int64)
    found = 0
    for r in range(m):
        g = geom[r]
        seabed_hit = g == seabed_geom and abs(dist[r] - expected[r]) <= tolerance
        own_target = g >= 0 and geom_cell[max(g, 0)] == cell[r]
        visible = seabed_hit or own_target
        if not visible and g >= 0:
            occluded[auv[r]] += 1
        if visible and dist[r] <= d_max:
            keep[found] = r
            found += 1
    keep = keep[:found]
    seen = cell[keep]
    target = np.empty(found, np.bool_)
    for r in range(found):
        target[r] = truth[seen[r]]
    return auv[keep], seen, dist[keep], target, occluded


@numba.njit(cache=True, nogil=True)
def _footprint(origins, off_x, off_y, nx, ny, dx, dy, column_x, row_y, floor, radius, r2, cos_cone, cutoff):  # pragma: no cover - compiled
    """Sonar.footprint over the window of cells around each point's own cell: (AUV, cell) pairs
    by point, then window order, and their slants. Within R_s horizontally as hypot(ex, ey) <= R_s
    decides it: the squares decide the same wherever they are not within rounding of R_s^2, and
    hypot decides those few."""
    m, k = origins.shape[0], off_x.size
    auv = np.empty(m * k, np.int64)
    cell = np.empty(m * k, np.int64)
    slant = np.empty(m * k)
    found = 0
    for i in range(m):
        ox, oy, oz = origins[i, 0], origins[i, 1], origins[i, 2]
        own_x, own_y = int(np.floor(ox / dx)), int(np.floor(oy / dy))
        for j in range(k):
            ix, iy = own_x + off_x[j], own_y + off_y[j]
            if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                continue
            c = iy * nx + ix
            ex, ey, ez = column_x[ix] - ox, row_y[iy] - oy, floor[c] - oz
            square = ex * ex + ey * ey
            s = np.sqrt(square + ez * ez)
            within = square <= r2
            if abs(square - r2) <= 1e-9 * r2:
                within = np.hypot(ex, ey) <= radius
            if within and -ez >= cos_cone * s and s <= cutoff:
                auv[found], cell[found], slant[found] = i, c, s
                found += 1
    return auv[:found], cell[:found], slant[:found]
