"""The world model: assembly for 1-8 hulls, per-episode targets, guidance, benchmark plumbing."""
import numpy as np
import pytest

from acsla.autopilot import LineOfSight, lane_routes, wrap
from acsla.bench import bench_world
from acsla.grid import cell_index
from acsla.scenario import load_scenario
from acsla.simulation import World


@pytest.mark.parametrize("n", [1, 3, 8])
def test_world_builds_for_n_auvs(n):
    w = World(load_scenario("paper", num_auvs=n, **{"team.start.spacing": 2.0, "team.start.centre": [12.5, 12.5]}))
    p = w.physics
    assert p.num_auvs == n
    assert p.model.nu == 4 * n  # surge, yaw, heave servos and the open-loop thrust per hull
    names = {p.model.id2name(int(s), "site") for s in p.sonar_site}
    assert names == {f"auv{i}/sonar" for i in range(n)}
    assert np.allclose(p.auv_depths(), w.scenario.team.depth)
    # neutral buoyancy is built in: the hull bodies' gravcomp balances their weight exactly
    m = p.model
    weight = sum(m.body_mass[b] for b in range(m.nbody) if m.body_rootid[b] == p.root_body[0])
    lift = sum(m.body_mass[b] * m.body_gravcomp[b] for b in range(m.nbody) if m.body_rootid[b] == p.root_body[0])
    assert lift == pytest.approx(weight)


def test_targets_move_per_episode_without_rebuilding():
    w = World("paper", seed=0)
    model = w.physics.model.ptr
    seen = []
    for seed in range(5):
        w.reset(seed)
        assert w.physics.model.ptr is model
        cells = w.target_cells.copy()
        assert len(np.unique(cells)) == w.scenario.targets.count
        xyz = w.physics.target_positions()
        assert np.array_equal(np.sort(cell_index(w.scenario.region, xyz[:, :2])), np.sort(cells))
        floor = w.seabed.floor_z(xyz[:, 0], xyz[:, 1])
        assert np.allclose(xyz[:, 2] - floor, w.scenario.targets.half_size[2])
        seen.append(tuple(cells))
    assert len(set(seen)) == 5


def test_reset_returns_hulls_to_rest_at_their_starts():
    w = World("paper")
    start = w.physics.auv_positions()
    for _ in range(10):
        w.step(np.full(w.num_auvs, 0.3))
    w.reset()
    assert np.allclose(w.physics.auv_positions(), start)
    assert np.allclose(w.physics.data.qvel, 0)
    assert w.step_count == 0


def test_line_of_sight_visits_every_waypoint():
    w = World(load_scenario("paper", num_auvs=1, **{"team.start.positions": [[5.0, 5.0]], "team.start.heading_deg": 0.0}))
    route = np.array([[15.0, 5.0], [15.0, 15.0], [6.0, 18.0]])
    guide = LineOfSight([route], lookahead=2.0, acceptance_radius=1.0)
    reached = []
    for _ in range(120):
        before = guide.index[0]
        w.advance(guide.heading_change(w.physics.auv_positions()[:, :2], w.physics.auv_headings()))
        if guide.index[0] != before:
            reached.append(before)
        if len(reached) == 3:
            break
    assert reached == [0, 1, 2]


def test_lane_routes_cover_the_region_inside_the_margin():
    s = load_scenario("paper")
    routes = lane_routes(s)
    assert len(routes) == s.team.num_auvs
    pts = np.concatenate(routes)
    m = s.team.boundary_margin
    assert (pts >= m - 1e-9).all() and (pts <= 25 - m + 1e-9).all()
    xs = np.unique(pts[:, 0])
    assert np.diff(xs).max() <= s.mission.lane_spacing + 1e-9


@pytest.mark.parametrize("num_auvs", [1, 3])
def test_default_lanes_stay_within_communication_range(num_auvs):
    """A lane spacing beyond R_c would split a team into strips that never share maps: the lanes
    are as few as lane_overlap x R_c allows. One AUV flies the spacing it is given."""
    s = load_scenario("paper", **{"team.num_auvs": num_auvs, "mission.lane_spacing": 12.0})
    widest = 12.0 if num_auvs == 1 else s.planners.lane_overlap * s.team.communication_radius
    xs = np.unique(np.concatenate(lane_routes(s))[:, 0])
    assert np.diff(xs).max() <= widest + 1e-9
    assert (xs[-1] - xs[0]) / (len(xs) - 2) > widest  # one lane fewer would leave a wider gap


