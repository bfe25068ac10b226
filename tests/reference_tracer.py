"""The sonar's seabed tracer as it was written in numpy (acsla's until the compiled kernel replaced
it): the kernel must give these distances byte for byte, so that every scan, map and table is
the one this form gave. The reasoning behind the bound pass and the trace is in
acsla/seabed_rays.py."""
from __future__ import annotations

import numpy as np

from acsla.seabed_rays import CERTAIN, START_MARGIN, SeabedTracer


class NumpyTracer(SeabedTracer):
    """First intersections of many segments with one seabed, vectorised over the segments: one
    bound pass, then one ragged trace of all remaining segments (the breakpoints of each as one
    flat array, reduced per segment). The grid's tables are the kernel's (SeabedTracer's)."""

    def first_hit(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(M,) distance from each origin to the segment's first point on the seabed.

        Each end must lie on the surface (as a sonar's cell point does): h = 0 there, so every
        segment hits. The part of a segment outside the grid's extent meets no seabed."""
        o = np.asarray(origins, dtype=float)
        if not len(o):  # no segment (every sonar failed): the min() of the bound pass has no identity
            return np.zeros(0)
        delta = np.asarray(ends, dtype=float) - o
        length = np.sqrt(np.einsum("mk,mk->m", delta, delta))
        g0, dg = o[:, :2] * self._per_grid, delta[:, :2] * self._per_grid
        s0 = self._entry(g0, dg)
        # Above the seabed's shallowest point h > 0: only the rest of the segment can hit.
        s0 = np.maximum(s0, self._above(o[:, 2], self._highest, -delta[:, 2]))
        bounds = self._range_max(g0 + s0[:, None] * dg, g0 + dg)  # (M, 5) over the rest's box
        # The depth's rate along the segment (per unit s) is at most q_max over the box ...
        q_max = np.maximum(bounds[:, 0:4:2] * dg, bounds[:, 1:4:2] * -dg)
        q_max = q_max[:, 0] + q_max[:, 1]
        # ... and from the end (h = 0) h(s) >= (1 - s)(drop - q_max): h > 0 before it if drop > q_max.
        rows = np.flatnonzero(-delta[:, 2] - q_max <= CERTAIN)
        if not rows.size:
            return length
        s = np.ones(len(o))
        s[rows] = self._trace(o[rows], delta[rows], g0[rows], dg[rows], s0[rows])
        return s * length

    @staticmethod
    def _above(z0: np.ndarray, highest: np.ndarray | float, drop: np.ndarray) -> np.ndarray:
        """s before which a descending segment from z0 stays above the height `highest` (0 for a
        segment that starts below it or rises)."""
        clear = (z0 - highest) * START_MARGIN
        return np.where((clear > 0) & (drop > 0), np.minimum(clear / np.where(drop > 0, drop, 1.0), 1.0), 0.0)

    def _entry(self, g0: np.ndarray, dg: np.ndarray) -> np.ndarray:
        """Segment parameter where each segment enters the grid's extent (the ends lie inside)."""
        s0 = np.zeros(len(g0))
        if g0.min() >= 0 and (g0 <= self._top).all():  # the usual case, in two cheap calls
            return s0
        outside = ((g0 < 0) | (g0 > self._top)).any(axis=1)
        if outside.any():  # enter where the last coordinate comes in
            g, d = g0[outside], dg[outside]
            with np.errstate(divide="ignore", invalid="ignore"):
                enter = np.where(g < 0, -g / d, np.where(g > self._top, (self._top - g) / d, 0.0))
            s0[outside] = np.minimum(np.maximum(enter.max(axis=1), 0.0), 1.0)
        return s0

    def _range_max(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(M, q) maxima over the boxes of grid squares spanned by points a and b (grid
        coordinates): the max over 4 boxes of 2^lx x 2^ly squares whose union is the box."""
        rows, cols = self.ny - 1, self.nx - 1
        ends = np.minimum(np.maximum(np.floor(np.stack([a, b])), 0.0), self._top - 1).astype(np.intp)  # (2, M, 2) squares
        lo, hi = np.minimum(ends[0], ends[1]), np.maximum(ends[0], ends[1])
        level = np.frexp(hi - lo + 1)[1] - 1  # (M, 2) floor(log2(squares spanned)) in x and y
        far = hi - np.left_shift(1, level) + 1
        table = (level[:, 0] * self._levels + level[:, 1]) * rows
        row = table[:, None] + np.column_stack([lo[:, 1], far[:, 1]])  # (M, 2)
        box = (row * cols)[:, :, None] + np.column_stack([lo[:, 0], far[:, 0]])[:, None, :]  # (M, 2, 2)
        v = np.take(self._tables, box.reshape(-1), axis=0).reshape(len(a), 4, -1)
        return np.maximum(np.maximum(v[:, 0], v[:, 1]), np.maximum(v[:, 2], v[:, 3]))

    def _trace(self, o: np.ndarray, delta: np.ndarray, g0: np.ndarray, dg: np.ndarray, s_start: np.ndarray) -> np.ndarray:
        """s of the first root of h on [s_start, 1] for each segment: the breakpoints of all
        segments as one ragged array (the start, the crossings of each family, the end)."""
        m = len(o)
        z0, dz = o[:, 2], delta[:, 2]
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
        below = h[head] < 0
        if below.any():  # a start under the surface: its first hit is where h turns positive
            h *= np.where(below, -1.0, 1.0)[ray]
        after = np.where(h <= 0, s, np.inf)
        s_next = np.minimum.reduceat(after, head)
        h_next = np.minimum.reduceat(np.where(after == s_next[ray], h, np.inf), head)
        earlier = np.where(s < s_next[ray], s, -np.inf)
        s_prev = np.maximum.reduceat(earlier, head)
        h_prev = np.maximum.reduceat(np.where(earlier == s_prev[ray], h, -np.inf), head)
        s_prev = np.where(np.isfinite(s_prev), s_prev, s_next)  # none before: the start is on the surface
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
