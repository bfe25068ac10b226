"""Sonar: ray ranges against the analytic slant range, occlusion, the detection model, the draws."""
import mujoco
import numpy as np
import pytest
from reference_tracer import NumpyTracer

from acsla import seabed_rays
from acsla.grid import cell_index
from acsla.paths import ASSETS
from acsla.scenario import load_scenario
from acsla.seabed import SeabedMap
from acsla.simulation import World
from acsla.sonar import detection_probabilities


def world_at(positions, **overrides) -> World:
    overrides = {"num_auvs": len(positions), "team.start.positions": positions, "team.start.heading_deg": 0.0, "team.start.within_communication": False, **overrides}
    return World(load_scenario("paper", overrides))


def test_ray_ranges_equal_analytic_slant_range():
    """Cell centres lie on heightmap grid points (101 x 101 over 25 m): the seabed depth there is
    the raw array value, so the slant range is computed from the file alone."""
    depths = np.load(ASSETS / "seabed" / "slope_ridges.npy")
    w = world_at([[6.0, 6.0], [14.0, 17.0], [20.0, 9.0]])
    scan = w.scan()
    origins = w.physics.sonar_origins()
    ix = (w.sonar.cell_xy[scan.cell, 0] / 0.25).round().astype(int)
    iy = (w.sonar.cell_xy[scan.cell, 1] / 0.25).round().astype(int)
    point = np.column_stack([w.sonar.cell_xy[scan.cell], -depths[iy, ix]])
    analytic = np.linalg.norm(point - origins[scan.auv], axis=1)
    plain = ~np.isin(scan.cell, w.target_cells)  # a target's box stands above its seabed point
    assert plain.sum() > 200
    # the sample point is nudged 1 mm off the grid point; the seabed slope makes that < 1 mm of depth
    assert np.abs(scan.range[plain] - analytic[plain]).max() < 0.01


def test_mesh_copy_and_heightfield_give_the_same_distances():
    w = world_at([[8.0, 8.0], [17.0, 15.0]])
    p = w.physics
    origins = p.sonar_origins()
    auv, cell = w.sonar.candidates(origins)
    mesh_dist, mesh_geom, _ = w.sonar.cast(origins, auv, cell)
    hfield_only = np.array([0, 0, 1, 0, 0, 0], np.uint8)
    for i in range(p.num_auvs):
        sel = auv == i
        vec = w.sonar.cell_points[cell[sel]] - origins[i]
        vec /= np.linalg.norm(vec, axis=1, keepdims=True)
        dist = np.zeros(sel.sum())
        geom = np.zeros(sel.sum(), np.int32)
        mujoco.mj_multiRay(p.model.ptr, p.data.ptr, origins[i], vec.ravel(), hfield_only, 1, -1, geom, dist, None, int(sel.sum()), 30.0)
        on_seabed = mesh_geom[sel] == p.seabed_mesh_geom
        assert (geom == p.seabed_hfield_geom).all()
        assert np.abs(dist[on_seabed] - mesh_dist[sel][on_seabed]).max() < 1e-3


def test_observed_cells_lie_inside_radius_cone_and_range():
    w = world_at([[5.0, 5.0], [12.0, 12.0], [20.0, 20.0]])
    scan = w.scan()
    cfg = w.scenario.sonar
    origins = w.physics.sonar_origins()
    delta = w.sonar.cell_points[scan.cell] - origins[scan.auv]
    horizontal = np.hypot(delta[:, 0], delta[:, 1])
    angle = np.degrees(np.arccos(-delta[:, 2] / np.linalg.norm(delta, axis=1)))
    assert horizontal.max() <= w.scenario.team.sensing_radius
    assert angle.max() <= cfg.cone_half_angle_deg
    assert scan.range.max() <= cfg.d_max
    # shallow water under the first AUV, deep under the last: deeper water is seen at longer range
    assert np.median(scan.range[scan.auv == 0]) < np.median(scan.range[scan.auv == 2])
    # every AUV sees the cell right below it
    below = cell_index(w.scenario.region, origins[:, :2])
    for i in range(3):
        assert below[i] in scan.cell[scan.auv == i]


