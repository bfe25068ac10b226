"""Exact first hits of straight segments on the triangulated seabed, traced by a compiled kernel.

The surface is SeabedMap's triangulation: grid squares split along their (x0, y0)-(x1, y1)
diagonal. Along a segment the surface is linear between consecutive crossings of the grid lines
(x = i dx, y = j dy) and of the diagonals (x/dx - y/dy = integer), so the segment's height over the
surface, h(s), is piecewise linear in the segment parameter s with those crossings as its only
breakpoints. The first root lies between the first breakpoint where h has left the sign it had at
the start (s_next) and the breakpoint just before it (s_prev): two masked reductions over the
crossings in any order (no sort, no march), then linear interpolation between the two, exactly.

Most segments need no crossings at all. Above the seabed's shallowest point a segment cannot hit;
over the box of grid squares the rest of it crosses, exact range maxima of the squares' slopes
(a 2-D sparse table) bound how fast the depth can grow along the segment, and where the segment
descends faster, h > 0 all the way to its end: the end is its first hit. Only the rest is traced.

This stands in for MuJoCo's ray query against the seabed mesh in the sonar: that query is most of
a scan's cost, and the mesh holds the same triangulation (its float32 vertices the only difference).
The kernels are numba's (compiled on first use, cached beside the source): at a few hundred rays,
numpy's per-call cost, not the arithmetic, was the tracer's.
"""
from __future__ import annotations

import numba
import numpy as np

from acsla.seabed import SeabedMap

START_MARGIN = 0.999  # a height bound's s_start is pulled back so that h(s_start) > 0 strictly
CERTAIN = 1e-9  # m per unit s: a segment whose proven clearance rate exceeds this hits only at its end
BLOCK = 8  # grid squares per side of the coarse blocks whose bounds are tried first


