"""What each AUV's policy sees (SPEC §5): its fused map, where it is, who is near, its heading."""
from __future__ import annotations

import math

import numpy as np

from acsla.belief import undeclared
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

# A bump placed this far (in sigmas) from every grid point is exp(-(50^2)/2) = 0.0 exactly: slots
# that must not show (padding, out of range) go there instead of being masked after the exp.
FAR_SIGMAS = 50.0


def float32_zero_below(terms: int) -> float:
    """An exponent below which `terms` Gaussian terms sum to less than 2^-150, which float32 rounds
    to 0 (with a margin for exp's last-bit error): those sums need not be computed."""
    return math.log(2.0**-150 / max(terms, 1)) - 0.5


class _EgoTables:
    """Per team size: the buffers of the egocentric sampling (built once per size).

    The samples' map coordinates come from one small matrix product per AUV and axis, laid out
    sample-major (N, m, m, S, S): row (a, b, r) of the left factor is [per-row term, one-hot b],
    the right factor's rows are [ones, per-column term of b]; each product is one exact sum of a
    per-row and a per-column term (the other products are exact zeros), the sum the reference
    forms. The per-cell channels live in maps with a one-cell frame, where a sample outside reads
    0 uncertainty, not undecided, not inside: the samples then only gather."""

    def __init__(self, b: "ObservationBuilder", n: int):
        m, s = b.ego_offsets.shape
        self.k = m * m
        self.rows, self.cols = b.ny + 2, b.nx + 2
        self.bounds = np.int32(-1), np.int32(b.nx), np.int32(b.ny)  # frame cells (int32 scalars: np.clip's fast path)
        self.lhs = np.zeros((2, n, m, m, s, 1 + m))
        self.lhs[..., 1:] = np.eye(m)[None, None, None, :, None, :]  # one-hot b
        self.rhs = np.ones((2, n, 1 + m, s))
        self.base = (np.arange(n) * (self.rows * self.cols) + self.cols + 1).astype(np.int32)[:, None, None, None, None]
        # Per cell: 4P(1-P) (real part) and undecided + (k + 1) inside (imaginary part): one gather
        # fetches both, and a view cell's sum over its k samples holds both counts.
        self.cells = np.zeros((n, self.rows, self.cols), dtype=complex)
        self.window = (slice(None), slice(1, -1), slice(1, -1))
        self.cells.imag[self.window] = self.k + 1
        counts = np.arange(self.k * (self.k + 2) + 1)
        self.undecided = (counts % (self.k + 1) > 0).astype(np.float32)
        self.inside = ((counts // (self.k + 1)) / self.k).astype(np.float32)  # as the mean of k ones and zeros
        self.axes = np.empty((n, 2, 2))  # [i, 0]: ahead (cos, sin), [i, 1]: left (-sin, cos)
        # the per-step work arrays, reused (fresh ones of this size cost page faults every step)
        self.at = np.empty((2, n, m * m * s, s))
        self.cell = np.empty(self.at.shape, dtype=np.int32)
        self.flat32 = np.empty((n, m, m, s, s), dtype=np.int32)
        self.flat = np.empty(self.flat32.shape, dtype=np.intp)
        self.samples = np.empty(self.flat.shape, dtype=complex)


class ObservationBuilder:
    """Builds the per-AUV observation dict for one team; arrays are float32, leading axis N."""

    def __init__(self, cells: tuple[int, int], cell_size: tuple[float, float], comm_radius: float, position_sigma: float, neighbour_sigma: float, ego_cells: int = 25, ego_resolution: float = 2.0, thresholds: tuple[float, float] = (0.01, 0.99)):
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

    @property
    def ego_shape(self) -> tuple[int, int, int]:
        return len(EGO_CHANNELS), self.ego_cells, self.ego_cells

    @property
    def cooperation_shape(self) -> tuple[int, int]:
        return 2 * self.half, 2 * self.half

    def build(self, P: np.ndarray, positions: np.ndarray, headings: np.ndarray, heard: np.ndarray, table: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """`heard` [i, j]: AUV i heard AUV j this step; only those appear on i's cooperation map
        (an AUV knows where the others are from their messages). `table`: fusion's heard_table of
        the heard others (padded with i itself), if the caller has it."""
        n = len(positions)
        xy = positions[:, :2]
        position = gaussian_bumps(xy, self.centres_x, self.centres_y, self.position_sigma)
        # Bumps only for the heard AUVs (a padded table, (N, K)); a slot that does not show sits
        # far away, where its bump is exactly 0.
        others, real = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None]) if table is None else table
        rel = xy[others] - xy[:, None, :]  # [i, k] = position of the k-th heard AUV seen from i
        inside = np.abs(rel) <= self._cooperation_reach
        shows = real & inside[..., 0] & inside[..., 1]
        placed = np.where(shows[..., None], rel, self._far_cooperation)
        bumps = gaussian_bumps(placed.reshape(-1, 2), self.offsets, self.offsets, self.neighbour_sigma).reshape(*others.shape, 2 * self.half, 2 * self.half)
        cooperation = bumps.sum(axis=1)  # in ascending j, as the dense sum over all pairs
        ego = self.egocentric(P, xy, headings, rel, real)
        heading = self._ego_tables[n].axes[:, 0, ::-1].astype(np.float32)  # sin, cos of the headings
        return {
            "belief": P.reshape(n, self.ny, self.nx).astype(np.float32),
            "position": position.astype(np.float32),
            "cooperation": cooperation.astype(np.float32),
            "heading": heading,
            "ego": ego,
        }

    def egocentric(self, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, rel: np.ndarray, real: np.ndarray) -> np.ndarray:
        """(N, 4, S, S) float32: per view cell, the mean uncertainty 4P(1-P) of the AUV's map (0
        outside the region); 1 if any map cell there is undecided (P- <= P <= P+: the episode waits
        for it, however faint its uncertainty); the share inside the region; bumps at heard
        teammates (`rel` [i, k]: the k-th heard one seen from i, where `real`)."""
        n, s = len(xy), self.ego_cells
        t = self._ego_tables.get(n)
        if t is None:
            t = self._ego_tables[n] = _EgoTables(self, n)
        k = t.k
        axes = t.axes
        np.cos(headings, out=axes[:, 0, 0])
        np.sin(headings, out=axes[:, 0, 1])
        np.negative(axes[:, 0, 1], out=axes[:, 1, 0])
        axes[:, 1, 1] = axes[:, 0, 0]
        cs, rotated = axes[:, 0].T, axes[:, 1].T  # (2, N): cos, sin; -sin, cos
        # The samples' map coordinates, x and y at once: (2, N, m, m, S, S)
        lhs = t.lhs[..., 0]  # per row: x + ahead cos, y + ahead sin (the same for every b)
        np.multiply(self.ego_offsets[:, None, :], cs[:, :, None, None, None], out=lhs)
        lhs += xy.T[:, :, None, None, None]
        np.multiply(self.ego_offsets, rotated[:, :, None, None], out=t.rhs[:, :, 1:])  # per column: -left sin, left cos
        m = t.lhs.shape[2]
        at = np.matmul(t.lhs.reshape(2, n, m * m * s, 1 + m), t.rhs, out=t.at).reshape(2, n, m, m, s, s)
        if self.cell_size[0] != 1.0 or self.cell_size[1] != 1.0:  # x / 1 is x
            at /= self.cell_size[:, None, None, None, None, None]
        np.floor(at, out=at)
        cell = t.cell.reshape(at.shape)
        np.copyto(cell, at, casting="unsafe")  # whole numbers, well inside int32
        low, high_x, high_y = t.bounds  # outside the region: onto the frame
        if high_x == high_y:
            np.clip(cell, low, high_x, out=cell)
        else:
            np.clip(cell[0], low, high_x, out=cell[0])
            np.clip(cell[1], low, high_y, out=cell[1])
        flat = np.multiply(cell[1], t.cols, out=t.flat32)
        flat += cell[0]
        flat += t.base
        np.copyto(t.flat, flat)  # (N, m, m, S, S): index into the N framed maps, end to end
        inner = P.reshape(n, self.ny, self.nx)
        window = t.cells[t.window]
        window.real = 4.0 * inner * (1.0 - inner)
        window.imag = undeclared(inner, self.p_minus, self.p_plus) + (k + 1.0)
        out = np.empty((n, 4, s, s), dtype=np.float32)
        samples = np.take(t.cells, t.flat, out=t.samples)
        if k < 8:  # block by block, as np.mean adds them (a complex sum adds the real parts alike)
            sums = samples.reshape(n, k, s, s).sum(axis=1)
            np.divide(sums.real, k, out=out[:, 0])
        else:  # np.mean adds 8 or more in a tree: take the mean the same way
            out[:, 0] = np.ascontiguousarray(samples.real.reshape(n, k, s * s).transpose(0, 2, 1)).mean(-1).reshape(n, s, s)
            sums = samples.reshape(n, k, s, s).sum(axis=1)
        counts = sums.imag.astype(np.intp)  # undecided + (k + 1) inside, whole numbers
        np.take(t.undecided, counts, out=out[:, 1])
        np.take(t.inside, counts, out=out[:, 2])
        out[:, 3] = self._teammates(rel, real, axes)
        return out

    def _teammates(self, rel: np.ndarray, real: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """(N, S, S) float64: the sum of the heard teammates' bumps on the view, in ascending j
        (`axes` [i]: AUV i's ahead and left unit vectors). Only view cells where some bump reaches
        float32 are computed; elsewhere the sum rounds to 0 in float32 anyway."""
        n, s = len(rel), self.ego_cells
        if rel.shape[1] == 0:
            return np.zeros((n, s, s))
        rel = np.where(real[..., None], rel, self._far_ego)  # padding: far away, in any frame
        # [i, k, 0]: the heard AUV's place ahead of i, x cos + y sin; [i, k, 1]: to its left, -x sin + y cos
        products = rel[:, :, None, :] * axes[:, None]
        place = products[..., 0] + products[..., 1]
        offsets = self.ego_centres - place[..., None]  # (N, K, 2, S): per row ahead, per column left
        offsets *= offsets
        # exp(-(a + b) / 2σ²) with the sign on the divisor (the same bits)
        exponent = offsets[:, :, 0, :, None] + offsets[:, :, 1, None, :]
        exponent /= -(2 * self.neighbour_sigma**2)
        shown = exponent.max(axis=1) >= float32_zero_below(rel.shape[1])
        bumps = np.zeros_like(exponent)
        np.exp(exponent, out=bumps, where=shown[:, None])
        return bumps.sum(axis=1)