@pytest.mark.parametrize("name, overrides", [("paper", {}), ("small", {}), ("paper", {"region.cells": [7, 40]})])
def test_candidates_from_the_window_equal_those_from_the_whole_grid(name, overrides):
    """Sonar.candidates only tests the cells around each point; the planners ask about points
    anywhere, off the region too. The pairs must be exactly those of the whole-grid test, also
    on a grid whose cells are not square."""
    sonar = World(load_scenario(name, overrides)).sonar
    rng = np.random.default_rng(3)
    sx, sy = sonar.region.size
    for _ in range(20):
        o = np.column_stack([rng.uniform(-8, sx + 8, 40), rng.uniform(-8, sy + 8, 40), rng.uniform(-4, 0, 40)])
        delta = sonar.cell_points[None] - o[:, None]
        slant = np.linalg.norm(delta, axis=-1)
        inside = (np.hypot(delta[..., 0], delta[..., 1]) <= sonar.sensing_radius) & (-delta[..., 2] >= sonar.cos_cone * slant) & (slant <= sonar.cutoff)
        expected = np.nonzero(inside)
        got = sonar.candidates(o)
        assert expected[0].size > 0
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])


def test_overlapping_footprints_are_observed_by_each_auv():
    w = world_at([[10.0, 10.0], [13.0, 10.0]])
    scan = w.scan()
    both = np.intersect1d(scan.cell[scan.auv == 0], scan.cell[scan.auv == 1])
    assert both.size > 20


def test_deep_water_beyond_d_max_is_not_seen():
    """A short-range sonar over deep water: cells whose slant range exceeds D_max give nothing."""
    w = world_at([[20.0, 20.0]], **{"sonar.d_max": 11.0})
    scan = w.scan()
    origin = w.physics.sonar_origins()[0]
    all_in_radius = np.nonzero(np.hypot(*(w.sonar.cell_xy - origin[:2]).T) <= w.scenario.team.sensing_radius)[0]
    far = all_in_radius[np.linalg.norm(w.sonar.cell_points[all_in_radius] - origin, axis=1) > 11.0 + 0.05]
    assert far.size > 0
    assert not np.isin(far, scan.cell).any()


def test_rock_occludes_cells_behind_it():
    rock = {"x": 12.0, "y": 12.5, "radius": 1.0, "height": 2.5}
    start = [[9.0, 12.5]]
    open_scan = world_at(start).scan()
    w = world_at(start, obstacles=[rock])
    rocky_scan = w.scan()
    hidden = np.setdiff1d(open_scan.cell, rocky_scan.cell)
    assert hidden.size >= 3
    assert rocky_scan.occluded[0] >= hidden.size
    # what the rock hides lies beyond the rock's near side, seen from the AUV
    xy = w.sonar.cell_xy[hidden]
    assert (xy[:, 0] > rock["x"] - rock["radius"] - 0.5).all()
    # the cells under the rock itself are among the hidden
    assert cell_index(w.scenario.region, np.array([[rock["x"], rock["y"]]]))[0] in hidden
    # and a target is never placed under a rock
    assert not np.isin(cell_index(w.scenario.region, np.array([[rock["x"], rock["y"]]])), w.free_cells).any()


def test_another_hull_occludes():
    """An AUV directly below the line of sight blocks the ray (hulls are in the sonar's groups)."""
    w = world_at([[10.0, 12.5], [12.0, 12.5]])
    p = w.physics
    # lower AUV 1 to 2.5 m deeper than AUV 0 for this test's geometry (set-up, not a mission move)
    p.data.qpos[p.qpos_adr[1] + 2] -= 2.5
    p.forward()
    scan = w.scan()
    assert scan.occluded[0] > 0


