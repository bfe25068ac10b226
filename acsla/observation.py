"""What each AUV's policy sees (SPEC §5): its fused map, where it is, who is near, its heading."""
from __future__ import annotations

import math

import numpy as np


def gaussian_bumps(centres: np.ndarray, grid_x: np.ndarray, grid_y: np.ndarray, sigma: float) -> np.ndarray:
    """(M, H, W) maps with a unit Gaussian at each centre (grid coordinates in the same units)."""
    dx = grid_x[None, None, :] - centres[:, 0, None, None]
    dy = grid_y[None, :, None] - centres[:, 1, None, None]
    return np.exp(-(dx**2 + dy**2) / (2 * sigma**2))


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
        # cell averages m x m samples of the map so that no map cell is skipped.
        self.ego_cells = ego_cells
        centres = (ego_cells / 2 - np.arange(ego_cells) - 0.5) * ego_resolution  # ahead / left, metres
        m = math.ceil(ego_resolution / min(cell_size))
        sub = ((np.arange(m) + 0.5) / m - 0.5) * ego_resolution
        ahead = (centres[:, None, None, None] + sub[None, None, :, None]) * np.ones((1, ego_cells, 1, m))
        left = (centres[None, :, None, None] + sub[None, None, None, :]) * np.ones((ego_cells, 1, m, 1))
        self.ego_ahead, self.ego_left = ahead.reshape(-1), left.reshape(-1)  # samples, view-major
        self.ego_samples = m * m
        self.ego_centres = centres
        self.p_minus, self.p_plus = thresholds

    @property
    def ego_shape(self) -> tuple[int, int, int]:
        return len(EGO_CHANNELS), self.ego_cells, self.ego_cells

    @property
    def cooperation_shape(self) -> tuple[int, int]:
        return 2 * self.half, 2 * self.half

    def build(self, P: np.ndarray, positions: np.ndarray, headings: np.ndarray, heard: np.ndarray) -> dict[str, np.ndarray]:
        """`heard` [i, j]: AUV i heard AUV j this step; only those appear on i's cooperation map
        (an AUV knows where the others are from their messages)."""
        n = len(positions)
        xy = positions[:, :2]
        belief = P.reshape(n, self.ny, self.nx)
        position = gaussian_bumps(xy, self.centres_x, self.centres_y, self.position_sigma)
        rel = xy[None, :, :] - xy[:, None, :]  # [i, j] = position of j seen from i
        visible = heard & ~np.eye(n, dtype=bool) & (np.abs(rel) <= self.half * min(self.cell_size)).all(axis=-1)
        bumps = gaussian_bumps(rel.reshape(-1, 2), self.offsets, self.offsets, self.neighbour_sigma).reshape(n, n, 2 * self.half, 2 * self.half)
        cooperation = (bumps * visible[:, :, None, None]).sum(axis=1)
        heading = np.column_stack([np.sin(headings), np.cos(headings)])
        ego = self.egocentric(P, xy, headings, rel, heard & ~np.eye(n, dtype=bool))
        return {
            "belief": belief.astype(np.float32),
            "position": position.astype(np.float32),
            "cooperation": cooperation.astype(np.float32),
            "heading": heading.astype(np.float32),
            "ego": ego.astype(np.float32),
        }

    def egocentric(self, P: np.ndarray, xy: np.ndarray, headings: np.ndarray, rel: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """(N, 4, S, S): per view cell, the mean uncertainty 4P(1-P) of the AUV's map (0 outside the
        region); 1 if any map cell there is undecided (P- <= P <= P+: the episode waits for it,
        however faint its uncertainty); the share inside the region; bumps at heard teammates."""
        n, s = len(xy), self.ego_cells
        c, si = np.cos(headings)[:, None], np.sin(headings)[:, None]
        px = xy[:, 0, None] + self.ego_ahead * c - self.ego_left * si
        py = xy[:, 1, None] + self.ego_ahead * si + self.ego_left * c
        ix = np.floor(px / self.cell_size[0]).astype(int)
        iy = np.floor(py / self.cell_size[1]).astype(int)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        flat = np.where(inside, iy * self.nx + ix, 0)
        p = np.take_along_axis(P, flat, axis=1)
        uncertainty = np.where(inside, 4.0 * p * (1.0 - p), 0.0)
        undecided = inside & (p >= self.p_minus) & (p <= self.p_plus)
        shape = (n, s, s, self.ego_samples)
        ahead = rel[..., 0] * c + rel[..., 1] * si  # [i, j] = j's place in i's frame
        left = -rel[..., 0] * si + rel[..., 1] * c
        bumps = np.exp(-((self.ego_centres[None, None, :, None] - ahead[..., None, None]) ** 2 + (self.ego_centres[None, None, None, :] - left[..., None, None]) ** 2) / (2 * self.neighbour_sigma**2))
        teammates = (bumps * visible[:, :, None, None]).sum(axis=1)
        return np.stack([uncertainty.reshape(shape).mean(-1), undecided.reshape(shape).max(-1), inside.reshape(shape).mean(-1), teammates], axis=1)