@pytest.mark.parametrize("num_auvs", [1, 2, 3, 5, 7, 8])
def test_lane_routes_fly_every_lane_abreast(num_auvs):
    """Every pass is full, its AUVs on adjacent lanes at the same end; passes go west to east
    and alternate direction; every lane is flown (fewer lanes than AUVs: one lane per AUV)."""
    s = load_scenario("paper", **{"team.num_auvs": num_auvs})
    given = np.linspace(3.0, 22.0, 7)
    routes = lane_routes(s, given[::-1])  # in any order
    lanes = given if len(given) >= num_auvs else np.linspace(3.0, 22.0, num_auvs)
    assert len(routes) == num_auvs and len({len(r) for r in routes}) == 1
    points = np.stack(routes)  # (AUV, waypoint, xy)
    column = np.abs(points[..., :1] - lanes).argmin(axis=-1)  # each waypoint's lane
    assert np.allclose(lanes[column], points[..., 0])
    assert (np.diff(column, axis=0) == 1).all()  # neighbours one lane apart, west to east
    assert (np.diff(column, axis=1) >= 0).all()  # passes go east
    assert np.allclose(points[..., 1], points[:1, :, 1])  # all at the same end of their lanes
    m, top = s.team.boundary_margin, 25 - s.team.boundary_margin
    passes = len(routes[0]) // 2
    ends = np.array([(m, top) if p % 2 == 0 else (top, m) for p in range(passes)]).ravel()
    assert np.allclose(points[0, :, 1], ends)  # north, south, north, ...
    assert set(column.ravel()) == set(range(len(lanes)))


def test_wrap():
    assert wrap(np.array([np.pi, -np.pi, 3 * np.pi, 0.1]))== pytest.approx([-np.pi, -np.pi, -np.pi, 0.1])


def test_bench_world_prints_the_ratio_line():
    lines = []
    figures = bench_world(load_scenario("paper"), steps=3, repeats=1, out=lines.append)
    assert lines[-1].startswith("world/floor ratio: ")
    assert float(lines[-1].split(": ")[1]) == pytest.approx(figures["ratio"], abs=0.006)
    assert figures["world_ms"] > 0 and figures["floor_ms"] > 0 and figures["rays"] > 100


def test_table_projection_counts_the_start_up_once():
    from acsla.bench import project_table

    # 12 cells, 3 rounds: 5 s of start-up, then 1 s per episode (the first round ends at 17 s,
    # the last row at 41 s), then 0.5 s of shutdown: start-up and shutdown counted once
    projected, per_episode = project_table(17.0, 41.0, 41.5, 36, 12, 500)
    assert per_episode == pytest.approx(1.0)
    assert projected == pytest.approx(5.0 + 12 * 500 + 0.5)
    # one round only: no later rate, the start-up shares every episode's time
    projected, per_episode = project_table(17.0, 17.0, 17.0, 12, 12, 500)
    assert per_episode == pytest.approx(17.0 / 12)
    assert projected == pytest.approx(17.0 * 500)


@pytest.mark.parametrize("argv, message", [
    (["world", "--steps", "0"], "--steps: must be >= 1, got 0"),
    (["env", "--repeats", "0"], "--repeats: must be >= 1, got 0"),
    (["env", "--workers", "0"], "--workers: must be >= 1, got 0"),
    (["train", "--workers", "1"], "--workers: train: must be between 2 and 4 (the processes that split B = 4 scenarios, against one), got 1"),
    (["env", "--table-episodes", "0"], "--table-episodes: must be >= 1, got 0"),
])
def test_bench_refuses_bad_counts_in_one_line(argv, message, capsys):
    from acsla.cli import main

    assert main(["bench", *argv]) == 2
    assert capsys.readouterr().err.strip() == f"acsla: error: {message}"


