"""The compiled decision loop (acsla.firmware.fly) against the Python loop it replaced: the same
kernels called from Python between mujoco.mj_step calls must give the same bits, state for state,
in both physics settings, with clamps, releases, failures and split (paused) decision steps."""
import math

import mujoco
import numpy as np
import pytest

from acsla import firmware as F
from acsla.scenario import load_scenario
from acsla.simulation import World


libm_atan2 = np.vectorize(math.atan2, otypes=[float])


def python_step(physics, nstep: int) -> None:
    """WorldPhysics.step as it was before fly: the controller ticked from Python, MuJoCo's steps
    through the bindings (the form every result before the compiled loop came from). Its headings
    take the C library's atan2, as fly's do: numpy's arctan2, which the loop used, is the same bits
    on an AVX2 machine and differs in the last bit in a few percent of calls on an AVX-512 one."""
    m, d, pilot = physics.model.ptr, physics.data.ptr, physics.controller
    ctrl = physics._servo_ctrl
    while nstep > 0:
        if physics._phase == 0:
            law = pilot.hold()
            time_to_go = max(law.ticks_per_step - pilot.tick, 1) * law.control_period
            pilot.tick += 1
            setpoint = np.empty((3, physics.num_auvs))
            terms = np.empty((2, physics.num_auvs))
            F._heading_terms(physics._qpos, physics.qpos_adr, terms)
            F.hold_setpoints(law.nominal, libm_atan2(terms[0], terms[1]), physics.auv_depths(), law.active, time_to_go, law.max_rate, law.speed, law.depth, law.depth_gain, law.max_heave_rate, setpoint)
            physics.set_servo_setpoints(setpoint[0], setpoint[1], setpoint[2])
        block = min(nstep, physics.control_every - physics._phase)
        if physics._any_clamped:
            m.opt.timestep = physics._clamped_timestep
            left = block * F.CLAMPED_REFINE
            while left and physics._any_clamped:
                run = min(left, physics._unreleased_steps)
                mujoco.mj_step(m, d, run)
                left -= run
                physics._unreleased_steps, physics._any_clamped = F._release_yaw_any(
                    physics._yaw_target, physics._yaw_rate, physics._yaw_fluid, physics.yaw_gain, physics.yaw_torque_limit, physics.yaw_inertia,
                    physics._clamped_timestep, physics._yaw_clamped, physics._yaw_damping, ctrl["yaw"], physics._servos_on)
            if left % F.CLAMPED_REFINE:
                mujoco.mj_step(m, d, left % F.CLAMPED_REFINE)
            m.opt.timestep = physics._timestep
            if left >= F.CLAMPED_REFINE:
                mujoco.mj_step(m, d, left // F.CLAMPED_REFINE)
        else:
            mujoco.mj_step(m, d, block)
        physics._phase = (physics._phase + block) % physics.control_every
        nstep -= block
    mujoco.mj_step1(m, d)


def state(world: World) -> bytes:
    d, p = world.physics.data, world.physics
    parts = (d.qpos, d.qvel, d.ctrl, d.qacc, [d.time], p.model.dof_damping, p._yaw_clamped, [p._phase, world.autopilot.tick, p._any_clamped, p._unreleased_steps])
    return b"".join(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes() for a in parts)


@pytest.mark.parametrize("overrides", [{}, {"physics.preset": "reference"}, {"team.num_auvs": 1}, {"autopilot.depth_hold": False}], ids=["fast", "reference", "one_auv", "no_depth_hold"])
def test_the_compiled_loop_flies_the_python_loops_bits(overrides):
    scenario = load_scenario("paper", {"episode.k_max": 1000, **overrides})
    compiled, python = World(scenario, seed=3), World(scenario, seed=3)
    python.physics.step = lambda nstep=1: python_step(python.physics, nstep)  # on the instance
    rng = np.random.default_rng(0)
    turn = scenario.team.max_turn
    for k in range(60):
        action = rng.choice([-turn, -turn / 2, 0.0, turn / 2, turn], scenario.team.num_auvs)
        if k == 25:
            compiled.fail(0), python.fail(0)
        pauses = 3 if k % 9 == 4 else 1  # a video's split decision step: the loop's state carries over
        for world in (compiled, python):
            world.advance(action, pauses=pauses, on_pause=lambda: None)
        assert state(compiled) == state(python), f"decision step {k}"
    if scenario.physics.yaw_servo == "split":
        assert compiled.physics.model.opt.timestep == scenario.physics.timestep


def test_the_timestep_view_is_the_models_timestep():
    world = World("paper", seed=0)
    view = F.timestep_view(world.physics.model.ptr)
    view[0] = 0.0125
    assert world.physics.model.opt.timestep == 0.0125
    world.physics.model.opt.timestep = 0.02
    assert view[0] == 0.02


def test_the_loop_releases_the_gil():
    """Another thread runs while a world flies: the compiled loop holds no GIL. Timing-free: the
    other thread stamps the clock as it spins, and its stamps cover the call's own time with no
    gap of half of it (with the GIL held the thread would wait for the call to return: one gap)."""
    import threading
    import time

    world = World("paper", seed=0)
    world.physics.step(1)  # compiled (or loaded) before the clock starts
    started, finished = threading.Event(), threading.Event()
    stamps: list[float] = []

    def spin():
        started.set()
        while not finished.is_set():
            stamps.append(time.perf_counter())

    thread = threading.Thread(target=spin)
    thread.start()
    started.wait()
    begin = time.perf_counter()
    world.physics.step(20000)  # 400 s of flight in one call
    end = time.perf_counter()
    finished.set()
    thread.join()
    inside = [begin] + [t for t in stamps if begin < t < end] + [end]
    assert np.diff(inside).max() < 0.5 * (end - begin)
