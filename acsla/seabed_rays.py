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

import numpy as np

from acsla.seabed import SeabedMap

START_MARGIN = 0.999  # a bound's s_start is pulled back so that h(s_start) > 0 strictly
CERTAIN = 1e-9  # m per unit s: a segment whose proven clearance rate exceeds this hits only at its end


class SeabedTracer:
    """First intersections of many segments with one seabed, vectorised over the segments.

    Numpy calls, not elements, dominate at a sonar scan's few hundred segments: the code keeps
    their count low (one bound pass, one ragged trace of all remaining segments)."""

    def __init__(self, seabed: SeabedMap):
        self.ny, self.nx = seabed.shape
        self._per_grid = 1.0 / np.array(seabed.spacing)
        self._top = np.array([self.nx - 1, self.ny - 1], dtype=float)
        self._depth = np.ascontiguousarray(seabed.depths, dtype=float).ravel()  # row-major, positive down
        tables = _range_max_tables(_square_bounds(seabed.depths))  # (levels, q, rows, cols)
        self._table_shape = tables.shape
        self._tables = np.ascontiguousarray(np.moveaxis(tables, 1, -1)).reshape(-1, tables.shape[1])  # q values per box

    def first_hit(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(M,) distance from each origin to the segment's first point on the seabed.

        Each end must lie on the surface (as a sonar's cell point does): h = 0 there, so every
        segment hits. The part of a segment outside the grid's extent meets no seabed."""
        o = np.asarray(origins, dtype=float)
        delta = np.asarray(ends, dtype=float) - o
        length = np.sqrt(np.einsum("mk,mk->m", delta, delta))
        g0, dg = o[:, :2] * self._per_grid, delta[:, :2] * self._per_grid
        s0 = self._entry(g0, dg)
        bounds = self._range_max(g0 + s0[:, None] * dg, g0 + dg)  # (M, 5)
        # Above the box's shallowest point h > 0: only the rest of the segment, in its own smaller
        # box, can hit (its slopes bound tighter).
        s0 = np.maximum(s0, np.minimum(START_MARGIN * (o[:, 2] - bounds[:, 4]) / -delta[:, 2], 1.0))
        bounds = self._range_max(g0 + s0[:, None] * dg, g0 + dg)
        # The depth's rate along the segment (per unit s) lies in [q_min, q_max] over its box.
        up, down = bounds[:, 0:4:2] * dg, bounds[:, 1:4:2] * -dg
        q_max = np.maximum(up, down).sum(axis=1)
        drop = -delta[:, 2]
        # From the end (h = 0): h(s) >= (1 - s)(drop - q_max), so h > 0 before it if drop > q_max.
        todo = np.flatnonzero(drop - q_max <= CERTAIN)
        if not todo.size:
            return length
        s = np.ones(len(o))
        q_min = np.minimum(up[todo], down[todo]).sum(axis=1)
        s[todo] = self._trace(o[todo], delta[todo], g0[todo], dg[todo], s0[todo], q_min, bounds[todo, 4])
        return s * length

    def _entry(self, g0: np.ndarray, dg: np.ndarray) -> np.ndarray:
        """Segment parameter where each segment enters the grid's extent (the ends lie inside)."""
        s0 = np.zeros(len(g0))
        outside = ((g0 < 0) | (g0 > self._top)).any(axis=1)
        if outside.any():  # enter where the last coordinate comes in
            g, d = g0[outside], dg[outside]
            with np.errstate(divide="ignore", invalid="ignore"):
                enter = np.where(g < 0, -g / d, np.where(g > self._top, (self._top - g) / d, 0.0))
            s0[outside] = np.minimum(np.maximum(enter.max(axis=1), 0.0), 1.0)
        return s0

    def _range_max(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(M, q) maxima over the boxes of grid squares spanned by points a and b (grid
        coordinates): the max over 4 squares of side 2^l that cover the box."""
        _, _, rows, cols = self._table_shape
        top = self._top - 1
        ends = np.minimum(np.maximum(np.floor(np.stack([a, b])), 0.0), top).astype(np.intp)  # (2, M, 2) squares
        lo, hi = np.minimum(ends[0], ends[1]), np.maximum(ends[0], ends[1])
        span = hi - lo
        level = np.frexp(np.maximum(span[:, 0], span[:, 1]))[1]  # ceil(log2(squares spanned))
        far = np.maximum(hi - np.left_shift(1, level)[:, None] + 1, 0)
        row = (level * rows)[:, None] + np.column_stack([lo[:, 1], far[:, 1]])  # (M, 2)
        box = (row * cols)[:, :, None] + np.column_stack([lo[:, 0], far[:, 0]])[:, None, :]  # (M, 2, 2)
        v = np.take(self._tables, box.reshape(-1), axis=0).reshape(len(a), 4, -1)
        return np.maximum(np.maximum(v[:, 0], v[:, 1]), np.maximum(v[:, 2], v[:, 3]))

    def _trace(self, o, delta, g0, dg, s0, q_min, neg_shallowest) -> np.ndarray:
        """s of the first root of h on [s0, 1] for each segment: the breakpoints of all segments
        as one ragged array (the start, the crossings of each family, the end)."""
        m = len(o)
        z0, dz = o[:, 2], delta[:, 2]
        g_start = g0 + s0[:, None] * dg
        h0 = z0 + s0 * dz + self._depth_at(g_start[:, 0], g_start[:, 1])
        # Before s_start, h > 0 is proven: from the start h(s) >= h0 - (s - s0)(drop - q_min), and
        # above the box's shallowest point h(s) >= z0 + d_min - s drop.
        fall = -dz - q_min
        by_slope = np.divide(h0, fall, out=np.ones_like(fall), where=fall > 0)
        by_height = (z0 - neg_shallowest) / -dz - s0
        s_start = np.where(h0 > 0, s0 + START_MARGIN * np.minimum(np.maximum(np.maximum(by_slope, by_height), 0.0), 1.0 - s0), s0)
        c0 = np.column_stack([g0, g0[:, 0] - g0[:, 1]])  # x, y and diagonal coordinates
        dc = np.column_stack([dg, dg[:, 0] - dg[:, 1]])
        a, b = c0 + s_start[:, None] * dc, c0 + dc
        first = np.floor(np.minimum(a, b)) + 1.0
        count = np.maximum(np.ceil(np.maximum(a, b)) - first, 0.0).astype(np.intp)  # lines strictly between
        inv = np.divide(1.0, dc, out=np.zeros_like(dc), where=count > 0)
        before = np.cumsum(count, axis=1) - count  # crossings of the earlier families
        per_ray = before[:, 2] + count[:, 2] + 2
        head = np.cumsum(per_ray) - per_ray
        ray = np.repeat(np.arange(m), per_ray)
        c = np.arange(head[-1] + per_ray[-1]) - head[ray] - 1  # -1 at the start
        family = (c >= before[:, 1][ray]).astype(np.intp) + (c >= before[:, 2][ray])
        at = ray * 3 + family
        offset = ((first - before - c0) * inv).ravel()
        s = offset[at] + c * inv.ravel()[at]
        tail = head + per_ray - 1
        s[head], s[tail] = s_start, 1.0
        h = z0[ray] + s * dz[ray] + self._depth_at(g0[:, 0][ray] + s * dg[:, 0][ray], g0[:, 1][ray] + s * dg[:, 1][ray])
        h[tail] = 0.0  # the end lies on the surface by construction
        h[head] = np.where(s_start > s0, np.abs(h[head]), h[head])  # proven positive there (rounding aside)
        below = h[head] < 0
        if below.any():  # a start under the surface: its first hit is where h turns positive
            h *= np.where(below, -1.0, 1.0)[ray]
        after = np.where(h <= 0, s, np.inf)
        s_next = np.minimum.reduceat(after, head)
        h_next = np.minimum.reduceat(np.where(after == s_next[ray], h, np.inf), head)
        earlier = np.where(s < s_next[ray], s, -np.inf)
        s_prev = np.maximum.reduceat(earlier, head)
        h_prev = np.maximum.reduceat(np.where(earlier == s_prev[ray], h, -np.inf), head)
        drop = h_prev - h_next  # > 0 but where the start is itself on the surface
        frac = np.divide(h_prev, drop, out=np.zeros_like(drop), where=drop > 0)
        return np.where(drop > 0, s_prev + frac * (s_next - s_prev), s_next)

    def _depth_at(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Depth of the triangulated surface at grid coordinates (clamped to the grid)."""
        i = np.minimum(np.maximum(np.floor(gx), 0.0), self.nx - 2)  # (np.clip costs more on small arrays)
        j = np.minimum(np.maximum(np.floor(gy), 0.0), self.ny - 2)
        fx, fy = gx - i, gy - j
        flat = (j * self.nx + i).astype(np.intp)
        d = self._depth
        z00, z11 = d[flat], d[flat + self.nx + 1]
        z_side = d[flat + np.where(fx >= fy, 1, self.nx)]  # z10 on the lower triangle, z01 on the upper
        return z00 + np.maximum(fx, fy) * (z_side - z00) + np.minimum(fx, fy) * (z11 - z_side)


def _square_bounds(depths: np.ndarray) -> np.ndarray:
    """(5, ny-1, nx-1) per grid square: max and -min of the depth's step per grid step in x, the
    same in y, over its two triangles, and minus its shallowest depth: all as maxima."""
    z00, z10, z01, z11 = depths[:-1, :-1], depths[:-1, 1:], depths[1:, :-1], depths[1:, 1:]
    gx_lower, gy_lower = z10 - z00, z11 - z10
    gx_upper, gy_upper = z11 - z01, z01 - z00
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
