"""The control ticks' compiled kernels against the numpy expressions they replaced, byte for byte
on random states: trajectories (and every table measured before them) depend on these bits."""
import math

import numpy as np

from acsla import firmware as W
from acsla.autopilot import wrap


def same(a, b) -> bool:
    return np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_hold_setpoints_equal_the_numpy_form():
    rng = np.random.default_rng(0)
    for n in (1, 4, 7, 32):
        for _ in range(200):
            nominal, heading = rng.uniform(-4, 4, n), rng.uniform(-4, 4, n)
            depth, active = rng.uniform(0, 12, n), rng.random(n) < 0.8
            ttg, max_rate, speed, goal, gain, heave_max = rng.uniform(0.05, 2), rng.uniform(0.1, 1), rng.uniform(0, 2), rng.uniform(2, 8), rng.uniform(0.1, 2), rng.uniform(0.1, 1)
            out = np.empty((3, n))
            W.hold_setpoints(nominal, heading, depth, active, ttg, max_rate, speed, goal, gain, heave_max, out)
            yaw = np.minimum(np.maximum(wrap(nominal - heading) / ttg, -max_rate), max_rate)
            heave = np.minimum(np.maximum(gain * (depth - goal), -heave_max), heave_max)
            assert same(out[0], np.where(active, speed, 0.0)) and same(out[1], np.where(active, yaw, 0.0)) and same(out[2], heave)


def test_heading_terms_equal_the_numpy_form():
    rng = np.random.default_rng(1)
    qpos = rng.normal(size=7 * 9)
    adr = np.arange(9) * 7
    out = np.empty((2, 9))
    W._heading_terms(qpos, adr, out)
    w, x, y, z = (qpos[adr + k] for k in range(3, 7))
    assert same(out[0], 2 * (x * y + w * z)) and same(out[1], w * w + x * x - y * y - z * z)


def numpy_release(target, yaw_rate, fluid, gain, limit, inertia, dt, clamped, ctrl, servos_on):
    """_release_yaw_any and _apply_yaw as numpy expressions (the form before the kernel)."""
    error = target - yaw_rate
    direction = np.sign(error)
    reach = dt * np.maximum(limit + direction * fluid, 0.0) / inertia
    size = np.abs(error)
    clamped = clamped & (size > reach) & (direction == np.sign(ctrl))
    damping = np.where(clamped, 0.0, gain) if servos_on else np.zeros_like(gain)
    ctrl = np.where(clamped, direction * limit / gain, target)
    if clamped.any():
        soonest = np.min(np.ceil(0.95 * size / np.maximum(reach, 1e-12)) - 1, where=clamped, initial=np.inf)
        steps = max(1, int(min(soonest, 1e6)))
    else:
        steps = W.CLAMPED_REFINE
    return clamped, damping, ctrl, steps


