"""Physics sanity: the hull against analytic drag, buoyancy, heading limits and SPEC §1's kinematics."""
import numpy as np
import pytest
from conftest import single_auv_world

from acsla.autopilot import wrap
from acsla.scenario import load_scenario
from acsla.simulation import World
from acsla.world import HEAVE_GROUP, SERVO_GROUP, THRUST_GROUP


def axial_drag(physics) -> tuple[float, float]:
    """Quadratic and linear axial drag coefficients from MuJoCo's documented ellipsoid model.

    f = rho [C_blunt A_proj + C_slender (A_max - A_proj)] u^2 + 6 pi r_D beta u, summed over the
    AUV's fluid geoms, with A_proj = pi r_y r_z for flow along the hull axis and
    A_max = pi r_max r_mid (MuJoCo docs, "Ellipsoid model", viscous drag and resistance).
    """
    m = physics.model
    rho, beta = m.opt.density, m.opt.viscosity
    k = c = 0.0
    for g in range(m.ngeom):
        if m.geom_fluid[g, 0] == 0 or m.geom_bodyid[g] == 0:
            continue
        body = m.geom_bodyid[g]
        if m.body_rootid[body] != m.body_rootid[physics.root_body[0]]:
            continue
        rx, ry, rz = m.geom_size[g]
        blunt, slender = m.geom_fluid[g, 1], m.geom_fluid[g, 2]
        r_sorted = sorted((rx, ry, rz))
        a_proj, a_max = np.pi * ry * rz, np.pi * r_sorted[2] * r_sorted[1]
        k += rho * (blunt * a_proj + slender * (a_max - a_proj))
        c += 6 * np.pi * (rx + ry + rz) / 3 * beta
    return k, c


def run_for(physics, seconds: float) -> None:
    """Step the physics for this long, whatever its timestep."""
    physics.step(int(round(seconds / physics.model.opt.timestep)))


def open_loop(world):
    """Servos off, open-loop thrust on: the hull coasts under whatever thrust the test sets."""
    p = world.physics
    p.controller = None
    p.enable_actuator_group(SERVO_GROUP, False)
    p.enable_actuator_group(HEAVE_GROUP, False)
    p.enable_actuator_group(THRUST_GROUP, True)
    return p


def total_mass(physics) -> float:
    return float(physics.model.body_subtreemass[physics.root_body[0]])


@pytest.mark.parametrize("thrust", [0.5, 2.0, 8.0])
def test_terminal_speed_matches_drag_balance(thrust, preset):
    if preset == "fast" and thrust > 2.0:
        pytest.skip("2 m/s is beyond the fast setting's Euler envelope (EULER_MAX_STRIDE; scenarios past it are refused)")
    p = open_loop(single_auv_world(**{"physics.preset": preset}))
    k, c = axial_drag(p)
    expected = (-c + np.sqrt(c * c + 4 * k * thrust)) / (2 * k)
    p.data.ctrl[p.act["thrust"]] = thrust
    for _ in range(300):  # 300 s from rest, > 8 time constants m / (k u)
        run_for(p, 1.0)
    surge = p.auv_body_velocities()[0, 0]
    assert surge == pytest.approx(expected, rel=0.02)
    # and the drag really is quadratic: the sway/heave stay zero on a straight run
    assert np.abs(p.auv_body_velocities()[0, 1:]).max() < 1e-6


def test_coast_down_follows_drag_law(preset):
    """m dv/dt = -k v^2 - c v  =>  v(t) = c v0 e^{-ct/m} / (c + k v0 (1 - e^{-ct/m}))."""
    p = open_loop(single_auv_world(**{"physics.preset": preset}))
    k, c = axial_drag(p)
    m = total_mass(p)
    p.data.ctrl[p.act["thrust"]] = 2.0
    for _ in range(300):
        run_for(p, 1.0)
    p.data.ctrl[p.act["thrust"]] = 0.0
    v0 = p.auv_body_velocities()[0, 0]
    t0 = p.data.time
    errors = []
    for _ in range(60):
        run_for(p, 1.0)
        t = p.data.time - t0
        decay = np.exp(-c * t / m)
        expected = c * v0 * decay / (c + k * v0 * (1 - decay))
        errors.append(abs(p.auv_body_velocities()[0, 0] / expected - 1))
    assert v0 > 0.9
    assert max(errors) < 0.02
    # after 60 s the hull has lost most of its speed, so the law was tested over a real range
    assert p.auv_body_velocities()[0, 0] < 0.5 * v0


def test_neutral_buoyancy_at_rest_and_cruising(preset):
    w = single_auv_world(**{"autopilot.depth_hold": False, "physics.preset": preset})
    p = w.physics
    depth0 = p.auv_depths()[0]
    depths = []
    for step in range(100):  # 100 s: cruise with heading changes, depth control off
        w.advance(np.array([0.3 if step % 20 < 10 else -0.3]))
        depths.append(p.auv_depths()[0])
    assert np.abs(np.array(depths) - depth0).max() < 0.05
    # heave actuator really off: its force is zero throughout
    assert p.data.actuator_force[p.act["heave"]][0] == 0.0

    rest = single_auv_world(**{"autopilot.depth_hold": False, "physics.preset": preset})
    rest.physics.controller = None
    rest.physics.enable_actuator_group(SERVO_GROUP, False)
    run_for(rest.physics, 100.0)
    assert abs(rest.physics.auv_depths()[0] - depth0) < 0.05


