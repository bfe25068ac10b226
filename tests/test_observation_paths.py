"""The observation builder's fast paths (heard tables, framed per-cell maps, ego samples as row +
column sums) against the straightforward dense construction they replaced: the same float32 bits."""
import math

import numpy as np
import pytest

from acsla.observation import ObservationBuilder


def gaussian(centres, grid_x, grid_y, sigma):
    dx = grid_x[None, None, :] - centres[:, 0, None, None]
    dy = grid_y[None, :, None] - centres[:, 1, None, None]
    return np.exp(-(dx**2 + dy**2) / (2 * sigma**2))


def dense_build(b: ObservationBuilder, P, positions, headings, heard, ego_resolution):
    """Every pair, every sample, masks applied by multiplication (the original construction)."""
    n = len(positions)
    xy = positions[:, :2]
    rel = xy[None, :, :] - xy[:, None, :]
    others = heard & ~np.eye(n, dtype=bool)
    visible = others & (np.abs(rel) <= b.half * min(b.cell_size)).all(axis=-1)
    bumps = gaussian(rel.reshape(-1, 2), b.offsets, b.offsets, b.neighbour_sigma).reshape(n, n, 2 * b.half, 2 * b.half)
    cooperation = (bumps * visible[:, :, None, None]).sum(axis=1)
    s = b.ego_cells
    centres = (s / 2 - np.arange(s) - 0.5) * ego_resolution
    m = math.ceil(ego_resolution / min(b.cell_size))
    sub = ((np.arange(m) + 0.5) / m - 0.5) * ego_resolution
    ahead = ((centres[:, None, None, None] + sub[None, None, :, None]) * np.ones((1, s, 1, m))).reshape(-1)
    left = ((centres[None, :, None, None] + sub[None, None, None, :]) * np.ones((s, 1, m, 1))).reshape(-1)
    c, si = np.cos(headings)[:, None], np.sin(headings)[:, None]
    px = xy[:, 0, None] + ahead * c - left * si
    py = xy[:, 1, None] + ahead * si + left * c
    ix = np.floor(px / b.cell_size[0]).astype(int)
    iy = np.floor(py / b.cell_size[1]).astype(int)
    inside = (ix >= 0) & (ix < b.nx) & (iy >= 0) & (iy < b.ny)
    p = np.take_along_axis(P, np.where(inside, iy * b.nx + ix, 0), axis=1)
    uncertainty = np.where(inside, 4.0 * p * (1.0 - p), 0.0)
    undecided = inside & (p >= b.p_minus) & (p <= b.p_plus)
    shape = (n, s, s, m * m)
    a = rel[..., 0] * c + rel[..., 1] * si
    l = -rel[..., 0] * si + rel[..., 1] * c
    tb = np.exp(-((centres[None, None, :, None] - a[..., None, None]) ** 2 + (centres[None, None, None, :] - l[..., None, None]) ** 2) / (2 * b.neighbour_sigma**2))
    teammates = (tb * others[:, :, None, None]).sum(axis=1)
    ego = np.stack([uncertainty.reshape(shape).mean(-1), undecided.reshape(shape).max(-1), inside.reshape(shape).mean(-1), teammates], axis=1)
    return {
        "belief": P.reshape(n, b.ny, b.nx).astype(np.float32),
        "position": gaussian(xy, b.centres_x, b.centres_y, b.position_sigma).astype(np.float32),
        "cooperation": cooperation.astype(np.float32),
        "heading": np.column_stack([np.sin(headings), np.cos(headings)]).astype(np.float32),
        "ego": ego.astype(np.float32),
    }


CASES = {
    "paper": ((25, 25), (25.0, 25.0), 25, 2.0),
    "coarse-cells": ((10, 8), (25.0, 20.0), 9, 2.0),  # 2.5 m cells: one sample per view cell
    "nine-samples": ((20, 20), (20.0, 20.0), 11, 3.0),  # 3 x 3 samples: np.mean's tree order
    "wide": ((40, 16), (40.0, 16.0), 15, 2.0),
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("n", [1, 2, 4, 7, 12])
def test_fast_observation_matches_the_dense_construction(case, n):
    cells, size, ego_cells, resolution = CASES[case]
    cell_size = (size[0] / cells[0], size[1] / cells[1])
    b = ObservationBuilder(cells, cell_size, 8.0, 1.0, 1.0, ego_cells, resolution)
    rng = np.random.default_rng(n)
    for _ in range(5):
        P = rng.random((n, cells[0] * cells[1]))
        P[:, ::7] = rng.choice([0.005, 0.01, 0.99, 0.995], size=P[:, ::7].shape)  # on and past the thresholds
        positions = np.column_stack([rng.uniform(-2, size[0] + 2, n), rng.uniform(-2, size[1] + 2, n), np.full(n, -2.0)])  # some just outside
        headings = rng.uniform(-np.pi, np.pi, n)
        heard = rng.random((n, n)) < rng.choice([0.0, 0.5, 1.0])
        np.fill_diagonal(heard, True)
        fast, slow = b.build(P, positions, headings, heard), dense_build(b, P, positions, headings, heard, resolution)
        for key in slow:
            assert fast[key].dtype == np.float32 and np.array_equal(fast[key], slow[key]), key