class SeabedTracer:
    """First intersections of many segments with one seabed, one compiled pass per segment.

    The kernel reproduces the vectorised numpy form it replaced operation for operation
    (tests/reference_tracer.py keeps that form; the tests compare the two byte for byte), so
    every scan is the one that form gave, at a tenth of its cost on a scan's few hundred rays."""

    def __init__(self, seabed: SeabedMap):
        self.ny, self.nx = seabed.shape
        self._per_grid = 1.0 / np.array(seabed.spacing)
        self._top = np.array([self.nx - 1, self.ny - 1], dtype=float)
        self._depth = np.ascontiguousarray(seabed.depths, dtype=float).ravel()  # row-major, positive down
        self._highest = -seabed.min_depth  # z of the shallowest point
        self._tables, self._levels = _box_tables(seabed.depths)
        self._blocks = _block_bounds(seabed.depths)

    def first_hit(self, origins: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(M,) distance from each origin to the segment's first point on the seabed.

        Each end must lie on the surface (as a sonar's cell point does): h = 0 there, so every
        segment hits. The part of a segment outside the grid's extent meets no seabed."""
        o = np.ascontiguousarray(origins, dtype=float)
        return self.first_hit_along(o, np.asarray(ends, dtype=float) - o)

    def first_hit_along(self, origins: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """first_hit of the segments origins -> origins + delta, for a caller that has the
        contiguous (M, 3) float arrays already (the sonar's scan: no second subtraction)."""
        length = np.sqrt(np.einsum("mk,mk->m", delta, delta))
        s = _first_hits(origins, delta, self._per_grid, self._top, self._depth, self.nx, self.ny, float(self._highest), self._tables, self._levels, self._blocks)
        return s * length


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _first_hits(o, delta, per_grid, top, depth, nx, ny, highest, tables, levels, blocks):  # pragma: no cover - compiled
    """Segment parameter s in [0, 1] of each segment's first root of h (its height over the
    surface): the bound pass, then the trace of the rest, one segment at a time."""
    m = o.shape[0]
    out = np.ones(m)
    rows, cols = ny - 1, nx - 1
    scratch_s = np.empty(64)
    scratch_h = np.empty(64)
    b = np.empty(4)
    first = np.empty(3)
    inv = np.empty(3)
    count = np.empty(3, np.int64)
    for r in range(m):
        gx, gy = o[r, 0] * per_grid[0], o[r, 1] * per_grid[1]
        dgx, dgy = delta[r, 0] * per_grid[0], delta[r, 1] * per_grid[1]
        z0, dz = o[r, 2], delta[r, 2]
        # where the segment enters the grid's extent (its end lies inside)
        s0 = 0.0
        if gx < 0 or gx > top[0] or gy < 0 or gy > top[1]:
            ex = -gx / dgx if gx < 0 else ((top[0] - gx) / dgx if gx > top[0] else 0.0)
            ey = -gy / dgy if gy < 0 else ((top[1] - gy) / dgy if gy > top[1] else 0.0)
            s0 = min(max(max(ex, ey), 0.0), 1.0)
        # above the seabed's shallowest point h > 0: only the rest of the segment can hit
        clear = (z0 - highest) * START_MARGIN
        drop = -dz
        above = min(clear / drop, 1.0) if (clear > 0 and drop > 0) else 0.0
        s0 = max(s0, above)
        # the squares' slope maxima over the box the rest of the segment spans (4 table rows)
        ax, ay = gx + s0 * dgx, gy + s0 * dgy
        bx, by = gx + dgx, gy + dgy
        ia = int(min(max(np.floor(ax), 0.0), top[0] - 1)); ib = int(min(max(np.floor(bx), 0.0), top[0] - 1))
        ja = int(min(max(np.floor(ay), 0.0), top[1] - 1)); jb = int(min(max(np.floor(by), 0.0), top[1] - 1))
        lo_x, hi_x = min(ia, ib), max(ia, ib)
        lo_y, hi_y = min(ja, jb), max(ja, jb)
        # First the coarse blocks' bounds (>= the box's, so a proof with them is a proof with the
        # box's, and the outcome below is the same): most segments are settled here in cache.
        for q in range(4):
            b[q] = -np.inf
        for by in range(lo_y // BLOCK, hi_y // BLOCK + 1):
            for bx in range(lo_x // BLOCK, hi_x // BLOCK + 1):
                for q in range(4):
                    b[q] = max(b[q], blocks[by, bx, q])
        q_upper = max(b[0] * dgx, b[1] * -dgx) + max(b[2] * dgy, b[3] * -dgy)
        if not (drop - q_upper <= CERTAIN):
            continue
        lx = _floor_log2(hi_x - lo_x + 1)
        ly = _floor_log2(hi_y - lo_y + 1)
        far_x, far_y = hi_x - (1 << lx) + 1, hi_y - (1 << ly) + 1
        table = (lx * levels + ly) * rows
        for q in range(4):
            v00 = tables[(table + lo_y) * cols + lo_x, q]
            v01 = tables[(table + lo_y) * cols + far_x, q]
            v10 = tables[(table + far_y) * cols + lo_x, q]
            v11 = tables[(table + far_y) * cols + far_x, q]
            b[q] = max(max(v00, v01), max(v10, v11))
        # the depth's rate along the segment is at most q_max; from the end (h = 0)
        # h(s) >= (1 - s)(drop - q_max): h > 0 before it if drop > q_max
        q_max = max(b[0] * dgx, b[1] * -dgx) + max(b[2] * dgy, b[3] * -dgy)
        if not (drop - q_max <= CERTAIN):
            continue
        # the breakpoints: the start, the crossings of the x, y and diagonal lines, the end
        c0 = (gx, gy, gx - gy)
        dc = (dgx, dgy, dgx - dgy)
        for f in range(3):
            a = c0[f] + s0 * dc[f]
            e = c0[f] + dc[f]
            first[f] = np.floor(min(a, e)) + 1.0
            count[f] = int(max(np.ceil(max(a, e)) - first[f], 0.0))
            inv[f] = 1.0 / dc[f] if count[f] > 0 else 0.0
        total = count[0] + count[1] + count[2] + 2
        if total > scratch_s.size:
            scratch_s = np.empty(2 * total)
            scratch_h = np.empty(2 * total)
        scratch_s[0] = s0
        scratch_s[total - 1] = 1.0
        c = 0
        before = 0
        for f in range(3):
            offset = (first[f] - before - c0[f]) * inv[f]
            for _ in range(count[f]):
                scratch_s[c + 1] = offset + c * inv[f]
                c += 1
            before += count[f]
        for k in range(total - 1):
            s = scratch_s[k]
            scratch_h[k] = z0 + s * dz + _depth_at(depth, nx, ny, gx + s * dgx, gy + s * dgy)
        scratch_h[total - 1] = 0.0  # the end lies on the surface by construction
        sign = -1.0 if scratch_h[0] < 0 else 1.0  # a start under the surface: the first hit is where h turns positive
        s_next, h_next = np.inf, np.inf
        for k in range(total):
            h = scratch_h[k] * sign
            scratch_h[k] = h
            if h <= 0:
                s = scratch_s[k]
                if s < s_next:
                    s_next, h_next = s, h
                elif s == s_next:
                    h_next = min(h_next, h)
        s_prev, h_prev = -np.inf, -np.inf
        for k in range(total):
            s = scratch_s[k]
            if s < s_next:
                if s > s_prev:
                    s_prev, h_prev = s, scratch_h[k]
                elif s == s_prev:
                    h_prev = max(h_prev, scratch_h[k])
            elif s_prev == -np.inf:  # none before yet: the reference's max over -inf ties
                h_prev = max(h_prev, scratch_h[k])
        if not np.isfinite(s_prev):  # none before: the start is on the surface
            s_prev = s_next
        gap = h_prev - h_next  # > 0 but where the start is itself on the surface
        out[r] = s_prev + (h_prev / gap) * (s_next - s_prev) if gap > 0 else s_next
    return out


@numba.njit(cache=True, nogil=True)
def _floor_log2(n):  # pragma: no cover - compiled
    level = 0
    while n > 1:
        n >>= 1
        level += 1
    return level


@numba.njit(cache=True, nogil=True)
def _depth_at(depth, nx, ny, gx, gy):  # pragma: no cover - compiled
    """Depth of the triangulated surface at grid coordinates (clamped to the grid)."""
    i = min(max(np.floor(gx), 0.0), nx - 2)
    j = min(max(np.floor(gy), 0.0), ny - 2)
    fx, fy = gx - i, gy - j
    flat = int(j * nx + i)
    z00, z11 = depth[flat], depth[flat + nx + 1]
    z_side = depth[flat + (1 if fx >= fy else nx)]  # z10 on the lower triangle, z01 on the upper
    return z00 + max(fx, fy) * (z_side - z00) + min(fx, fy) * (z11 - z_side)


def _square_bounds(depths: np.ndarray) -> np.ndarray:
    """(4, ny-1, nx-1) per grid square: max and -min of the depth's step per grid step in x, and
    the same in y, over its two triangles: all as maxima."""
    z00, z10, z01, z11 = depths[:-1, :-1], depths[:-1, 1:], depths[1:, :-1], depths[1:, 1:]
    gx_lower, gy_lower = z10 - z00, z11 - z10
    gx_upper, gy_upper = z11 - z01, z01 - z00
    return np.stack([
        np.maximum(gx_lower, gx_upper), -np.minimum(gx_lower, gx_upper),
        np.maximum(gy_lower, gy_upper), -np.minimum(gy_lower, gy_upper),
    ])


_TABLES: dict[int, tuple[np.ndarray, np.ndarray, int, np.ndarray]] = {}  # id(depths) -> (depths, tables, levels, blocks)


def _box_tables(depths: np.ndarray) -> tuple[np.ndarray, int]:
    """A 2-D sparse table of _square_bounds, shared by the tracers of one depth grid (worlds of
    one scenario share their depth array): rows of q maxima, table (lx, ly) at
    (lx * levels + ly) * (rows * cols) holding the max over the 2^lx x 2^ly squares from each
    square (clipped at the edge). About 4 levels^2 rows cols floats: 20 MB for a 101 x 101 grid."""
    hit = _cached_tables(depths)
    return hit[1], hit[2]


def _block_bounds(depths: np.ndarray) -> np.ndarray:
    """(rows / BLOCK, cols / BLOCK, q) maxima of _square_bounds over blocks of BLOCK x BLOCK
    squares (rounded up at the far edges): a few kB that stay in cache, where the sparse table's
    20 MB do not."""
    hit = _cached_tables(depths)
    return hit[3]


def _cached_tables(depths: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    hit = _TABLES.get(id(depths))
    if hit is None or hit[0] is not depths:
        values = np.moveaxis(_square_bounds(depths), 0, -1)  # (rows, cols, q)
        rows, cols, q = values.shape
        levels = max(int(np.ceil(np.log2(max(rows, cols)))), 0) + 1
        tables = np.full((levels, levels, rows, cols, q), -np.inf)
        tables[0, 0] = values
        for lx in range(levels):
            if lx:
                w = 1 << (lx - 1)
                tables[lx, 0] = tables[lx - 1, 0]
                if w < cols:
                    tables[lx, 0, :, : cols - w] = np.maximum(tables[lx - 1, 0, :, : cols - w], tables[lx - 1, 0, :, w:])
            for ly in range(1, levels):
                h = 1 << (ly - 1)
                tables[lx, ly] = tables[lx, ly - 1]
                if h < rows:
                    tables[lx, ly, : rows - h] = np.maximum(tables[lx, ly - 1, : rows - h], tables[lx, ly - 1, h:])
        pad = (-rows % BLOCK, -cols % BLOCK)
        full = np.full((rows + pad[0], cols + pad[1], q), -np.inf)
        full[:rows, :cols] = values
        blocks = full.reshape((rows + pad[0]) // BLOCK, BLOCK, (cols + pad[1]) // BLOCK, BLOCK, q).max(axis=(1, 3))
        while len(_TABLES) >= 4:
            _TABLES.pop(next(iter(_TABLES)))
        hit = _TABLES[id(depths)] = (depths, tables.reshape(-1, q), levels, np.ascontiguousarray(blocks))
    return hit
