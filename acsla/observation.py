"""What each AUV's policy sees (SPEC §5): its fused map, where it is, who is near, its heading."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from acsla.fusion import heard_table


@numba.njit(cache=True, nogil=True)
def _bump_exponents(centres, grid_x, grid_y, divisor, zero_below):  # pragma: no cover - compiled
    """The exponents of a unit Gaussian at each centre on the (M, H, W) grid maps, ((x - cx)^2 +
    (y - cy)^2) / divisor with divisor = -2 sigma^2 (the sign on the divisor: the same bits as
    -(...) / 2 sigma^2), and their flat indices: only those at or above `zero_below` (below it
    the bump rounds to 0 in float32). The caller takes numpy's exp of them."""
    m, h, w = centres.shape[0], grid_y.size, grid_x.size
    values = np.empty(m * h * w)
    index = np.empty(m * h * w, dtype=np.int64)
    dx, block = np.empty(w), np.empty((h, w))
    j = 0
    for i in range(m):
        _grid_exponents(grid_x, grid_y, centres[i, 0], centres[i, 1], divisor, dx, block)
        for row in range(h):
            for col in range(w):
                e = block[row, col]
                if not e < zero_below:  # (NaN kept)
                    values[j] = e
                    index[j] = (i * h + row) * w + col
                    j += 1
    return values[:j], index[:j]


@numba.njit(cache=True, nogil=True)
def _grid_exponents(grid_x, grid_y, cx, cy, divisor, dx, out):  # pragma: no cover - compiled
    """out[row, col] = ((grid_x[col] - cx)^2 + (grid_y[row] - cy)^2) / divisor (`dx`: scratch of
    grid_x's size), the arithmetic of numpy's broadcast form in its order."""
    for col in range(grid_x.size):
        d = grid_x[col] - cx
        dx[col] = d * d
    for row in range(grid_y.size):
        d = grid_y[row] - cy
        dy = d * d
        for col in range(grid_x.size):
            out[row, col] = (dx[col] + dy) / divisor


@numba.njit(cache=True, nogil=True)
def _scatter(values, index, out):  # pragma: no cover - compiled
    """out (zeroed here) takes `values` at the flat `index`, rounded to out's float32."""
    flat = out.reshape(-1)
    flat[:] = 0.0
    for j in range(index.size):
        flat[index[j]] = values[j]


@numba.njit(cache=True, nogil=True)
def _cooperation_exponents(xy, others, real, reach, offsets, divisor):  # pragma: no cover - compiled
    """Each AUV's heard others as seen from it, `rel` (N, K, 2); which slots show on its
    cooperation map (real, |dx| and |dy| within `reach`); and the exponents of the bumps of the
    slots that show, (shown, 2R, 2R) in slot order (_bump_exponents' arithmetic)."""
    n, k = others.shape
    size = offsets.size
    rel = np.empty((n, k, 2))
    shows = np.zeros((n, k), dtype=np.bool_)
    count = 0
    for i in range(n):
        for slot in range(k):
            o = others[i, slot]
            x, y = xy[o, 0] - xy[i, 0], xy[o, 1] - xy[i, 1]
            rel[i, slot, 0], rel[i, slot, 1] = x, y
            if real[i, slot] and abs(x) <= reach and abs(y) <= reach:
                shows[i, slot] = True
                count += 1
    exponent = np.empty((count, size, size))
    dx = np.empty(size)
    j = 0
    for i in range(n):
        for slot in range(k):
            if not shows[i, slot]:
                continue
            _grid_exponents(offsets, offsets, rel[i, slot, 0], rel[i, slot, 1], divisor, dx, exponent[j])
            j += 1
    return rel, shows, exponent


