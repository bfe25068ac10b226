"""What each AUV's policy sees (SPEC §5): its fused map, where it is, who is near, its heading."""
from __future__ import annotations

import math

import numpy as np

from acsla.fusion import heard_table


def gaussian_bumps(centres: np.ndarray, grid_x: np.ndarray, grid_y: np.ndarray, sigma: float) -> np.ndarray:
    """(M, H, W) maps with a unit Gaussian at each centre (grid coordinates in the same units)."""
    dx = grid_x[None, None, :] - centres[:, 0, None, None]
    dy = grid_y[None, :, None] - centres[:, 1, None, None]
    return np.exp((dx**2 + dy**2) / -(2 * sigma**2))  # the sign on the divisor: the same bits, one pass fewer


EGO_CHANNELS = ("uncertainty", "undecided", "inside", "teammates")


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
        # one sum of a per-row and a per-column term: (m, S) tables, broadcast to (m, m, S, S)
        # samples stored sample-major (the mean over a cell's samples then adds whole blocks).
        self.ego_cells = ego_cells
        centres = (ego_cells / 2 - np.arange(ego_cells) - 0.5) * ego_resolution  # ahead / left, metres
        m = math.ceil(ego_resolution / min(cell_size))
        sub = ((np.arange(m) + 0.5) / m - 0.5) * ego_resolution
        self.ego_offsets = sub[:, None] + centres[None, :]  # (m, S): [a, row] ahead, [b, column] left
        self.ego_samples = m * m
        self.ego_centres = centres
        self.p_minus, self.p_plus = thresholds
        # Per-cell maps of the channels with a one-cell frame around the region: a sample outside
        # reads 0 uncertainty, not undecided, not inside, without a mask on every sample. The
        # samples then only gather (the map channels cost O(cells), the samples O(view)).
        self._frame = (self.ny + 2, self.nx + 2)
        inside = np.zeros(self._frame)
        inside[1:-1, 1:-1] = 1.0
        self._framed_inside = inside.reshape(-1)
        self._index_high = np.array([self.nx, self.ny], dtype=float)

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
        # Bumps only for the heard AUVs (a padded table, (N, K)), zeroed where they do not show.
        others, real = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None]) if table is None else table
        rel = xy[others] - xy[:, None, :]  # [i, k] = position of the k-th heard AUV seen from i
        shows = real & (np.abs(rel) <= self.half * min(self.cell_size)).all(axis=-1)
        bumps = gaussian_bumps(rel.reshape(-1, 2), self.offsets, self.offsets, self.neighbour_sigma).reshape(*others.shape, 2 * self.half, 2 * self.half)
        if not shows.all():
            bumps[~shows] = 0.0
        cooperation = bumps.sum(axis=1)  # in ascending j, as the dense sum over all pairs
        heading = np.empty((n, 2), dtype=np.float32)
        heading[:, 0], heading[:, 1] = np.sin(headings), np.cos(headings)
        return {
            "belief": P.reshape(n, self.ny, self.nx).astype(np.float32),
            "position": position.astype(np.float32),
            "cooperation": cooperation.astype(np.float32),
            "heading": heading,
            "ego": self.egocentric(P, xy, headings, rel, real),
        }

    def _inside_maps(self, n: int) -> np.ndarray:
        """1 inside the region, 0 on the frame, for n framed maps end to end (built once per n)."""
        if len(self._framed_inside) != n * self._frame[0] * self._frame[1]:
            self._framed_inside = np.tile(self._framed_inside[: self._frame[0] * self._frame[1]], n)
        return self._framed_inside

    def egocentric(self, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, rel: np.ndarray, real: np.ndarray) -> np.ndarray:
        """(N, 4, S, S) float32: per view cell, the mean uncertainty 4P(1-P) of the AUV's map (0
        outside the region); 1 if any map cell there is undecided (P- <= P <= P+: the episode waits
        for it, however faint its uncertainty); the share inside the region; bumps at heard
        teammates (`rel` [i, k]: the k-th heard one seen from i, where `real`)."""
        n, s, k = len(xy), self.ego_cells, self.ego_samples
        rows, cols = self._frame
        c, si = np.cos(headings), np.sin(headings)
        # The samples' map cells, as whole numbers in floats (exact), x and y at once: (2, N, m, m, S, S)
        ahead = self.ego_offsets[None, :, None, :, None]  # (1, m, 1, S, 1)
        left = self.ego_offsets[None, None, :, None, :]  # (1, 1, m, 1, S)
        turn = np.stack([c, si])[:, :, None, None, None, None]  # [cos, sin]
        at = (xy.T[:, :, None, None, None, None] + ahead * turn) + left * (turn[::-1] * np.array([-1.0, 1.0])[:, None, None, None, None, None])
        if self.cell_size[0] != 1.0 or self.cell_size[1] != 1.0:  # x / 1 is x
            at /= self.cell_size[:, None, None, None, None, None]
        np.floor(at, out=at)
        np.maximum(at, -1.0, out=at)  # outside the region: onto the frame
        np.minimum(at, self._index_high[:, None, None, None, None, None], out=at)
        # index into the N framed maps, laid end to end (whole numbers: exact in floats)
        base = (np.arange(n) * (rows * cols) + (cols + 1)).astype(float)[:, None, None, None, None]
        flat = (at[1] * cols + (at[0] + base)).reshape(n, -1).astype(np.intp)
        framed = np.zeros((2, n, rows, cols))
        inner = P.reshape(n, self.ny, self.nx)
        framed[0, :, 1:-1, 1:-1] = 4.0 * inner * (1.0 - inner)
        framed[1, :, 1:-1, 1:-1] = (inner >= self.p_minus) & (inner <= self.p_plus)
        framed = framed.reshape(2, -1)
        blocks = (n, k, s, s)
        out = np.empty((n, 4, s, s), dtype=np.float32)
        uncertainty = np.take(framed[0], flat)
        if k < 8:
            out[:, 0] = uncertainty.reshape(blocks).sum(axis=1) / k  # block by block, as np.mean adds them
        else:  # np.mean adds 8 or more in a tree: take the mean the same way
            out[:, 0] = np.ascontiguousarray(uncertainty.reshape(n, k, s * s).transpose(0, 2, 1)).mean(-1).reshape(n, s, s)
        out[:, 1] = np.take(framed[1], flat).reshape(blocks).max(axis=1)
        out[:, 2] = np.take(self._inside_maps(n), flat).reshape(blocks).sum(axis=1) / k
        c, si = c[:, None], si[:, None]
        ahead = rel[..., 0] * c + rel[..., 1] * si  # [i, k]: the heard AUV's place in i's frame
        left = -rel[..., 0] * si + rel[..., 1] * c
        # exp(-(a + b) / 2σ²) with the sign on the divisor (the same bits)
        bumps = np.exp(((self.ego_centres[None, None, :, None] - ahead[..., None, None]) ** 2 + (self.ego_centres[None, None, None, :] - left[..., None, None]) ** 2) / -(2 * self.neighbour_sigma**2))
        if not real.all():
            bumps[~real] = 0.0
        out[:, 3] = bumps.sum(axis=1)  # in ascending j, as the dense sum over all pairs
        return out
