"""Exact first hits of straight segments on the triangulated seabed, traced in numpy.

The surface is SeabedMap's triangulation: grid squares split along their (x0, y0)-(x1, y1)
diagonal. Along a segment the surface is linear between consecutive crossings of the grid lines
(x = i dx, y = j dy) and of the diagonals (x/dx - y/dy = integer), so the segment's height over the
surface, h(s), is piecewise linear in the segment parameter s with those crossings as its only
breakpoints. The first root lies between the first breakpoint where h has left the sign it had at
the start (s_next) and the breakpoint just before it (s_prev): two masked reductions over the
crossings in any order (no sort, no march), then the root on that one triangle's plane.

Most segments need no crossings at all: bounds on the surface's slope along the segment's
direction (from range-max tables over grid squares) prove that h stays positive until the end, or
that it cannot reach 0 before some s_start. Only the rest is traced, and only from s_start.

This stands in for MuJoCo's ray query against the seabed mesh in the sonar: that query is most of
a scan's cost, and the mesh holds the same triangulation (its float32 vertices the only difference).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acsla.seabed import SeabedMap

START_MARGIN = 0.999  # a bound's s_start is pulled back so that h(s_start) > 0 strictly
CERTAIN = 1e-9  # m: a segment whose proven clearance rate exceeds this hits only at its end


class SeabedTracer:
    """First intersections of many segments with one seabed, vectorised over the segments."""

    def __init__(self, seabed: SeabedMap):
        self.seabed = seabed
        self.ny, self.nx = seabed.shape
        self.spacing = np.array(seabed.spacing)
        self._depth = np.ascontiguousarray(seabed.depths, dtype=float).ravel()  # row-major, positive down
        self._tables = _range_max_tables(_square_bounds(seabed))

    def first_hit(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(M,) distance from each origin to the segment's first point on the seabed.

        Each end must lie on the surface (as a sonar's cell point does): h = 0 there, so every
        segment hits. The part of a segment outside the grid's extent meets no seabed."""
        o = np.asarray(origins, dtype=float)
        delta = np.asarray(ends, dtype=float) - o
        length = np.linalg.norm(delta, axis=1)
        s = np.ones(len(o))
        rays = self._rays(o, delta)
        todo, s_start = self._bounds(rays)
        if todo.size:
            s[todo] = self._trace(rays.subset(todo), s_start)
        return s * length

    def _rays(self, o: np.ndarray, delta: np.ndarray) -> Rays:
        g0, dg = o[:, :2] / self.spacing, delta[:, :2] / self.spacing
        top = np.array([self.nx - 1, self.ny - 1], dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):  # the ends lie inside the extent
            enter = np.where(g0 < 0, -g0 / dg, np.where(g0 > top, (top - g0) / dg, 0.0))
        s0 = np.clip(enter.max(axis=1), 0.0, 1.0)
        g = g0 + s0[:, None] * dg
        h0 = o[:, 2] + s0 * delta[:, 2] + self._depth_at(g[:, 0], g[:, 1])
        length_h = np.hypot(delta[:, 0], delta[:, 1])
        unit_h = np.divide(delta[:, :2], length_h[:, None], out=np.zeros_like(dg), where=length_h[:, None] > 0)
        return Rays(o, delta, g0, dg, s0, h0, length_h, unit_h, -delta[:, 2])

    def _bounds(self, r: Rays) -> tuple[np.ndarray, np.ndarray]:
        """The segments whose end is not proven to be their first hit, and for each the s before
        which h is proven positive.

        Over the grid squares a segment crosses, the depth's slope along its horizontal direction
        lies in [q_min, q_max]. From the end (h = 0): h(s) >= (1 - s)(drop - L_h q_max), positive if
        drop > L_h q_max. From the start: h(s) >= h0 - (s - s0)(drop - L_h q_min), and above the
        shallowest point of those squares h(s) >= z0 + d_min - s drop."""
        lo, hi = self._footprint(r)
        bounds = _range_max(self._tables, lo, hi)  # (5, M): max dD/dx, -min dD/dx, max dD/dy, -min dD/dy, -min depth
        ux, uy = r.unit_h[:, 0], r.unit_h[:, 1]
        q_max = np.maximum(ux * bounds[0], -ux * bounds[1]) + np.maximum(uy * bounds[2], -uy * bounds[3])
        q_min = np.minimum(ux * bounds[0], -ux * bounds[1]) + np.minimum(uy * bounds[2], -uy * bounds[3])
        above = r.h0 > 0
        todo = ~(above & (r.drop - r.length_h * q_max > CERTAIN))
        fall = r.drop - r.length_h * q_min  # the fastest h can fall per unit s
        with np.errstate(divide="ignore", invalid="ignore"):
            by_slope = np.where(fall > 0, r.s0 + r.h0 / fall, 1.0)
            by_height = (r.o[:, 2] - bounds[4]) / r.drop
        s_start = np.where(above, np.maximum(r.s0, START_MARGIN * np.maximum(by_slope, by_height)), r.s0)
        rows = np.flatnonzero(todo)
        return rows, np.minimum(s_start[rows], 1.0)

    def _footprint(self, r: Rays) -> tuple[np.ndarray, np.ndarray]:
        """(M, 2) first and last grid square (column, row) of each segment's bounding box."""
        top = np.array([self.nx - 2, self.ny - 2])
        a = np.clip(np.floor(r.g0 + r.s0[:, None] * r.dg), 0, top).astype(np.intp)
        b = np.clip(np.floor(r.g0 + r.dg), 0, top).astype(np.intp)
        return np.minimum(a, b), np.maximum(a, b)

    def _trace(self, r: Rays, s_start: np.ndarray) -> np.ndarray:
        """s of the first root of h on [s_start, 1] for each segment (h(s_start) != 0 unless the
        start is on the surface): the breakpoints of all segments as one ragged array."""
        m = len(s_start)
        c0 = np.column_stack([r.g0[:, 0], r.g0[:, 1], r.g0[:, 0] - r.g0[:, 1]])  # x, y, diagonal coordinates
        dc = np.column_stack([r.dg[:, 0], r.dg[:, 1], r.dg[:, 0] - r.dg[:, 1]])
        a, b = c0 + s_start[:, None] * dc, c0 + dc
        first = np.floor(np.minimum(a, b)) + 1.0
        count = np.maximum(np.ceil(np.maximum(a, b)) - first, 0.0).astype(np.intp)  # lines strictly between
        inv = np.divide(1.0, dc, out=np.zeros_like(dc), where=count > 0)
        before = np.cumsum(count, axis=1) - count  # (m, 3) crossings of the earlier families
        per_ray = count.sum(axis=1) + 2  # the start, the crossings, the end
        head = np.cumsum(per_ray) - per_ray
        ray = np.repeat(np.arange(m), per_ray)
        c = np.arange(per_ray.sum()) - head[ray] - 1  # -1 at the start
        family = (c >= before[ray, 1]).astype(np.intp) + (c >= before[ray, 2])
        at = ray * 3 + family
        s = (first.ravel()[at] + (c - before.ravel()[at]) - c0.ravel()[at]) * inv.ravel()[at]
        tail = head + per_ray - 1
        s[head], s[tail] = s_start, 1.0
        z0, dz = r.o[:, 2].copy(), r.delta[:, 2].copy()
        gx0, gy0, dgx, dgy = (np.ascontiguousarray(v) for v in (r.g0[:, 0], r.g0[:, 1], r.dg[:, 0], r.dg[:, 1]))
        h = z0[ray] + s * dz[ray] + self._depth_at(gx0[ray] + s * dgx[ray], gy0[ray] + s * dgy[ray])
        h[tail] = 0.0  # the end lies on the surface by construction
        below = h[head] < 0
        if below.any():  # a start under the surface: its first hit is where h turns positive
            h *= np.where(below, -1.0, 1.0)[ray]
        s_next = np.minimum.reduceat(np.where(h <= 0, s, np.inf), head)
        s_prev = np.maximum.reduceat(np.where(s < s_next[ray], s, -np.inf), head)
        s_prev = np.where(np.isfinite(s_prev), s_prev, s_next)
        return self._root(r, s_prev, s_next)

    def _root(self, r: Rays, s_prev: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """Root of h between s_prev and s_next, where the surface is one triangle's plane."""
        s_mid = 0.5 * (s_prev + s_next)
        gx, gy = r.g0[:, 0] + s_mid * r.dg[:, 0], r.g0[:, 1] + s_mid * r.dg[:, 1]
        depth, p_side, q_side, lower = self._triangle(gx, gy)
        dp = np.where(lower, r.dg[:, 0], r.dg[:, 1])
        dq = np.where(lower, r.dg[:, 1], r.dg[:, 0])
        h_mid = r.o[:, 2] + s_mid * r.delta[:, 2] + depth
        slope = r.delta[:, 2] + p_side * dp + q_side * dq
        step = np.divide(h_mid, slope, out=np.zeros_like(h_mid), where=slope != 0)
        root = np.minimum(np.maximum(s_mid - step, s_prev), s_next)
        return np.where(slope != 0, root, s_next)

    def _triangle(self, gx: np.ndarray, gy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Depth at grid coordinates, the containing triangle's depth steps along its two sides
        (per unit of max(fx, fy) and of min(fx, fy)), and whether it is the lower triangle."""
        i = np.minimum(np.maximum(np.floor(gx), 0.0), self.nx - 2)  # (np.clip costs more on small arrays)
        j = np.minimum(np.maximum(np.floor(gy), 0.0), self.ny - 2)
        fx, fy = gx - i, gy - j
        lower = fx >= fy
        flat = (j * self.nx + i).astype(np.intp)
        d = self._depth
        z00, z11 = d[flat], d[flat + self.nx + 1]
        z_side = d[flat + np.where(lower, 1, self.nx)]  # z10 on the lower triangle, z01 on the upper
        p_side, q_side = z_side - z00, z11 - z_side
        return z00 + np.maximum(fx, fy) * p_side + np.minimum(fx, fy) * q_side, p_side, q_side, lower

    def _depth_at(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        return self._triangle(gx, gy)[0]


@dataclass
class Rays:
    """Segments from o to o + delta, in world and grid coordinates, with what the bounds need."""

    o: np.ndarray  # (M, 3) origins
    delta: np.ndarray  # (M, 3) origin to end
    g0: np.ndarray  # (M, 2) origin in grid coordinates (x / dx, y / dy)
    dg: np.ndarray  # (M, 2) origin to end in grid coordinates
    s0: np.ndarray  # (M,) where the segment enters the grid's extent (0 if it starts inside)
    h0: np.ndarray  # (M,) height over the surface there
    length_h: np.ndarray  # (M,) horizontal length
    unit_h: np.ndarray  # (M, 2) horizontal direction
    drop: np.ndarray  # (M,) origin z minus end z

    def subset(self, rows: np.ndarray) -> Rays:
        return Rays(**{name: value[rows] for name, value in vars(self).items()})


def _square_bounds(seabed: SeabedMap) -> np.ndarray:
    """(5, ny-1, nx-1) per grid square: max and -min of dD/dx, max and -min of dD/dy over its two
    triangles (D the depth, per m), and minus its shallowest depth: all as maxima."""
    d = seabed.depths
    dx, dy = seabed.spacing
    z00, z10, z01, z11 = d[:-1, :-1], d[:-1, 1:], d[1:, :-1], d[1:, 1:]
    gx_lower, gy_lower = (z10 - z00) / dx, (z11 - z10) / dy
    gx_upper, gy_upper = (z11 - z01) / dx, (z01 - z00) / dy
    shallowest = np.minimum(np.minimum(z00, z10), np.minimum(z01, z11))
    return np.stack([
        np.maximum(gx_lower, gx_upper), -np.minimum(gx_lower, gx_upper),
        np.maximum(gy_lower, gy_upper), -np.minimum(gy_lower, gy_upper),
        -shallowest,
    ])


def _range_max_tables(values: np.ndarray) -> np.ndarray:
    """(levels, q, rows, cols): level l holds the max over the 2^l x 2^l squares of cells starting
    at each (row, col), clipped at the grid's edge (a square sparse table: any box's max from 4
    look-ups)."""
    tables = [values]
    q, rows, cols = values.shape
    size = 1
    while size < max(rows, cols):
        t = tables[-1]
        padded = np.full((q, rows + size, cols + size), -np.inf)
        padded[:, :rows, :cols] = t
        nxt = np.maximum(np.maximum(padded[:, :rows, :cols], padded[:, size:, :cols]), np.maximum(padded[:, :rows, size:], padded[:, size:, size:]))
        tables.append(nxt)
        size *= 2
    return np.stack(tables)


def _range_max(tables: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(q, M) maxima over the boxes of cells [lo, hi] (inclusive (col, row) corners)."""
    span = (hi - lo + 1).max(axis=1)
    level = np.ceil(np.log2(span)).astype(np.intp)
    size = 1 << level
    far = np.maximum(hi - size[:, None] + 1, 0)
    (x0, y0), (x1, y1) = lo.T, far.T
    out = np.maximum(tables[level, :, y0, x0], tables[level, :, y0, x1])
    return np.maximum(out, np.maximum(tables[level, :, y1, x0], tables[level, :, y1, x1])).T