def test_yaw_servo_kernels_equal_the_numpy_form():
    rng = np.random.default_rng(2)
    for n in (1, 4, 16):
        for trial in range(300):
            gain, limit, inertia = rng.uniform(100, 3000, n), rng.uniform(5, 50, n), rng.uniform(0.2, 3, n)
            yaw_rate, fluid = rng.normal(0, 0.3, n), rng.normal(0, 10, n)
            rate = rng.normal(0, 0.3, n)
            rate[: n // 2] = yaw_rate[: n // 2]  # some already at their setpoint: sign(0)
            servos_on = bool(trial % 5)
            target, clamped, damping, ctrl = np.zeros(n), np.zeros(n, bool), np.zeros(n), np.zeros(n)
            W._command_yaw(rate, target, yaw_rate, gain, limit, clamped, damping, ctrl, servos_on)
            error = rate - yaw_rate
            want_clamped = gain * np.abs(error) >= limit
            assert same(target, rate) and same(clamped, want_clamped)
            assert same(damping, np.where(want_clamped, 0.0, gain) if servos_on else np.zeros(n))
            assert same(ctrl, np.where(want_clamped, np.sign(error) * limit / gain, rate))
            yaw_rate = yaw_rate + rng.normal(0, 0.05, n)  # a refined step later
            want = numpy_release(target, yaw_rate, fluid, gain, limit, inertia, 0.005, clamped.copy(), ctrl.copy(), servos_on)
            steps = W._release_yaw_any(target, yaw_rate, fluid, gain, limit, inertia, 0.005, clamped, damping, ctrl, servos_on)[0]
            assert same(clamped, want[0]) and same(damping, want[1]) and same(ctrl, want[2]) and steps == want[3]


def test_release_flag_and_servo_rows_equal_their_numpy_forms():
    """_release_yaw_any's flag is clamped.any() (the step loop tests the flag instead of the
    array), and _servo_rows writes what set_servo_setpoints' assignments and command_yaw wrote."""
    rng = np.random.default_rng(3)
    for n in (1, 4, 16):
        for trial in range(200):
            gain, limit, inertia = rng.uniform(100, 3000, n), rng.uniform(5, 50, n), rng.uniform(0.2, 3, n)
            yaw_rate, fluid = rng.normal(0, 0.3, n), rng.normal(0, 10, n)
            setpoint = rng.normal(0, 0.3, (3, n))
            servos_on = bool(trial % 5)
            state = [np.zeros(n), np.zeros(n, bool), np.zeros(n), np.zeros(n)]  # target, clamped, damping, yaw ctrl
            want = [a.copy() for a in state]
            any_clamped = W._command_yaw(setpoint[1].copy(), want[0], yaw_rate, gain, limit, want[1], want[2], want[3], servos_on)
            assert any_clamped == want[1].any()
            surge, heave = np.zeros(n), np.zeros(n)
            got = W._servo_rows(setpoint, surge, heave, state[3], state[0], yaw_rate, gain, limit, state[1], state[2], servos_on)
            assert got == any_clamped and same(surge, setpoint[0]) and same(heave, setpoint[2])
            assert all(same(a, b) for a, b in zip(state, want))
            yaw_rate = yaw_rate + rng.normal(0, 0.05, n)
            target, clamped, damping, ctrl = want
            steps, flag = W._release_yaw_any(target, yaw_rate, fluid, gain, limit, inertia, 0.005, clamped, damping, ctrl, servos_on)
            assert flag == clamped.any() and steps == numpy_release(target, yaw_rate, fluid, gain, limit, inertia, 0.005, clamped, ctrl, servos_on)[3]


def test_the_clamp_flag_follows_the_servos_through_episodes():
    """WorldPhysics keeps _any_clamped in step with _yaw_clamped: at every decision step of two
    episodes (the reset in between clears both), and when the servo group is switched."""
    from acsla.simulation import World
    from acsla.world import SERVO_GROUP

    world = World("paper", seed=4)
    physics = world.physics
    rng = np.random.default_rng(4)
    seen = set()
    for episode in range(2):
        world.reset()
        assert physics._any_clamped is False and not physics._yaw_clamped.any()
        for _ in range(30):
            world.step(rng.uniform(-world.scenario.team.max_turn, world.scenario.team.max_turn, world.num_auvs))
            assert physics._any_clamped == physics._yaw_clamped.any()
            seen.add(bool(physics._any_clamped))
            physics.command_yaw(rng.normal(0, 0.5, world.num_auvs))  # a mid-step setpoint, as a test may set one
            assert physics._any_clamped == physics._yaw_clamped.any()
            seen.add(bool(physics._any_clamped))
    assert seen == {True, False}
    physics.enable_actuator_group(SERVO_GROUP, False)
    assert physics._any_clamped is False and not physics._yaw_clamped.any()


# The C library's trigonometry, elementwise: what the kernels call. numpy's own is the same bits on
# an AVX2 machine; on an AVX-512 one its SVML paths differ in the last bit in a few percent of calls.
libm_cos, libm_sin, libm_atan2 = (np.vectorize(f, otypes=[float]) for f in (math.cos, math.sin, math.atan2))


def numpy_reflect(xy, heading, size, margin):
    """reflect_at_boundary as the numpy expression it was before the kernel (C library trigonometry)."""
    cx, cy = libm_cos(heading), libm_sin(heading)
    out_x = ((xy[:, 0] < margin) & (cx < 0)) | ((xy[:, 0] > size[0] - margin) & (cx > 0))
    out_y = ((xy[:, 1] < margin) & (cy < 0)) | ((xy[:, 1] > size[1] - margin) & (cy > 0))
    return libm_atan2(np.where(out_y, -cy, cy), np.where(out_x, -cx, cx)), out_x | out_y


def test_the_boundary_guard_kernels_equal_the_numpy_form():
    """reflect_at_boundary and Autopilot.command's headings (_command) against their numpy forms,
    near and far from the edges and corners, with the guard's way round kept or not."""
    from acsla import autopilot as A

    rng = np.random.default_rng(5)
    size, margin, max_turn = (25.0, 30.0), 3.0, np.radians(30)
    for n in (1, 4, 16):
        for _ in range(500):
            xy = rng.uniform(-1, 31, (n, 3))
            base, change, guard_turn = rng.uniform(-np.pi, np.pi, n), rng.uniform(-1, 1, n), rng.choice([-1.0, 0.0, 1.0], n)
            got = A.reflect_at_boundary(xy[:, :2], base + change, size, margin)
            want = numpy_reflect(xy[:, :2], base + change, size, margin)
            assert same(got[0], want[0]) and same(got[1], want[1])
            dpsi = np.clip(change, -max_turn, max_turn)
            goal, guarded = numpy_reflect(xy[:, :2], base + dpsi, size, margin)
            inward = libm_atan2(size[1] / 2 - xy[:, 1], size[0] / 2 - xy[:, 0])
            side = np.where(guard_turn == 0, np.where(libm_sin(inward - base) >= 0, 1.0, -1.0), guard_turn)
            applied = np.where(guarded, side * np.minimum(np.mod(side * (goal - base), 2 * np.pi), max_turn), dpsi)
            kept = guard_turn.copy()
            nominal, got_applied = A._command(change, base, xy, size[0], size[1], margin, max_turn, kept)
            assert same(nominal, wrap(base + applied)) and same(got_applied, applied) and same(kept, np.where(guarded, side, 0.0))
