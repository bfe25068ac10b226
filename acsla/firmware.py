"""The hulls' firmware, compiled: a decision period's control ticks and MuJoCo steps in one call.

Every `control_every` physics steps the firmware ticks: speed, depth and heading hold (the hold
law below, from the autopilot's nominal headings) and the split yaw servo's clamp (world.py,
_split_yaw_servo); while a servo is clamped it steps finer and releases the servo the moment it
would reach its setpoint. Between ticks MuJoCo steps. `fly` runs all of it as compiled code that
calls MuJoCo's C `mj_step` itself: no Python between the steps (it cost a decision step about as
much as the search layer) and the GIL released for the whole decision period, so batched worlds
on threads overlap. Each kernel is the numpy expression it replaced, operation for operation:
trajectories, and every table measured before, keep their bits.

A fatal MuJoCo error (mju_error, not a warning) inside `fly` cannot become a Python exception, as
it does through the bindings: it ends the process. Instability is a warning (BADQACC), which
WorldPhysics.step turns into UnstablePhysics after the call.
"""
from __future__ import annotations

import ctypes
import glob
import math
import os

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

CLAMPED_REFINE = 4  # MuJoCo steps per physics step while a split yaw servo is clamped (torque-limited)


def _load_mujoco() -> None:
    """Make libmujoco's symbols visible to compiled code (the bindings load it privately); done at
    import, before numba loads a cached kernel that calls into it."""
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not found:
        raise ImportError(f"acsla.firmware: no libmujoco.so* beside the mujoco package in {os.path.dirname(mujoco.__file__)}")
    llvm.load_library_permanently(found[0])


_load_mujoco()


@intrinsic
def mj_step(typingctx, model, data):
    """MuJoCo's C mj_step(m, d) on an MjModel's and an MjData's addresses (`_address`)."""
    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [ptr, ptr]), "mj_step")
        builder.call(fn, [builder.inttoptr(args[0], ptr), builder.inttoptr(args[1], ptr)])
        return context.get_dummy_value()

    return types.void(model, data), codegen


def timestep_view(model: mujoco.MjModel) -> np.ndarray:
    """A one-element float64 array on model.opt.timestep, so compiled code can switch the step.

    Found, not assumed, among the doubles before opt.gravity (its position in mjOption varies
    between MuJoCo versions): the one that follows a change of model.opt.timestep."""
    base = model.opt.gravity.ctypes.data
    saved = model.opt.timestep
    found = set()
    try:
        for probe in (0.123456789, 0.987654321):
            model.opt.timestep = probe
            found.add(tuple(k for k in range(1, 17) if ctypes.c_double.from_address(base - 8 * k).value == probe))
    finally:
        model.opt.timestep = saved
    if len(found) != 1 or len(offsets := found.pop()) != 1:
        raise RuntimeError("acsla.firmware: cannot locate mjOption.timestep in this MuJoCo build")
    return np.ctypeslib.as_array((ctypes.c_double * 1).from_address(base - 8 * offsets[0]))


# --- the heading, the hold law and the split yaw servo ----------------------------------------
@numba.njit(cache=True, nogil=True)
def _heading_terms(qpos, adr, out):  # pragma: no cover - compiled
    """atan2's arguments for each hull's yaw from its free joint's quaternion (w, x, y, z)."""
    for i in range(adr.size):
        a = adr[i]
        w, x, y, z = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
        out[0, i] = 2 * (x * y + w * z)
        out[1, i] = w * w + x * x - y * y - z * z


@numba.njit(cache=True, nogil=True)
def _apply_yaw(i, direction, target, gain, limit, clamped, damping, ctrl, servos_on):  # pragma: no cover - compiled
    """Servo i clamped: damping off and the motor at ±F; else the damping holds it at its target."""
    damping[i] = (0.0 if clamped[i] else gain[i]) if servos_on else 0.0
    ctrl[i] = direction * limit[i] / gain[i] if clamped[i] else target[i]


@numba.njit(cache=True, nogil=True)
def _command_yaw(rate, target, yaw_rate, gain, limit, clamped, damping, ctrl, servos_on):  # pragma: no cover - compiled
    """WorldPhysics.command_yaw (and a tick's yaw setpoint): returns whether any servo is clamped (clamped.any())."""
    any_clamped = False
    for i in range(rate.size):
        target[i] = rate[i]
        error = target[i] - yaw_rate[i]
        clamped[i] = gain[i] * abs(error) >= limit[i]
        _apply_yaw(i, np.sign(error), target, gain, limit, clamped, damping, ctrl, servos_on)
        any_clamped = any_clamped or clamped[i]
    return any_clamped


@numba.njit(cache=True, nogil=True)
def _servo_rows(setpoint, surge, heave, yaw, target, yaw_rate, gain, limit, clamped, damping, servos_on):  # pragma: no cover - compiled
    """WorldPhysics.set_servo_setpoints with the split yaw servo, from (3, N) rows: surge and heave
    controls, then command_yaw; returns whether any servo is clamped."""
    for i in range(setpoint.shape[1]):
        surge[i] = setpoint[0, i]
        heave[i] = setpoint[2, i]
    return _command_yaw(setpoint[1], target, yaw_rate, gain, limit, clamped, damping, yaw, servos_on)


