"""The fast default physics against the converged and the reference settings (SPEC §1's vehicle).

The fast preset (Euler at 20 ms, the yaw servo split into implicit damping and a torque-limited
motor) must fly the same vehicle: the same heading commands, from the same starts, in open water,
give the same tracks within half a cell, 2° and 0.1 m of depth at every decision step. `fine`
(implicitfast at 5 ms) is the converged vehicle; `reference` (implicitfast at 10 ms, every figure
before the fast default) agrees with it on level turns but loses its roll in diving turns.
"""
import numpy as np
import pytest

from acsla.autopilot import wrap
from acsla.scenario import ConfigError, load_scenario
from acsla.simulation import World
from acsla.world import UnstablePhysics

STEPS = 120
REGION = 100.0  # m: the tracks never come near the boundary margin


def open_water(preset: str, **overrides) -> World:
    c = REGION / 2
    return World(load_scenario("paper", {"num_auvs": 4, "region.size": [REGION, REGION], "region.cells": [50, 50], "team.start.centre": [c, c], "physics.preset": preset, **overrides}))


def commands(seed: int) -> np.ndarray:
    """Heading changes of 0, ±θ_max/2 and ±θ_max, a new draw per AUV and step."""
    theta = np.radians(30.0)
    return np.random.default_rng(seed).choice([-1.0, -0.5, 0.0, 0.5, 1.0], size=(STEPS, 4)) * theta


def fly(world: World, cmds: np.ndarray, dive_at: int | None = None, after_step=None) -> np.ndarray:
    """(steps, AUVs, 4): x, y, depth, heading after every decision step; optionally a 1 m dive."""
    track = []
    for k, command in enumerate(cmds):
        if k == dive_at:
            world.autopilot.depth += 1.0
        world.advance(command)
        if after_step is not None:
            after_step()
        p = world.physics
        track.append(np.column_stack([p.auv_positions()[:, :2], p.auv_depths(), p.auv_headings()]))
    assert world.physics.warnings() == 0
    return np.array(track)