def test_hull_draft_constant_matches_the_model():
    """Scenario validation uses HULL_DRAFT for the seabed clearance: it must cover the real hull."""
    from acsla.scenario import HULL_DRAFT

    w = World("paper")
    p = w.physics
    m, d = p.model, p.data
    lowest = []
    for g in range(m.ngeom):
        if m.body_rootid[m.geom_bodyid[g]] == p.root_body[0] and m.geom_group[g] in (1, 2):
            # lowest point of the geom's bounding box, in the world frame
            rot = d.geom_xmat[g].reshape(3, 3)
            centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            lowest.append(d.geom_xpos[g, 2] + (rot @ centre)[2] - np.abs(rot[2]) @ half)
    lowest.append(d.site_xpos[p.sonar_site[0], 2])
    draft = p.auv_positions()[0, 2] - min(lowest)
    assert 0.1 < draft <= HULL_DRAFT


def test_next_layout_does_not_depend_on_how_many_looks_were_taken():
    a, b = World("paper", seed=5), World("paper", seed=5)
    for _ in range(3):
        a.scan()  # extra sonar draws in one world only
    a.reset()
    b.reset()
    assert np.array_equal(a.target_cells, b.target_cells)


def test_bench_train_prints_the_speedup_line(capsys):
    import torch

    from acsla.bench import bench_train
    from acsla.cli import main

    lines = []
    before = torch.get_num_threads()
    figures = bench_train(load_scenario("paper"), batches=(1, 2), steps=2, updates=2, repeats=1, demonstration_steps=6, torch_threads=2, out=lines.append)
    assert lines[2].startswith("B=2/B=1 frames/s speed-up: ")
    assert lines[3].startswith("B = 4: ") and "on 2 processes (env.processes=2): ratio" in lines[3]
    assert lines[4].startswith("DQN gradient updates (the demo's network, 1 torch thread)") and lines[5].startswith("DDPG gradient updates")
    assert lines[6].startswith("this core's fp32 ceiling") and "GFLOP/s" in lines[6]
    # --torch-threads 2: the same on 2 threads, taking turns with the 1-thread rounds, and the ratio
    assert lines[7].startswith("DQN gradient updates (the demo's network, 2 torch threads, run.torch_threads=2)") and "x the 1-thread rates)" in lines[7]
    assert lines[9].startswith("2 threads' fp32 ceiling (one 1024 x 1024 matrix product, 2 torch threads,")
    assert figures["threads_ratio_dqn"] == figures["updates_per_s_dqn_2threads"] / figures["updates_per_s_dqn"] and figures["matmul_gflops_2threads"] > 0
    assert torch.get_num_threads() == before  # the updates' threads were the bench's own
    assert main(["bench", "train", "--torch-threads", "0"]) == 2
    assert capsys.readouterr().err.strip() == "acsla: error: --torch-threads: must be >= 1, got 0"
    for name in ("frames_per_s_B2", "processes_ratio", "updates_per_s_dqn", "updates_per_s_ddpg", "pretrain_updates_per_s_dqn", "pretrain_updates_per_s_ddpg", "matmul_gflops"):
        assert figures[name] > 0
    # an RL update carries the 16 shown rows beside the 64 replayed, so it costs more than pretraining on 64
    for algorithm in ("dqn", "ddpg"):
        assert figures[f"gflop_per_update_{algorithm}"] > figures[f"gflop_per_pretrain_update_{algorithm}"] > 0.1


def test_count_flops_counts_a_layer_s_forward_and_backward():
    """Against the formulas: a linear layer (B x I) -> O costs 2 B I O forward and twice that
    backward (input and weight gradients); a 3x3 convolution with padding 1 costs 2 * 9 C_in
    C_out per output pixel, and without an input that needs a gradient only the weight
    gradient's 2 * 9 C_in C_out per pixel backward."""
    import torch

    from acsla.bench import count_flops

    x = torch.rand(5, 7, requires_grad=True)
    linear = torch.nn.Linear(7, 3)
    assert count_flops(lambda: linear(x)) == 2 * 5 * 7 * 3
    assert count_flops(lambda: linear(x).sum().backward()) == 3 * 2 * 5 * 7 * 3
    image = torch.rand(2, 4, 6, 6)
    conv = torch.nn.Conv2d(4, 8, 3, padding=1)
    pixels = 2 * 6 * 6
    assert count_flops(lambda: conv(image)) == pixels * 2 * 9 * 4 * 8
    assert count_flops(lambda: conv(image).sum().backward()) == 2 * pixels * 2 * 9 * 4 * 8
