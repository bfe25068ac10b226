"""What each AUV's policy sees (SPEC §5): its fused map, where it is, who is near, its heading."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from acsla.fusion import heard_table


def gaussian_bumps(centres: np.ndarray, grid_x: np.ndarray, grid_y: np.ndarray, sigma: float) -> np.ndarray:
    """(M, H, W) maps with a unit Gaussian at each centre (grid coordinates in the same units)."""
    dx = grid_x[None, None, :] - centres[:, 0, None, None]
    dy = grid_y[None, :, None] - centres[:, 1, None, None]
    dx *= dx  # x**2 is x * x
    dy *= dy
    exponent = dx + dy
    exponent /= -(2 * sigma**2)  # the sign on the divisor: the same bits, one pass fewer
    return np.exp(exponent, out=exponent)


EGO_CHANNELS = ("uncertainty", "undecided", "inside", "teammates")
ROUTE_CHANNEL = "route"  # the fifth, with observation.route


@dataclass(frozen=True)
class RouteView:
    """How the survey plan is drawn on the egocentric view (scenario.Observation.route_*)."""

    length: float  # m of route shown
    width: float  # m, the line's Gaussian sigma
    fade: float  # the value falls from 1 to 1 - fade along `length`

# A bump placed this far (in sigmas) from every grid point is exp(-(50^2)/2) = 0.0 exactly: slots
# that must not show (padding, out of range) go there instead of being masked after the exp.
FAR_SIGMAS = 50.0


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
    offsets[a, row], left = offsets[b, col]), formed in that order."""
    n = xy.shape[0]
    m, s = offsets.shape
    k = m * m
    scale = cell_size[0] != 1.0 or cell_size[1] != 1.0  # x / 1 is x
    for i in range(n):
        x0, y0 = xy[i, 0], xy[i, 1]
        c, sn = axes[i, 0, 0], axes[i, 0, 1]
        ms, mc = axes[i, 1, 0], axes[i, 1, 1]  # -sin, cos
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
                        ix, iy = np.floor(px), np.floor(py)
                        value = 0.0
                        if ix >= 0 and ix < nx and iy >= 0 and iy < ny:
                            p = P[i, int(iy) * nx + int(ix)]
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
        self._far_cooperation = np.abs(offsets).max() + FAR_SIGMAS * self.neighbour_sigma
        self._far_ego = math.sqrt(2.0) * (np.abs(centres).max() + FAR_SIGMAS * self.neighbour_sigma)  # far in every frame
        self._ego_tables: dict[int, _EgoTables] = {}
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
        xy = positions[:, :2]
        position = gaussian_bumps(xy, self.centres_x, self.centres_y, self.position_sigma)
        # Bumps only for the heard AUVs (a padded table, (N, K)); a slot that does not show sits
        # far away, where its bump is exactly 0.
        others, real = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None]) if table is None else table
        rel = xy[others] - xy[:, None, :]  # [i, k] = position of the k-th heard AUV seen from i
        inside = np.abs(rel) <= self._cooperation_reach
        shows = real & inside[..., 0] & inside[..., 1]
        cooperation = self._cooperation(rel, shows)
        ego = self.egocentric(P, xy, headings, rel, real)
        if self.route is not None:
            if route is None:
                raise ValueError("this observation draws the survey route (observation.route): build() needs `route`")
            ego = np.concatenate([ego, self.route_view(*route, xy, self._ego_tables[n].axes)[:, None]], axis=1)
        heading = self._ego_tables[n].axes[:, 0, ::-1].astype(np.float32)  # sin, cos of the headings
        return {
            "belief": P.reshape(n, self.ny, self.nx).astype(np.float32),
            "position": position.astype(np.float32),
            "cooperation": cooperation.astype(np.float32),
            "heading": heading,
            "ego": ego,
        }

    def _cooperation(self, rel: np.ndarray, shows: np.ndarray) -> np.ndarray:
        """(N, 2R, 2R) float64: the sum over each AUV's K slots of a bump at `rel` [i, k] where it
        `shows`, in ascending k. A slot that does not show is a bump placed FAR_SIGMAS away, exactly
        0.0 everywhere: it is written as zeros instead of computed (the exp of a few thousand
        exponents that are known to give 0), and the sum takes the same terms."""
        n, k = shows.shape
        size = 2 * self.half
        if shows.all():
            bumps = gaussian_bumps(rel.reshape(-1, 2), self.offsets, self.offsets, self.neighbour_sigma)
        else:
            bumps = np.zeros((n * k, size, size))
            flat = shows.ravel()
            if flat.any():
                bumps[flat] = gaussian_bumps(rel.reshape(-1, 2)[flat], self.offsets, self.offsets, self.neighbour_sigma)
        return bumps.reshape(n, k, size, size).sum(axis=1)  # in ascending j, as the dense sum over all pairs

    def egocentric(self, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, rel: np.ndarray, real: np.ndarray) -> np.ndarray:
        """(N, 4, S, S) float32: per view cell, the mean uncertainty 4P(1-P) of the AUV's map (0
        outside the region); 1 if any map cell there is undecided (P- <= P <= P+: the episode waits
        for it, however faint its uncertainty); the share inside the region; bumps at heard
        teammates (`rel` [i, k]: the k-th heard one seen from i, where `real`)."""
        n, s = len(xy), self.ego_cells
        t = self._ego_tables.get(n)
        if t is None:
            t = self._ego_tables[n] = _EgoTables(self, n)
        axes = t.axes
        np.cos(headings, out=axes[:, 0, 0])  # numpy's trigonometry, whatever the kernel's libm
        np.sin(headings, out=axes[:, 0, 1])
        np.negative(axes[:, 0, 1], out=axes[:, 1, 0])
        axes[:, 1, 1] = axes[:, 0, 0]
        out = np.empty((n, 4, s, s), dtype=np.float32)
        sequential = t.k < 8
        _ego_samples(np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(xy, dtype=float), axes, self.ego_offsets, self.cell_size, self.nx, self.ny, float(self.p_minus), float(self.p_plus), sequential, t.undecided, t.inside, out, t.samples)
        if not sequential:  # np.mean adds 8 or more in a tree: take the mean the same way
            out[:, 0] = t.samples.mean(-1).reshape(n, s, s)
        out[:, 3] = self._teammates(rel, real, axes)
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

    def _teammates(self, rel: np.ndarray, real: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """(N, S, S) float64: the sum of the heard teammates' bumps on the view, in ascending j
        (`axes` [i]: AUV i's ahead and left unit vectors). Only view cells where some bump reaches
        float32 are computed; elsewhere the sum rounds to 0 in float32 anyway."""
        n, s = len(rel), self.ego_cells
        if rel.shape[1] == 0:
            return np.zeros((n, s, s))
        exponent, shown = _teammate_exponents(np.ascontiguousarray(rel, dtype=float), real, axes, self.ego_centres, float(self._far_ego), -(2 * self.neighbour_sigma**2), float32_zero_below(rel.shape[1]))
        bumps = np.zeros_like(exponent)
        np.exp(exponent, out=bumps, where=shown[:, None])  # numpy's exp, as every result so far
        return bumps.sum(axis=1)


@numba.njit(cache=True, nogil=True)
def _teammate_exponents(rel, real, axes, centres, far, divisor, zero_below):  # pragma: no cover - compiled
    """The exponents of the heard teammates' bumps on each view, (N, K, S, S), and (N, S, S)
    where some bump can reach float32. A padding slot sits `far` away in any frame. The heard
    AUV's place ahead of i is x cos + y sin, to its left -x sin + y cos; a view cell's exponent is
    ((c_row - ahead)^2 + (c_col - left)^2) / divisor, the sign on the divisor (the same bits as
    -(...) / 2σ²)."""
    n, k = rel.shape[0], rel.shape[1]
    s = centres.size
    exponent = np.empty((n, k, s, s))
    shown = np.zeros((n, s, s), dtype=np.bool_)
    rows, cols = np.empty(s), np.empty(s)
    for i in range(n):
        for slot in range(k):
            x, y = (rel[i, slot, 0], rel[i, slot, 1]) if real[i, slot] else (far, far)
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
                    exponent[i, slot, r, c] = e
                    if e >= zero_below:
                        shown[i, r, c] = True
    return exponent, shown