def test_detection_probabilities_at_the_range_limits():
    cfg = load_scenario("paper").sonar
    d = np.array([0.0, cfg.d_min - 1e-9, cfg.d_min, 0.5 * (cfg.d_min + cfg.d_max), cfg.d_max, cfg.d_max + 1e-6, 100.0])
    p_d, p_f = detection_probabilities(d, cfg)
    assert p_d[:3] == pytest.approx([cfg.p_d_best] * 3)
    assert p_f[:3] == pytest.approx([cfg.p_f_best] * 3)
    at_max = np.exp(-cfg.k1 * (cfg.d_max - cfg.d_min) ** 2)
    assert p_d[4] == pytest.approx(0.5 + (cfg.p_d_best - 0.5) * at_max)
    assert p_f[4] == pytest.approx(0.5 - (0.5 - cfg.p_f_best) * np.exp(-cfg.k2 * (cfg.d_max - cfg.d_min) ** 2))
    assert p_d[5:] == pytest.approx([0.5, 0.5]) and p_f[5:] == pytest.approx([0.5, 0.5])
    # p_d falls and p_f rises through the working band, and p_d > p_f while informative
    assert (np.diff(p_d[:5]) <= 0).all() and (np.diff(p_f[:5]) >= 0).all()
    assert (p_d[:5] > p_f[:5]).all()


def test_outcomes_follow_p_d_and_p_f(rng):
    """Over many scans, the share of O = 1 matches mean p_d on target cells and mean p_f elsewhere."""
    w = world_at([[10.0, 10.0], [13.0, 13.0]], **{"targets.count": 40})
    hits_t, p_t, hits_e, p_e = [], [], [], []
    for _ in range(60):
        scan = w.scan()
        target = np.isin(scan.cell, w.target_cells)
        hits_t.append(scan.outcome[target])
        p_t.append(scan.p_d[target])
        hits_e.append(scan.outcome[~target])
        p_e.append(scan.p_f[~target])
    for hits, p in ((np.concatenate(hits_t), np.concatenate(p_t)), (np.concatenate(hits_e), np.concatenate(p_e))):
        assert hits.size > 500
        sigma = np.sqrt((p * (1 - p)).sum()) / hits.size
        assert abs(hits.mean() - p.mean()) < 4 * sigma


def test_same_seed_same_observations():
    a, b = World("paper", seed=7), World("paper", seed=7)
    c = World("paper", seed=8)
    commands = np.random.default_rng(0).uniform(-0.5, 0.5, size=(40, 4))
    for k in range(40):
        sa, sb = a.step(commands[k]), b.step(commands[k])
        for field in ("auv", "cell", "range", "p_d", "p_f", "outcome"):
            assert np.array_equal(getattr(sa, field), getattr(sb, field))
    assert np.array_equal(a.physics.data.qpos, b.physics.data.qpos)
    assert not np.array_equal(a.target_cells, c.target_cells)


def test_every_ray_hits_something(rng):
    """No ray slips through the seabed mesh (rays aimed exactly at mesh vertices can)."""
    w = World("paper", seed=3)
    for _ in range(30):
        w.advance(rng.uniform(-0.5, 0.5, size=w.num_auvs))
        origins = w.physics.sonar_origins()
        auv, cell = w.sonar.candidates(origins)
        _, geom, _ = w.sonar.cast(origins, auv, cell)
        assert (geom >= 0).all()


def flat_world(tmp_path, depth: float, positions, **overrides) -> World:
    path = tmp_path / "flat.npy"
    np.save(path, np.full((11, 11), depth))
    return world_at(positions, **{"seabed.heightmap": str(path), "seabed.depth_range": None, **overrides})


def test_flat_seabed_footprint_is_exactly_the_analytic_set(tmp_path):
    """Over a flat bottom with no targets nothing occludes: the observed cells are exactly those
    within R_s of the sonar, inside the cone and within D_max, at the analytic slant range."""
    w = flat_world(tmp_path, 9.0, [[7.3, 8.1], [15.6, 14.2]], **{"targets.count": 0})
    scan = w.scan()
    cfg, radius = w.scenario.sonar, w.scenario.team.sensing_radius
    for i, origin in enumerate(w.physics.sonar_origins()):
        centres = w.sonar.cell_xy
        horizontal = np.hypot(*(centres - origin[:2]).T)
        drop = 9.0 + origin[2]
        slant = np.hypot(horizontal, drop)
        expected = np.flatnonzero((horizontal <= radius) & (drop >= np.cos(np.radians(cfg.cone_half_angle_deg)) * slant) & (slant <= cfg.d_max))
        mine = scan.auv == i
        assert np.array_equal(np.sort(scan.cell[mine]), expected)
        assert np.abs(scan.range[mine] - slant[scan.cell[mine]]).max() < 0.005