@numba.njit(cache=True, nogil=True)
def _slot_sums(bumps, shows, out):  # pragma: no cover - compiled
    """out[i] = the sum of the bumps of i's slots that show, in ascending slot, from 0.0: the bits
    of numpy's sum over all K slots with zeros where a slot does not show (+0.0 adds nothing to a
    bump, which is never -0.0)."""
    n, k = shows.shape
    size = out.shape[1] * out.shape[2]
    flat = bumps.reshape(-1, size)
    total = np.empty(size)
    j = 0
    for i in range(n):
        total[:] = 0.0
        for slot in range(k):
            if shows[i, slot]:
                for cell in range(size):
                    total[cell] += flat[j, cell]
                j += 1
        row = out.shape[2]
        for cell in range(size):
            out[i, cell // row, cell % row] = total[cell]


EGO_CHANNELS = ("uncertainty", "undecided", "inside", "teammates")
ROUTE_CHANNEL = "route"  # the fifth, with observation.route


@dataclass(frozen=True)
class RouteView:
    """How the survey plan is drawn on the egocentric view (scenario.Observation.route_*)."""

    length: float  # m of route shown
    width: float  # m, the line's Gaussian sigma
    fade: float  # the value falls from 1 to 1 - fade along `length`


def float32_zero_below(terms: int) -> float:
    """An exponent below which `terms` Gaussian terms sum to less than 2^-150, which float32 rounds
    to 0 (with a margin for exp's last-bit error): those sums need not be computed."""
    return math.log(2.0**-150 / max(terms, 1)) - 0.5


class _EgoTables:
    """Per team size: the egocentric view's lookup tables and work arrays (built once per size)."""

    def __init__(self, b: "ObservationBuilder", n: int):
        m, s = b.ego_offsets.shape
        self.k = m * m
        # A view cell's k samples sum to the count undecided + (k + 1) inside: its two channels
        # are one lookup each.
        counts = np.arange(self.k * (self.k + 2) + 1)
        self.undecided = (counts % (self.k + 1) > 0).astype(np.float32)
        self.inside = ((counts // (self.k + 1)) / self.k).astype(np.float32)  # as the mean of k ones and zeros
        self.axes = np.empty((n, 2, 2))  # [i, 0]: ahead (cos, sin), [i, 1]: left (-sin, cos)
        self.samples = np.empty((n, s * s, self.k) if self.k >= 8 else (n, 1, 1))  # each view cell's samples of 4P(1-P), for k >= 8


@numba.njit(cache=True, nogil=True)
def _ego_samples(P, xy, axes, offsets, cell_size, nx, ny, p_minus, p_plus, sequential, undecided, inside, out, samples):  # pragma: no cover - compiled
    """Per view cell of each AUV: its m x m samples' mean 4P(1-P) (0 outside the region) into
    out[:, 0] when k < 8 (np.mean's order there: one sample after the other), every sample into
    `samples` otherwise (np.mean's tree order is left to numpy); and from the count undecided +
    (k + 1) inside, the undecided and inside channels (out[:, 1], out[:, 2]) by table. A sample (a, b) of view cell (row, col) sits at x + ahead cos - left sin,
    y + ahead sin + left cos, each a sum of a per-row and a per-column term (ahead =
    offsets[a, row], left = offsets[b, col]), formed in that order. Also fills axes[:, 1], the
    left unit vectors (-sin, cos), from axes[:, 0]."""
    n = xy.shape[0]
    m, s = offsets.shape
    k = m * m
    scale = cell_size[0] != 1.0 or cell_size[1] != 1.0  # x / 1 is x
    for i in range(n):
        x0, y0 = xy[i, 0], xy[i, 1]
        c, sn = axes[i, 0, 0], axes[i, 0, 1]
        ms, mc = -sn, c
        axes[i, 1, 0], axes[i, 1, 1] = ms, mc
        for row in range(s):
            for col in range(s):
                total = 0.0
                count = 0
                j = 0
                for a in range(m):
                    ahead = offsets[a, row]
                    px_row, py_row = ahead * c + x0, ahead * sn + y0
                    for b in range(m):
                        left = offsets[b, col]
                        px, py = px_row + left * ms, py_row + left * mc
                        if scale:
                            px, py = px / cell_size[0], py / cell_size[1]
                        value = 0.0
                        if px >= 0.0 and px < nx and py >= 0.0 and py < ny:  # 0 <= floor(p) < n, NaN out
                            p = P[i, int(py) * nx + int(px)]  # truncation is floor there
                            value = 4.0 * p * (1.0 - p)
                            count += k + 1 + (1 if (p >= p_minus and p <= p_plus) else 0)
                        if j == 0:
                            total = value
                        else:
                            total += value
                        if not sequential:
                            samples[i, row * s + col, j] = value
                        j += 1
                if sequential:
                    out[i, 0, row, col] = total / k
                out[i, 1, row, col] = undecided[count]
                out[i, 2, row, col] = inside[count]


class ObservationBuilder:
    """Builds the per-AUV observation dict for one team; arrays are float32, leading axis N."""

    def __init__(self, cells: tuple[int, int], cell_size: tuple[float, float], comm_radius: float, position_sigma: float, neighbour_sigma: float, ego_cells: int = 25, ego_resolution: float = 2.0, thresholds: tuple[float, float] = (0.01, 0.99), route: RouteView | None = None):
        self.nx, self.ny = cells
        self.cell_size = np.asarray(cell_size, dtype=float)
        self.centres_x = (np.arange(self.nx) + 0.5) * cell_size[0]
        self.centres_y = (np.arange(self.ny) + 0.5) * cell_size[1]
        # The cooperation map: 2 R_c x 2 R_c cells centred on the AUV (SPEC §5).
        self.half = int(math.ceil(comm_radius / min(cell_size)))
        offsets = (np.arange(2 * self.half) - self.half + 0.5) * min(cell_size)
        self.offsets = offsets
        self.position_sigma = position_sigma * min(cell_size)
        self.neighbour_sigma = neighbour_sigma * min(cell_size)
        # The egocentric view: row 0 is farthest ahead, column 0 farthest to the left. Each view
        # cell averages m x m samples of the map so that no map cell is skipped. A sample sits at
        # (centre of its view row + sub-offset a) ahead and (centre of its column + sub-offset b)
        # to the left, so its map point, x + ahead cos - left sin and y + ahead sin + left cos, is
        # one sum of a per-row and a per-column term: (m, S) tables, combined into (m, m, S, S)
        # samples stored sample-major (the mean over a cell's samples then adds whole blocks).
        self.ego_cells = ego_cells
        centres = (ego_cells / 2 - np.arange(ego_cells) - 0.5) * ego_resolution  # ahead / left, metres
        m = math.ceil(ego_resolution / min(cell_size))
        sub = ((np.arange(m) + 0.5) / m - 0.5) * ego_resolution
        self.ego_offsets = sub[:, None] + centres[None, :]  # (m, S): [a, row] ahead, [b, column] left
        self.ego_samples = m * m
        self.ego_centres = centres
        self.p_minus, self.p_plus = thresholds
        self._cooperation_reach = self.half * float(min(cell_size))  # |dx|, |dy| of a neighbour on the map
        self._ego_tables: dict[int, _EgoTables] = {}
        self._position_divisor = -(2 * self.position_sigma**2)  # gaussian bumps' exponent divisors
        self._neighbour_divisor = -(2 * self.neighbour_sigma**2)
        self._zero_below_one = float32_zero_below(1)  # a single bump under this exponent is 0 in float32
        self.route = route
        self.channels = EGO_CHANNELS + ((ROUTE_CHANNEL,) if route is not None else ())

    @property
    def ego_shape(self) -> tuple[int, int, int]:
        return len(self.channels), self.ego_cells, self.ego_cells

    @property
    def cooperation_shape(self) -> tuple[int, int]:
        return 2 * self.half, 2 * self.half

    def build(self, P: np.ndarray, positions: np.ndarray, headings: np.ndarray, heard: np.ndarray, table: tuple[np.ndarray, np.ndarray] | None = None, route: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """`heard` [i, j]: AUV i heard AUV j this step; only those appear on i's cooperation map
        (an AUV knows where the others are from their messages). `table`: fusion's heard_table of
        the heard others (padded with i itself), if the caller has it. `route`: each AUV's plan
        ahead as (N, M, 2) polyline vertices and (N, M) bool (False: past its end; a row with
        fewer than two shows nothing), required when the builder draws the route."""
        n = len(positions)
        xy = np.ascontiguousarray(positions[:, :2], dtype=float)
        position = np.empty((n, self.ny, self.nx), dtype=np.float32)
        exponent, index = _bump_exponents(xy, self.centres_x, self.centres_y, self._position_divisor, self._zero_below_one)
        _scatter(np.exp(exponent, out=exponent), index, position)  # numpy's exp, rounded to float32 as astype rounds
        # Bumps only for the heard AUVs (a padded table, (N, K)) that show on the map.
        others, real = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None]) if table is None else table
        rel, shows, bumps = _cooperation_exponents(xy, others, real, self._cooperation_reach, self.offsets, self._neighbour_divisor)  # rel [i, k]: the k-th heard AUV seen from i
        np.exp(bumps, out=bumps)
        cooperation = np.empty((n, *self.cooperation_shape), dtype=np.float32)
        _slot_sums(bumps, shows, cooperation)  # in ascending k, as the dense sum over all pairs
        ego = self.egocentric(P, xy, headings, rel, real, len(self.channels))
        if self.route is not None:
            if route is None:
                raise ValueError("this observation draws the survey route (observation.route): build() needs `route`")
            ego[:, len(EGO_CHANNELS)] = self.route_view(*route, xy, self._ego_tables[n].axes)
        heading = self._ego_tables[n].axes[:, 0, ::-1].astype(np.float32)  # sin, cos of the headings
        return {
            "belief": P.reshape(n, self.ny, self.nx).astype(np.float32),
            "position": position,
            "cooperation": cooperation,
            "heading": heading,
            "ego": ego,
        }

    def egocentric(self, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, rel: np.ndarray, real: np.ndarray, channels: int = len(EGO_CHANNELS)) -> np.ndarray:
        """(N, channels, S, S) float32, the first four filled: per view cell, the mean uncertainty
        4P(1-P) of the AUV's map (0 outside the region); 1 if any map cell there is undecided
        (P- <= P <= P+: the episode waits for it, however faint its uncertainty); the share inside
        the region; bumps at heard teammates (`rel` [i, k]: the k-th heard one seen from i, where
        `real`). Further channels are the caller's to fill."""
        n, s = len(xy), self.ego_cells
        t = self._ego_tables.get(n)
        if t is None:
            t = self._ego_tables[n] = _EgoTables(self, n)
        axes = t.axes
        np.cos(headings, out=axes[:, 0, 0])  # numpy's trigonometry, whatever the kernel's libm
        np.sin(headings, out=axes[:, 0, 1])
        out = np.empty((n, channels, s, s), dtype=np.float32)
        sequential = t.k < 8
        _ego_samples(np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(xy, dtype=float), axes, self.ego_offsets, self.cell_size, self.nx, self.ny, float(self.p_minus), float(self.p_plus), sequential, t.undecided, t.inside, out, t.samples)
        if not sequential:  # np.mean adds 8 or more in a tree: take the mean the same way
            out[:, 0] = t.samples.mean(-1).reshape(n, s, s)
        self._teammates(rel, real, axes, out)
        return out

    def route_view(self, vertices: np.ndarray, real: np.ndarray, xy: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """(N, S, S) float32: per view cell, exp(-d^2 / 2 width^2) (1 - fade s / length), d its
        distance to the polyline and s the route's length to the nearest point on it. Few
        segments and 625 cells per AUV: plain numpy."""
        r = self.route
        c = self.ego_centres
        if vertices.shape[1] < 2:
            return np.zeros((len(xy), len(c), len(c)), dtype=np.float32)
        points = xy[:, None, None, :] + c[None, :, None, None] * axes[:, None, None, 0, :] + c[None, None, :, None] * axes[:, None, None, 1, :]
        a, leg = vertices[:, :-1], np.diff(vertices, axis=1)  # (N, M - 1, 2)
        length2 = (leg**2).sum(-1)
        lengths = np.sqrt(length2)
        start = np.cumsum(lengths, axis=1) - lengths  # the route's length at each segment's start
        rel = points[:, None] - a[:, :, None, None, :]  # (N, M - 1, S, S, 2)
        t = np.clip((rel * leg[:, :, None, None, :]).sum(-1) / np.maximum(length2, 1e-12)[:, :, None, None], 0.0, 1.0)
        d2 = ((rel - t[..., None] * leg[:, :, None, None, :]) ** 2).sum(-1)
        d2 = np.where((real[:, 1:] & real[:, :-1])[:, :, None, None], d2, np.inf)
        nearest = d2.argmin(axis=1)[:, None]  # (N, 1, S, S)
        d2 = np.take_along_axis(d2, nearest, 1)[:, 0]
        s = np.take_along_axis(start[:, :, None, None] + t * lengths[:, :, None, None], nearest, 1)[:, 0]
        value = np.exp(-d2 / (2 * r.width**2)) * (1 - r.fade * np.minimum(s / r.length, 1.0))
        return value.astype(np.float32)

    def _teammates(self, rel: np.ndarray, real: np.ndarray, axes: np.ndarray, out: np.ndarray) -> None:
        """Into out[:, 3]: the sum of the heard teammates' bumps on the view, in ascending k
        (`axes` [i]: AUV i's ahead and left unit vectors). Only view cells where some bump reaches
        float32 are computed (every slot's exp there, in one call); elsewhere the sum rounds to 0
        in float32 anyway."""
        if rel.shape[1] == 0:
            out[:, 3] = 0.0
            return
        exponent, shown = _teammate_exponents(rel, real, axes, self.ego_centres, self._neighbour_divisor, float32_zero_below(rel.shape[1]))
        np.exp(exponent, out=exponent)  # numpy's exp, as every result so far
        _teammate_sums(exponent, shown, real, out)


@numba.njit(cache=True, nogil=True)
def _teammate_exponents(rel, real, axes, centres, divisor, zero_below):  # pragma: no cover - compiled
    """The exponents of the heard teammates' bumps on each view at the view cells where some bump
    can reach float32 (`shown`, (N, S, S)), every real slot's there in turn: flat, by AUV, row,
    column, then slot. A padding slot is skipped: the numpy form placed its bump 50 sigmas away,
    exactly 0.0 on every view cell, which adds nothing to a sum. The heard AUV's place ahead of i
    is x cos + y sin, to its left -x sin + y cos; a view cell's exponent is ((c_row - ahead)^2 +
    (c_col - left)^2) / divisor, the sign on the divisor (the same bits as -(...) / 2σ²)."""
    n, k = rel.shape[0], rel.shape[1]
    s = centres.size
    exponent = np.empty((n, s, s, k))
    shown = np.zeros((n, s, s), dtype=np.bool_)
    rows, cols = np.empty(s), np.empty(s)
    count = 0
    for i in range(n):
        slots = 0
        for slot in range(k):
            if not real[i, slot]:
                continue
            x, y = rel[i, slot, 0], rel[i, slot, 1]
            ahead = x * axes[i, 0, 0] + y * axes[i, 0, 1]
            left = x * axes[i, 1, 0] + y * axes[i, 1, 1]
            for r in range(s):
                d = centres[r] - ahead
                rows[r] = d * d
                d = centres[r] - left
                cols[r] = d * d
            for r in range(s):
                for c in range(s):
                    e = (rows[r] + cols[c]) / divisor
                    exponent[i, r, c, slots] = e
                    if e >= zero_below and not shown[i, r, c]:
                        shown[i, r, c] = True
            slots += 1
        for r in range(s):
            for c in range(s):
                if shown[i, r, c]:
                    count += slots
    values = np.empty(count)
    j = 0
    for i in range(n):
        slots = 0
        for slot in range(k):
            if real[i, slot]:
                slots += 1
        for r in range(s):
            for c in range(s):
                if shown[i, r, c]:
                    for slot in range(slots):
                        values[j] = exponent[i, r, c, slot]
                        j += 1
    return values, shown


@numba.njit(cache=True, nogil=True)
def _teammate_sums(bumps, shown, real, out):  # pragma: no cover - compiled
    """out[i, 3] per view cell: its real slots' bumps summed in ascending slot where `shown` (the
    bits of numpy's sum over the K slots: 0.0 + b0 is b0, and a padding slot's 0.0 adds
    nothing), else 0."""
    n, s = shown.shape[0], shown.shape[1]
    j = 0
    for i in range(n):
        slots = 0
        for slot in range(real.shape[1]):
            if real[i, slot]:
                slots += 1
        for r in range(s):
            for c in range(s):
                total = 0.0
                if shown[i, r, c]:
                    for slot in range(slots):
                        total += bumps[j]
                        j += 1
                out[i, 3, r, c] = total