def differences(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    position = np.linalg.norm(a[..., :2] - b[..., :2], axis=-1).max()
    heading = np.degrees(np.abs(wrap(a[..., 3] - b[..., 3]))).max()
    depth = np.abs(a[..., 2] - b[..., 2]).max()
    return float(position), float(heading), float(depth)


def max_roll_deg(world: World) -> float:
    R = world.physics.auv_orientations()
    return float(np.degrees(np.abs(np.arctan2(R[:, 2, 1], R[:, 2, 2]))).max())


@pytest.mark.parametrize("seed", [0, 3])
def test_fast_default_flies_the_converged_vehicle_through_turns_and_a_dive(seed):
    cmds = commands(seed)
    worlds = {"fast": open_water("fast"), "fine": open_water("fine")}
    rolls = {name: [] for name in worlds}
    tracks = {}
    for name, world in worlds.items():  # the righting moment keeps the hulls level through the dive
        tracks[name] = fly(world, cmds, dive_at=40, after_step=lambda w=world, r=rolls[name]: r.append(max_roll_deg(w)))
    fast, fine = tracks["fast"], tracks["fine"]
    assert max(rolls["fast"]) < 5.0 and max(rolls["fine"]) < 5.0, {k: max(v) for k, v in rolls.items()}  # measured: 4.0° in both
    assert np.abs(fast[-1, :, 2] - 3.0).max() < 0.1  # the dive happened
    position, heading, depth = differences(fast, fine)
    assert position <= 0.5 and heading <= 2.0 and depth <= 0.1, (position, heading, depth)


def test_fast_default_flies_like_the_reference_on_level_turns():
    cmds = commands(5)
    position, heading, depth = differences(fly(open_water("fast"), cmds), fly(open_water("reference"), cmds))
    assert position <= 0.5 and heading <= 2.0 and depth <= 0.1, (position, heading, depth)


def test_one_decision_step_from_the_same_state_agrees():
    """Step by step from the reference's own state: the per-step difference is a few mm."""
    ref, fast = open_water("reference"), open_water("fast")
    worst = 0.0
    for command in commands(1)[:40]:
        fast.physics.data.qpos[:] = ref.physics.data.qpos
        fast.physics.data.qvel[:] = ref.physics.data.qvel
        fast.physics.forward()
        ref.advance(command)
        fast.advance(command)
        worst = max(worst, float(np.linalg.norm(fast.physics.auv_positions() - ref.physics.auv_positions(), axis=1).max()))
    assert worst < 0.02


def test_default_scenarios_use_the_fast_preset_and_the_reference_is_one_name_away():
    fast, ref = load_scenario("paper"), load_scenario("paper", {"physics.preset": "reference"})
    assert (fast.physics.integrator, fast.physics.yaw_servo, fast.physics.timestep, fast.physics.substeps) == ("euler", "split", 0.02, 50)
    assert (ref.physics.integrator, ref.physics.yaw_servo, ref.physics.timestep, ref.physics.substeps, ref.physics.control_every) == ("implicitfast", "velocity", 0.01, 100, 10)
    assert fast.decision_period == ref.decision_period == 1.0
    # a field given beside the preset wins; a preset given later replaces the scenario's fields
    assert load_scenario("paper", {"physics.preset": "reference", "physics.timestep": 0.005, "physics.substeps": 200}).physics.timestep == 0.005
    assert load_scenario(ref, {"physics.preset": "fast"}).physics.integrator == "euler"


@pytest.mark.parametrize(
    "overrides, field, rule",
    [
        ({"physics.preset": "quick"}, "physics.preset", "must be one of"),
        ({"physics.integrator": "rk4"}, "physics.integrator", "must be one of"),
        ({"physics.yaw_servo": "velocity"}, "physics.yaw_servo", "needs integrator implicitfast"),
        ({"physics.roll_armature": -1.0}, "physics.roll_armature", "must be >= 0"),
        ({"team.speed": 1.5}, "physics.timestep", "Euler moves the hull"),
    ],
)
def test_bad_physics_settings_are_one_line_errors(overrides, field, rule):
    with pytest.raises(ConfigError) as err:
        load_scenario("paper", overrides)
    assert err.value.field == field and rule in str(err.value)


def test_a_setting_that_goes_unstable_raises_a_named_error_not_nan():
    """Without roll armature Euler cannot hold the fluid-damped roll mode at 20 ms."""
    world = open_water("fast", **{"physics.roll_armature": 0.0})
    with pytest.raises(UnstablePhysics, match="physics.timestep"):
        for command in commands(0):
            world.advance(command)


def test_soak_episode_counts_no_faults_and_replays_from_its_seed():
    from acsla.soak import COUNTS, SoakEpisode, draw_episodes, run_soak_episode

    result = run_soak_episode(SoakEpisode(seed=3, scenario="small", num_auvs=3, policy="random", steps=30))
    assert result["steps"] > 0 and all(result[k] == 0 for k in COUNTS), result
    assert draw_episodes(5, 7, 50, 32, ["paper", "rocky"]) == draw_episodes(5, 7, 50, 32, ["paper", "rocky"])
    assert {e.num_auvs for e in draw_episodes(60, 0, 50, 32, ["paper"])} <= set(range(1, 33))


def test_results_recorded_before_the_presets_resume_as_the_reference_setting():
    """A scenario.json from before the presets has the reference's three physics fields only, and
    no lawnmower_reacquire (its lawnmower flew its lanes again)."""
    from acsla.evaluate import recorded_scenario, same_setup
    from acsla.scenario import PHYSICS_PRESETS

    then = {"physics.preset": "reference", "planners.lawnmower_reacquire": False}
    old = recorded_scenario(load_scenario("paper", then).to_dict(), [4], [3])
    old["physics"] = {k: old["physics"][k] for k in ("timestep", "substeps", "control_every", "water_density", "water_viscosity")}
    del old["planners"]["lawnmower_reacquire"]
    reference = recorded_scenario(load_scenario("paper", then).to_dict(), [4], [3])
    assert same_setup(old, reference)
    assert not same_setup(old, recorded_scenario(load_scenario("paper").to_dict(), [4], [3]))
    assert not same_setup(old, recorded_scenario(load_scenario("paper", {"physics.preset": "reference"}).to_dict(), [4], [3]))
    assert PHYSICS_PRESETS["reference"]["timestep"] == old["physics"]["timestep"]