@pytest.mark.parametrize("cells", [[40, 20], [20, 10], [37, 13]])
def test_non_square_region_with_eight_auvs(tmp_path, cells):
    path = tmp_path / "wide.npy"
    y, x = np.mgrid[0:21, 0:41]
    np.save(path, 6.0 + 0.1 * x + 0.05 * y)
    overrides = {"region.size": [40.0, 20.0], "region.cells": cells, "seabed.heightmap": str(path), "seabed.depth_range": None,
                 "team.num_auvs": 8, "team.start.centre": [10.0, 10.0], "targets.half_size": [0.2, 0.2, 0.1]}
    w = World(load_scenario("paper", overrides))
    rng = np.random.default_rng(0)
    for _ in range(30):
        scan = w.step(rng.uniform(-0.5, 0.5, 8))
        xy = w.physics.auv_positions()[:, :2]
        assert (xy >= 0).all() and (xy[:, 0] <= 40).all() and (xy[:, 1] <= 20).all()
    assert scan.cell.max() < cells[0] * cells[1]
    assert set(np.unique(scan.auv)) == set(range(8))
    # the reported range is the distance from the sonar to the cell's seabed point
    points = w.sonar.cell_points[scan.cell]
    plain = ~np.isin(scan.cell, w.target_cells)
    assert np.abs(np.linalg.norm(points - w.physics.sonar_origins()[scan.auv], axis=1) - scan.range)[plain].max() < 0.01


# --- the numpy seabed tracer against MuJoCo's ray-only mesh (Sonar.cast vs Sonar.cast_mujoco) ---
TRACER_LAYOUTS = {
    "paper": ("paper", {}, ()),
    "rocky": ("rocky", {}, ()),
    # hulls close below each other's lines of sight (lowered at set-up)
    "hulls below": ("paper", {"positions": [[10.0, 12.5], [12.0, 12.5], [10.5, 14.5], [12.5, 10.5]]}, ((1, 2.5), (2, 1.5), (3, 0.8))),
    # AUVs beside the rocks, whose rays graze them
    "rocks grazed": ("rocky", {"positions": [[10.0, 9.0], [14.0, 9.5], [18.0, 14.0], [7.0, 16.0]]}, ()),
    # the canyon's steep walls without rocks, eight AUVs
    "canyon": ("rocky", {"obstacles": [], "num_auvs": 8, "team.start.centre": [12.5, 12.5]}, ()),
}


def tracer_world(name: str) -> World:
    scenario, overrides, lowered = TRACER_LAYOUTS[name]
    overrides = dict(overrides)
    if "positions" in overrides:
        positions = overrides.pop("positions")
        overrides = {"num_auvs": len(positions), "team.start.positions": positions, "team.start.heading_deg": 0.0, "team.start.within_communication": False, **overrides}
    w = World(load_scenario(scenario, overrides), seed=1)
    for i, dz in lowered:  # set-up, not a mission move
        w.physics.data.qpos[w.physics.qpos_adr[i] + 2] -= dz
    w.physics.forward()
    return w