@numba.njit(cache=True, nogil=True)
def _release_yaw_any(target, yaw_rate, fluid, gain, limit, inertia, timestep, clamped, damping, ctrl, servos_on):  # pragma: no cover - compiled
    """After a refined step: unclamp every servo whose hull would reach (or pass) its setpoint
    within the next substep at the torque limit (from there the implicit gain holds it, as the
    velocity servo's own gain takes over once its error falls inside ±F / kv). Returns the refined
    steps none of the clamped servos can finish in (run without release tests: the same
    trajectory, fewer tests; the fluid torque opposes the yaw rate and grows with it, so a clamped
    hull's yaw acceleration only falls as it closes on its setpoint, and `reach` bounds every coming
    step's, with a margin for the sway and roll coupling), and whether any servo is still clamped."""
    n = target.size
    soonest = np.inf
    direction = np.empty(n)
    for i in range(n):
        error = target[i] - yaw_rate[i]
        direction[i] = np.sign(error)
        reach = timestep * max(limit[i] + direction[i] * fluid[i], 0.0) / inertia[i]
        size = abs(error)
        clamped[i] = clamped[i] and size > reach and direction[i] == np.sign(ctrl[i])
        if clamped[i]:
            soonest = min(soonest, np.ceil(0.95 * size / max(reach, 1e-12)) - 1)
    any_clamped = False
    for i in range(n):
        _apply_yaw(i, direction[i], target, gain, limit, clamped, damping, ctrl, servos_on)
        any_clamped = any_clamped or clamped[i]
    if any_clamped:
        return max(1, int(min(soonest, 1e6))), True
    return CLAMPED_REFINE, False


@numba.njit(cache=True, nogil=True)
def hold_setpoints(nominal, heading, depth, active, time_to_go, max_rate, speed, depth_goal, depth_gain, max_heave_rate, out):  # pragma: no cover - compiled
    """A control tick's setpoints (speed, yaw rate, heave rate) into out's rows: speed and depth
    hold, and time-to-go heading guidance, the constant rate that closes the remaining heading
    error by the end of the decision step, within ±θ_max / T. Operation for operation the numpy
    expressions they replaced (wrap, np.minimum / np.maximum, np.where)."""
    for i in range(nominal.size):
        error = (nominal[i] - heading[i] + np.pi) % (2 * np.pi) - np.pi
        yaw_rate = min(max(error / time_to_go, -max_rate), max_rate)
        out[0, i] = speed if active[i] else 0.0
        out[1, i] = yaw_rate if active[i] else 0.0
        out[2, i] = min(max(depth_gain * (depth[i] - depth_goal), -max_heave_rate), max_heave_rate)


@numba.njit(cache=True, nogil=True)
def _steps(model, data, count):  # pragma: no cover - compiled
    for _ in range(count):
        mj_step(model, data)


@numba.njit(cache=True, nogil=True)
def fly(model, data, timestep, nstep, phase, tick, any_clamped, unreleased, control_every, coarse, fine,
        nominal, active, ticks_per_step, control_period, max_rate, speed, depth_goal, depth_gain, max_heave_rate,
        qpos, qpos_adr, z, setpoint, surge, heave, yaw,
        split, target, yaw_rate, fluid, gain, limit, inertia, clamped, damping, servos_on):  # pragma: no cover - compiled
    """nstep MuJoCo steps with a control tick every control_every (`phase`: steps since the last;
    `tick`: ticks since the decision began). The first block of rows is the loop's state, which it
    returns advanced: (phase, tick, any_clamped, unreleased steps); then the hold law's inputs
    (Autopilot.hold), the hulls' state and controls, and the yaw servo (split: the split servo's
    clamp, release and refined steps; else the setpoint goes to MuJoCo's velocity servo)."""
    n = nominal.size
    heading = np.empty(n)
    depth = np.empty(n)
    while nstep > 0:
        if phase == 0:
            for i in range(n):
                a = qpos_adr[i]
                w, x, y, q = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
                heading[i] = math.atan2(2 * (x * y + w * q), w * w + x * x - y * y - q * q)
                depth[i] = -z[i]
            time_to_go = max(ticks_per_step - tick, 1) * control_period
            tick += 1
            hold_setpoints(nominal, heading, depth, active, time_to_go, max_rate, speed, depth_goal, depth_gain, max_heave_rate, setpoint)
            if split:
                any_clamped = _servo_rows(setpoint, surge, heave, yaw, target, yaw_rate, gain, limit, clamped, damping, servos_on)
                unreleased = 1  # the first refined step tests the release
            else:
                for i in range(n):
                    surge[i] = setpoint[0, i]
                    heave[i] = setpoint[2, i]
                    yaw[i] = setpoint[1, i]
        block = min(nstep, control_every - phase)
        if any_clamped:
            # Clamped, the yaw rate changes fast under explicit fluid torque: finer steps, after
            # each of which a servo is released the moment it would reach its setpoint (the
            # velocity servo, too, tests its clamp every step); the physics step in which the last
            # one is released ends in fine steps, the rest of the block runs coarse.
            timestep[0] = fine
            left = block * CLAMPED_REFINE
            while left and any_clamped:
                run = min(left, unreleased)  # no release test where none can release
                _steps(model, data, run)
                left -= run
                unreleased, any_clamped = _release_yaw_any(target, yaw_rate, fluid, gain, limit, inertia, fine, clamped, damping, yaw, servos_on)
            _steps(model, data, left % CLAMPED_REFINE)
            timestep[0] = coarse
            _steps(model, data, left // CLAMPED_REFINE)
        else:
            _steps(model, data, block)
        phase = (phase + block) % control_every
        nstep -= block
    return phase, tick, any_clamped, unreleased
