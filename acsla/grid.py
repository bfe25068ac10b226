"""The search grid over the region: cell centres and the flat cell index (iy * nx + ix)."""
from __future__ import annotations

import functools

import numpy as np

from acsla.scenario import Obstacle, Region


@functools.lru_cache(maxsize=32)
def cell_centres(region: Region) -> np.ndarray:
    """(C, 2) centres, in flat-index order (x varies fastest)."""
    nx, ny = region.cells
    dx, dy = region.cell_size
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    centres = np.stack([(ix.ravel() + 0.5) * dx, (iy.ravel() + 0.5) * dy], axis=-1)
    centres.setflags(write=False)
    return centres


def cell_index(region: Region, xy: np.ndarray) -> np.ndarray:
    """Flat index of the cell holding each point (points on or past the edge go to the edge cell)."""
    nx, ny = region.cells
    dx, dy = region.cell_size
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ix = np.clip((xy[:, 0] / dx).astype(int), 0, nx - 1)
    iy = np.clip((xy[:, 1] / dy).astype(int), 0, ny - 1)
    return iy * nx + ix


def cells_clear_of(region: Region, obstacles: tuple[Obstacle, ...] | list[Obstacle]) -> np.ndarray:
    """Cells whose centre no rock covers: where a target may lie (the sonar could never see one
    under a rock)."""
    xy = cell_centres(region)
    clear = np.ones(len(xy), dtype=bool)
    for rock in obstacles:
        clear &= np.hypot(xy[:, 0] - rock.x, xy[:, 1] - rock.y) > rock.radius
    return np.flatnonzero(clear)


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """(N, N) horizontal distances between AUVs, +inf on the diagonal."""
    xy = np.asarray(positions, dtype=float)[:, :2]
    square = xy[:, None] - xy[None]
    square *= square
    d = np.sqrt(square[..., 0] + square[..., 1])  # np.linalg.norm(axis=-1)'s sum, without its overhead
    d.ravel()[:: len(d) + 1] = np.inf  # the diagonal
    return d