def incidence_sine(w: World, hit: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """|sin| of the angle between each ray and the seabed at its hit point."""
    eps = 1e-4
    x, y = hit[:, 0], hit[:, 1]
    gx = (w.seabed.floor_z(x + eps, y) - w.seabed.floor_z(x - eps, y)) / (2 * eps)
    gy = (w.seabed.floor_z(x, y + eps) - w.seabed.floor_z(x, y - eps)) / (2 * eps)
    normal = np.column_stack([-gx, -gy, np.ones_like(gx)])
    return np.abs(np.einsum("mk,mk->m", unit, normal)) / np.linalg.norm(normal, axis=1)


@pytest.mark.parametrize("name", list(TRACER_LAYOUTS))
def test_traced_cast_equals_mujoco_mesh_cast(name):
    """The same first hit geom for every ray and the same distance: exactly for hulls, rocks and
    targets (MuJoCo computes both), and on the seabed within the mesh's float32 vertices (1e-6 m
    across the surface; along a grazing ray that is 1e-6 / sin(incidence)). Where MuJoCo's ray
    slips between mesh triangles the tracer hits the cell's seabed point. And scan() gives the
    same observations from the same draws."""
    w = tracer_world(name)
    p, sonar = w.physics, w.sonar
    rng = np.random.default_rng(0)
    counts = {"rays": 0, "other geoms": 0, "slips": 0, "steps": 0}
    for k in range(12):
        if k % 3:
            w.advance(rng.uniform(-0.5, 0.5, w.num_auvs))
        origins = p.sonar_origins()
        auv, cell = sonar.candidates(origins)
        dist, geom, expected = sonar.cast(origins, auv, cell)
        ref_dist, ref_geom, ref_expected = sonar.cast_mujoco(origins, auv, cell)
        np.testing.assert_array_equal(expected, ref_expected)
        slip = ref_geom < 0
        assert (geom[slip] == p.seabed_mesh_geom).all() and (np.abs(dist - expected)[slip] <= sonar.cfg.occlusion_tolerance).all()
        np.testing.assert_array_equal(geom[~slip], ref_geom[~slip])
        other = ~slip & (geom != p.seabed_mesh_geom)
        np.testing.assert_array_equal(dist[other], ref_dist[other])
        seabed = ~slip & ~other
        unit = (sonar.cell_points[cell] - origins[auv]) / expected[:, None]
        sine = incidence_sine(w, origins[auv] + unit * dist[:, None], unit)[seabed]
        gap = np.abs(dist - ref_dist)[seabed]
        assert (gap * sine).max() < 2e-6
        assert gap[sine > 0.2].max() < 1e-5
        counts["rays"] += auv.size
        counts["other geoms"] += other.sum()
        counts["slips"] += slip.sum()
        new = sonar.scan(np.random.default_rng(k))
        sonar.cast = sonar.cast_mujoco  # the reference scan: everything else the same
        ref = sonar.scan(np.random.default_rng(k))
        del sonar.cast
        if not slip.any():
            for field in ("auv", "cell", "outcome", "occluded"):
                np.testing.assert_array_equal(getattr(new, field), getattr(ref, field))
            for field, tol in (("range", 1e-3), ("p_d", 1e-4), ("p_f", 1e-4)):  # ranges differ as the distances do
                np.testing.assert_allclose(getattr(new, field), getattr(ref, field), rtol=0, atol=tol)
            counts["steps"] += 1
    assert counts["slips"] <= 2 and counts["steps"] >= 10
    if name in ("rocky", "hulls below", "rocks grazed"):
        assert counts["other geoms"] > 10


def test_box_tables_and_blocks_hold_the_max_over_their_boxes():
    rng = np.random.default_rng(0)
    for shape in [(21, 41), (7, 3), (2, 2), (40, 9)]:
        depths = rng.uniform(5, 15, shape)
        tables, levels = seabed_rays._box_tables(depths)
        values = np.moveaxis(seabed_rays._square_bounds(depths), 0, -1)
        rows, cols, q = values.shape
        boxes = tables.reshape(levels, levels, rows, cols, q)
        for _ in range(200):
            lx, ly = rng.integers(0, levels, 2)
            y, x = rng.integers(0, rows), rng.integers(0, cols)
            np.testing.assert_array_equal(boxes[lx, ly, y, x], values[y : y + (1 << ly), x : x + (1 << lx)].reshape(-1, q).max(axis=0))
        blocks = seabed_rays._block_bounds(depths)  # the coarse pre-pass: each block's max, edge blocks clipped
        b = seabed_rays.BLOCK
        assert blocks.shape == (-(-rows // b), -(-cols // b), q)
        for by, bx in np.ndindex(blocks.shape[:2]):
            np.testing.assert_array_equal(blocks[by, bx], values[by * b : (by + 1) * b, bx * b : (bx + 1) * b].reshape(-1, q).max(axis=0))


def test_tracer_first_hit_equals_a_dense_search():
    """Random rough terrain on a non-square grid, segments from above (some from outside the
    grid's extent, some from under the surface) to surface points: the first sign change of the
    height over the surface, found by dense sampling, is where the tracer says."""
    rng = np.random.default_rng(1)
    seabed = SeabedMap(rng.uniform(4.0, 9.0, (9, 13)), (12.0, 6.0))
    tracer = seabed_rays.SeabedTracer(seabed)
    n = 400
    ends_xy = rng.uniform([0, 0], [12, 6], (n, 2))
    ends = np.column_stack([ends_xy, seabed.floor_z(ends_xy[:, 0], ends_xy[:, 1])])
    origins = np.column_stack([rng.uniform(-3, 15, n), rng.uniform(-3, 9, n), rng.uniform(-9.5, -1.0, n)])
    dist = tracer.first_hit(origins, ends)
    s = np.linspace(0.0, 1.0, 200_001)
    delta = ends - origins
    for k in range(n):
        p = origins[k] + s[:, None] * delta[k]
        inside = (p[:, 0] >= 0) & (p[:, 0] <= 12) & (p[:, 1] >= 0) & (p[:, 1] <= 6)
        h = p[:, 2] - seabed.floor_z(p[:, 0], p[:, 1])
        first = np.flatnonzero(inside)[0]
        crossed = np.flatnonzero(inside & (np.sign(h) != np.sign(h[first])))
        s_hit = s[crossed[0]] if crossed.size else 1.0
        length = np.linalg.norm(delta[k])
        assert s_hit - 1e-5 - 1e-9 <= dist[k] / length <= s_hit + 1e-9, k


def test_compiled_tracer_equals_the_numpy_tracer_byte_for_byte():
    """The kernel against the numpy form it replaced (tests/reference_tracer.py), on random rough
    terrain (segments from outside the grid, from under the surface, vertical, along grid lines
    and diagonals, and zero-length ones) and on the shipped terrains' sonar scans: the same bits,
    so that every scan and table is the one the numpy tracer gave."""
    rng = np.random.default_rng(7)
    seabed = SeabedMap(rng.uniform(4.0, 9.0, (9, 13)), (12.0, 6.0))
    n = 3000
    ends_xy = rng.uniform([0, 0], [12, 6], (n, 2))
    ends_xy[:300] = np.round(ends_xy[:300])  # on grid points: crossings through the corners
    ends = np.column_stack([ends_xy, seabed.floor_z(ends_xy[:, 0], ends_xy[:, 1])])
    origins = np.column_stack([rng.uniform(-3, 15, n), rng.uniform(-3, 9, n), rng.uniform(-9.5, -1.0, n)])
    origins[:100, :2] = ends[:100, :2]  # vertical
    origins[100:200, 1] = ends[100:200, 1]  # along a grid row
    origins[200:300, :2] = ends[200:300, :2] + rng.uniform(-3, 3, (100, 1)) * [1.0, 0.5]  # along a diagonal
    origins[300:320] = ends[300:320]  # zero length
    cases = [(seabed, origins, ends)]
    for name in ("paper", "rocky", "trench", "seamount"):
        w = World(load_scenario(name, {"num_auvs": 8, "team.start.within_communication": False}), seed=2)
        for _ in range(3):
            w.advance(rng.uniform(-0.5, 0.5, w.num_auvs))
            o = w.physics.sonar_origins()
            auv, cell = w.sonar.candidates(o)
            cases.append((w.seabed, o[auv], w.sonar.cell_points[cell]))
    for bed, o, e in cases:
        got = seabed_rays.SeabedTracer(bed).first_hit(o, e)
        want = NumpyTracer(bed).first_hit(o, e)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert got.tobytes() == want.tobytes(), np.flatnonzero(got != want)[:10]
    assert seabed_rays.SeabedTracer(seabed).first_hit(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize("overrides", [{}, {"region.size": [40.0, 20.0], "region.cells": [37, 13]}, {"team.sensing_radius": 3.3, "sonar.cone_half_angle_deg": 40.0}])
def test_footprint_is_the_whole_grid_test_restricted_to_its_window(overrides):
    """Sonar.footprint tests only the cells of a window around each point's cell: the result is,
    bit for bit, the test run over every cell of the region, for points inside and around it
    (the planners ask about points anywhere), cells on the R_s circle included."""
    w = World(load_scenario("paper", {"team.start.within_communication": False, **overrides}))
    s, sc = w.sonar, w.scenario
    rng = np.random.default_rng(3)
    sx, sy = sc.region.size
    origins = np.column_stack([rng.uniform(-4, sx + 4, 300), rng.uniform(-4, sy + 4, 300), -rng.uniform(0.3, 6.0, 300)])
    cx, cy = s.cell_points[:, 0], s.cell_points[:, 1]
    on_circle = [(cx[c] + sc.team.sensing_radius, cy[c], origins[0, 2]) for c in rng.choice(s.num_cells, 20)]
    origins = np.vstack([origins, on_circle])
    auv, cell, slant = s.footprint(origins)
    ex, ey = cx[None, :] - origins[:, :1], cy[None, :] - origins[:, 1:2]
    ez = s.cell_points[None, :, 2] - origins[:, 2:3]
    square = ex * ex + ey * ey
    full = np.sqrt(square + ez * ez)
    within = np.hypot(ex, ey) <= sc.team.sensing_radius
    inside = within & (-ez >= s.cos_cone * full) & (full <= s.cutoff)
    expected_auv, expected_cell = np.nonzero(inside)
    assert np.array_equal(auv, expected_auv) and np.array_equal(cell, expected_cell)
    assert np.array_equal(slant, full[expected_auv, expected_cell])
    assert inside[len(origins) - 20:].any()  # the circle's points do find cells


def test_the_occluder_test_skips_only_spheres_out_of_reach():
    """_near tests each AUV's rays only against spheres within reach of its longest ray: the rays
    it returns are those of the test against every sphere, on random rays, some grazing a sphere."""
    from acsla.sonar import _near

    rng = np.random.default_rng(11)
    for trial in range(300):
        n, s, m = rng.integers(1, 6), rng.integers(1, 9), rng.integers(1, 200)
        origins = rng.uniform(0, 20, (n, 3))
        centres = rng.uniform(0, 20, (s, 3))
        radius = rng.uniform(0.05, 2.0, s)
        own = np.zeros((n, s), dtype=bool)
        own[rng.integers(n), rng.integers(s)] = True
        auv = np.sort(rng.integers(0, n, m))
        unit = rng.normal(size=(m, 3))
        unit /= np.linalg.norm(unit, axis=1, keepdims=True)
        aim = rng.integers(0, s, m)  # half the rays point at a sphere: hits and near misses
        towards = centres[aim] - origins[auv] + rng.normal(0, 0.5, (m, 3))
        towards /= np.linalg.norm(towards, axis=1, keepdims=True)
        unit = np.where((rng.random(m) < 0.5)[:, None], towards, unit)
        length = rng.uniform(0.5, 12.0, m)
        length[rng.random(m) < 0.02] = np.inf  # a ray the tracer found no end for
        starts = origins[auv]
        d = centres[None] - origins[:, None]  # the kernel's operations in its order (no BLAS)
        gap2 = np.where(own, np.inf, d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2] - radius * radius)
        u = unit[:, None, :]
        base = unit[:, 0] * starts[:, 0] + unit[:, 1] * starts[:, 1] + unit[:, 2] * starts[:, 2]
        along = u[..., 0] * centres[:, 0] + u[..., 1] * centres[:, 1] + u[..., 2] * centres[:, 2] - base[:, None]
        t = np.minimum(np.maximum(along, 0.0), length[:, None])
        want = np.flatnonzero((gap2[auv] + t * (t - 2.0 * along) <= 0).any(axis=1))
        assert np.array_equal(_near(centres, radius, own, origins, starts, auv, unit, length), want), trial