def test_depth_hold_recovers_depth(preset):
    w = single_auv_world(**{"physics.preset": preset})
    p = w.physics
    p.data.qpos[p.qpos_adr[0] + 2] -= 1.0  # start 1 m too deep (test set-up, not a mission move)
    p.forward()
    for _ in range(40):
        w.advance(np.zeros(1))
    assert abs(p.auv_depths()[0] - w.scenario.team.depth) < 0.05


def test_commanded_heading_is_reached(preset):
    w = single_auv_world(**{"physics.preset": preset})
    p = w.physics
    goal = np.radians(130.0)
    for _ in range(20):
        w.advance(np.array([wrap(goal - w.physics.auv_headings()[0])]))
    assert abs(np.degrees(wrap(p.auv_headings()[0] - goal))) < 1.0


def test_heading_change_per_step_never_exceeds_theta_max(rng, preset):
    w = single_auv_world(**{"physics.preset": preset})
    theta = w.scenario.team.max_turn
    headings = [w.physics.auv_headings()[0]]
    for _ in range(300):  # random demands, many beyond the limit, both ways
        w.advance(rng.uniform(-3 * theta, 3 * theta, size=1))
        headings.append(w.physics.auv_headings()[0])
    change = np.abs(wrap(np.diff(headings)))
    assert change.max() <= theta + 1e-9
    assert change.max() > 0.9 * theta  # the limit was actually exercised


def test_track_agrees_with_kinematic_equations(preset):
    """Constant speed, constant turn rate: SPEC §1's kinematics with measured (u, v, ψ) and the ideal circle."""
    w = single_auv_world(**{"physics.preset": preset})
    p = w.physics
    dt = p.model.opt.timestep
    rate = 0.2  # rad per decision step of 1 s
    start = p.auv_positions()[0, :2].copy()
    psi0 = p.auv_headings()[0]
    estimate = start.copy()
    for _ in range(60):
        w.autopilot.command(np.array([rate]))
        for _ in range(w.scenario.physics.substeps):
            u, v, _ = p.auv_body_velocities()[0]
            psi = p.auv_headings()[0]
            p.step(1)
            estimate += dt * np.array([u * np.cos(psi) - v * np.sin(psi), u * np.sin(psi) + v * np.cos(psi)])
    actual = p.auv_positions()[0, :2]
    # 1) the equations integrated with the hull's own surge, sway and heading: within 2 cm over 30 m
    assert np.linalg.norm(estimate - actual) < 0.02
    # 2) the paper's idealised model (v = 0, u = cruise speed, ψ turning at the commanded rate):
    #    within 1% of the 30 m travelled
    u, omega, t = w.scenario.team.speed, rate / w.scenario.decision_period, 60.0
    ideal = start + u / omega * np.array([np.sin(psi0 + omega * t) - np.sin(psi0), np.cos(psi0) - np.cos(psi0 + omega * t)])
    assert np.linalg.norm(ideal - actual) < 0.01 * u * t
    # the sideslip stays small: the fins and hull lift turn the velocity with the hull
    assert abs(p.auv_body_velocities()[0, 1]) < 0.02


def test_long_random_run_stays_inside_and_off_the_seabed(rng, preset):
    w = World(load_scenario("paper", {"physics.preset": preset}))
    p = w.physics
    size = np.array(w.scenario.region.size)
    theta = w.scenario.team.max_turn
    hull_radius = p.model.geom_size[p.hull_geoms[0], 1]
    for _ in range(1000):
        w.step(rng.uniform(-theta, theta, size=w.num_auvs))
        xyz = p.auv_positions()
        assert np.isfinite(p.data.qpos).all() and np.isfinite(p.data.qvel).all()
        assert (xyz[:, :2] >= 0).all() and (xyz[:, :2] <= size).all()
        seabed_gap = w.seabed.depth_at(xyz[:, 0], xyz[:, 1]) - (-xyz[:, 2])
        assert (seabed_gap > hull_radius).all()
        assert p.seabed_contacts() == 0
    assert p.warnings() == 0


def test_boundary_guard_turns_back_an_auv_heading_out(preset):
    """Heading straight at each edge and corner from the margin's edge, and along an edge into a
    corner: the hull turns back in time."""
    cases = [(0.0, (22.0, 12.5)), (90.0, (12.5, 22.0)), (180.0, (3.0, 12.5)), (-90.0, (12.5, 3.0)), (45.0, (22.0, 22.0)), (-135.0, (3.0, 3.0)), (90.0, (22.0, 15.0))]
    for heading, start in cases:
        w = single_auv_world(**{"team.start.positions": [list(start)], "team.start.heading_deg": heading, "physics.preset": preset})
        p = w.physics
        for _ in range(60):
            w.advance(np.zeros(1))  # the policy insists on flying straight on
            x, y = p.auv_positions()[0, :2]
            assert 0 <= x <= 25 and 0 <= y <= 25, (heading, x, y)


def test_hull_sustains_the_turn_rate_validation_allows(preset):
    """HULL_MAX_TURN_RATE_DEG is what the scenario lets θ_max / T reach: the hull must achieve it."""
    from acsla.scenario import HULL_MAX_TURN_RATE_DEG

    w = single_auv_world(**{"team.max_turn_deg": HULL_MAX_TURN_RATE_DEG, "team.boundary_margin": 4.5, "physics.preset": preset})
    theta = w.scenario.team.max_turn
    headings = [w.physics.auv_headings()[0]]
    for _ in range(8):
        w.advance(np.array([theta]))
        headings.append(w.physics.auv_headings()[0])
    turns = np.abs(wrap(np.diff(headings)))[2:]  # steady turning
    assert turns.min() > 0.95 * theta  # the yaw servo lags ~3% near its torque limit
