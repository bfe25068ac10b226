"""The physical world: N AUV hulls over a seabed, stepped through MuJoCo, read in domain words.

`build_model` assembles the MJCF (arena + seabed + rocks + target markers + hulls) with
dm_control.mjcf; `WorldPhysics` is the compiled model with methods named for what a searcher
needs to know (positions, headings, speeds, target cells). The seabed exists twice: a heightfield
for contact and pictures, and a mesh copy of the same triangulation in geom group 3 for MuJoCo's
rays (the sonar traces that triangulation itself, see seabed_rays.py, and keeps the mesh as its
reference). The physics setting (scenario.physics) decides the integrator and whether the yaw
servo is MuJoCo's clamped velocity servo or the split one that Euler can step (_split_yaw_servo).
"""
from __future__ import annotations

from typing import NamedTuple, Protocol

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control import mujoco as dm_mujoco
from dm_control.rl.control import PhysicsError

from acsla import paths
from acsla.firmware import CLAMPED_REFINE, _command_yaw, _heading_terms, fly, timestep_view
from acsla.scenario import Scenario
from acsla.seabed import SeabedMap

# Geom groups: 0 rocks and targets, 1 hulls, 2 heightfield and decoration, 3 ray-only seabed mesh,
# 4 hidden trim masses. The sonar sees groups 0, 1 and 3.
SONAR_GEOM_GROUPS = np.array([1, 1, 0, 1, 0, 0], dtype=np.uint8)
HFIELD_BASE = 1.0  # m of solid under the deepest point of the heightfield
SERVO_GROUP, HEAVE_GROUP, THRUST_GROUP = 0, 1, 3
MJCF_CACHE_SIZE = 8  # scenarios whose world MJCF a process keeps
_MJCF: dict[str, tuple[str, dict[str, bytes]]] = {}


class UnstablePhysics(PhysicsError):
    """The physics setting could not integrate this scenario (a dm_control PhysicsError, named)."""


class HoldLaw(NamedTuple):
    """What the firmware's control ticks need from the controller (acsla.firmware.hold_setpoints)."""

    nominal: np.ndarray  # (N,) headings to reach by the decision step's end, rad
    active: np.ndarray  # (N,) bool: a failed AUV gets zero speed and yaw rate
    ticks_per_step: int
    control_period: float  # s between ticks
    max_rate: float  # θ_max / T, rad/s
    speed: float
    depth: float
    depth_gain: float
    max_heave_rate: float


class Controller(Protocol):
    """The vehicles' own firmware above the physics (the autopilot): its hold law, which
    WorldPhysics.step ticks every `control_every` steps, and the ticks since its last command."""

    tick: int

    def hold(self) -> HoldLaw:
        ...


def evenly_spaced(flat: np.ndarray, index: np.ndarray) -> np.ndarray:
    """A view of flat[index] for evenly spaced indices (one per hull: the world attaches the hulls
    in order, so their joints, dofs and actuators form equal blocks). Writes reach MuJoCo's arrays."""
    step = int(index[1] - index[0]) if len(index) > 1 else 1
    if step <= 0 or not np.array_equal(index, index[0] + step * np.arange(len(index))):
        raise ValueError(f"the hulls' entries {index.tolist()} are not evenly spaced")
    return flat[index[0] : index[-1] + 1 : step]


def auv_prefix(i: int) -> str:
    return f"auv{i}"


def build_model(scenario: Scenario, seabed: SeabedMap) -> mjcf.RootElement:
    """The MJCF of the whole world for this scenario (no per-episode state: targets are mocap)."""
    paths.require_checkout()
    arena = mjcf.from_path(str(paths.ARENA_XML), escape_separators=True)
    sx, sy = scenario.region.size
    ph = scenario.physics
    arena.option.timestep = ph.timestep
    arena.option.integrator = ph.integrator
    arena.option.density = ph.water_density
    arena.option.viscosity = ph.water_viscosity

    ny, nx = seabed.shape
    span = max(seabed.max_depth - seabed.min_depth, 1e-3)
    arena.asset.add("hfield", name="seabed", nrow=ny, ncol=nx, size=[sx / 2, sy / 2, span, HFIELD_BASE])
    arena.worldbody.add("geom", name="seabed", type="hfield", hfield="seabed", dclass="seabed", group=2, pos=[sx / 2, sy / 2, -seabed.max_depth])
    vertices, faces = seabed.mesh()
    arena.asset.add("mesh", name="seabed_rays", vertex=vertices.ravel(), face=faces.ravel(), inertia="shell")
    arena.worldbody.add("geom", name="seabed_rays", mesh="seabed_rays", dclass="seabed_rays")

    for k, rock in enumerate(scenario.obstacles):
        floor = float(seabed.floor_z(np.array([rock.x]), np.array([rock.y]))[0])
        arena.worldbody.add("geom", name=f"rock{k}", dclass="rock", size=[rock.radius, rock.radius, rock.height], pos=[rock.x, rock.y, floor])

    for k in range(scenario.targets.count):
        body = arena.worldbody.add("body", name=f"target{k}", mocap=True, pos=[0, 0, -seabed.max_depth])
        body.add("geom", name=f"target{k}", dclass="target", size=list(scenario.targets.half_size))

    # Cameras over the region: straight down, and a raking view from the south-west.
    reach = max(sx, sy)
    arena.find("camera", "top").pos = [sx / 2, sy / 2, 0.95 * reach]
    arena.find("camera", "oblique").pos = [sx / 2, -0.3 * sy, 0.72 * reach]
    arena.find("camera", "oblique").xyaxes = [1, 0, 0, 0, 0.82, 0.57]
    arena.visual.map.zfar = 6 * reach

    # The servos' setpoint ranges follow the scenario, so the hull model hides no second limit.
    team = scenario.team
    setpoints = {"surge": team.speed, "yaw": team.max_turn / scenario.decision_period, "heave": scenario.autopilot.max_heave_rate}
    for i in range(team.num_auvs):
        hull = mjcf.from_path(str(paths.AUV_XML), escape_separators=True)
        hull.model = auv_prefix(i)
        for name, limit in setpoints.items():
            hull.find("actuator", name).ctrlrange = [-limit, limit]
        if ph.yaw_servo == "split":
            _split_yaw_servo(hull)
        frame = arena.worldbody.attach(hull)
        frame.add("freejoint")
    return arena


def _split_yaw_servo(hull: mjcf.RootElement) -> None:
    """Replace the hull's clamped yaw velocity servo with the same servo in a form Euler can step.

    The velocity servo's torque is clip(kv (s - r), ±F) for setpoint s and yaw rate r. Unclamped,
    its stiff -kv r part is joint damping on the yaw dof, which Euler integrates implicitly, and its
    kv s part is this motor (gain kv, control s). Clamped, the damping is off and the motor gives
    ±F. WorldPhysics switches between the two where the velocity servo would clamp and unclamp
    (command_yaw, _release_yaw). The gain and the torque limit stay those of the hull model: kv is
    the motor's gain, F stays in its forcerange (not enforced: the switch is the limit)."""
    servo = hull.find("actuator", "yaw")
    kv, force_range, site, gear, group = servo.kv, servo.forcerange, servo.site, servo.gear, servo.group
    servo.remove()
    hull.actuator.add("general", name="yaw", site=site, gear=gear, group=group, gainprm=[kv], biastype="none", ctrllimited=False, forcelimited=False, forcerange=force_range)


class WorldPhysics(dm_mujoco.Physics):
    """The compiled world; every getter is vectorised over the AUVs."""

    def setup(self, scenario: Scenario, seabed: SeabedMap) -> None:
        """Cache ids and write the seabed heights; called once after compiling."""
        m = self.model
        self.controller: Controller | None = None
        self.control_every = scenario.physics.control_every
        self.integrator = scenario.physics.integrator
        self._timestep = scenario.physics.timestep
        self._clamped_timestep = scenario.physics.timestep / CLAMPED_REFINE
        self._phase = 0  # physics steps since the last controller tick
        self.num_auvs = scenario.team.num_auvs
        self.num_targets = scenario.targets.count
        n = self.num_auvs
        names = [auv_prefix(i) for i in range(n)]
        self.hull_body = np.array([m.name2id(f"{p}/auv", "body") for p in names])
        self.root_body = m.body_parentid[self.hull_body]  # the free-floating attachment frame
        joints = m.body_jntadr[self.root_body]
        self.qpos_adr = m.jnt_qposadr[joints].copy()
        self.qvel_adr = m.jnt_dofadr[joints].copy()
        self.sonar_site = np.array([m.name2id(f"{p}/sonar", "site") for p in names])
        self.act = {kind: np.array([m.name2id(f"{p}/{kind}", "actuator") for p in names]) for kind in ("surge", "yaw", "heave", "thrust")}
        self.hull_geoms = np.array([m.name2id(f"{p}/hull", "geom") for p in names])
        self.seabed_mesh_geom = m.name2id("seabed_rays", "geom")
        self.seabed_hfield_geom = m.name2id("seabed", "geom")
        self.target_geom = np.array([m.name2id(f"target{k}", "geom") for k in range(self.num_targets)], dtype=int)
        self.target_mocap = np.array([m.body_mocapid[m.name2id(f"target{k}", "body")] for k in range(self.num_targets)], dtype=int)
        self.rock_geoms = np.array([m.name2id(f"rock{k}", "geom") for k in range(len(scenario.obstacles))], dtype=int)
        hid = m.geom_dataid[self.seabed_hfield_geom]
        adr, size = m.hfield_adr[hid], m.hfield_nrow[hid] * m.hfield_ncol[hid]
        m.hfield_data[adr : adr + size] = seabed.hfield_elevation()
        self.target_half_height = scenario.targets.half_size[2]
        self._setup_yaw_servo(scenario)

    def _setup_yaw_servo(self, scenario: Scenario) -> None:
        """Armature on roll and pitch; for the split yaw servo, its gain as yaw-dof damping."""
        m = self.model
        ph = scenario.physics
        dofs = self.qvel_adr  # a free joint's rotational dofs are body-frame roll, pitch, yaw at +3, +4, +5
        m.dof_armature[dofs + 3] += ph.roll_armature
        m.dof_armature[dofs + 4] += ph.pitch_armature
        self.yaw_dof = dofs + 5
        self.yaw_split = ph.yaw_servo == "split"
        yaw = self.act["yaw"]
        self.yaw_torque_limit = m.actuator_forcerange[yaw, 1].copy()
        # Raw strided views for the control ticks: the hulls' joint, dof and actuator blocks are
        # evenly spaced, so basic slices reach them without the copies of fancy indexing (on a
        # few AUVs, indexing costs more than the maths).
        d = self.data.ptr
        self._ctrl = d.ctrl
        self._qpos = d.qpos
        self._heading_terms = np.empty((2, self.num_auvs))
        self._z = evenly_spaced(d.qpos, self.qpos_adr + 2)
        self._servo_ctrl = {kind: evenly_spaced(d.ctrl, index) for kind, index in self.act.items()}
        self._yaw_clamped = np.zeros(self.num_auvs, dtype=bool)
        self._any_clamped = False  # _yaw_clamped.any(), kept by the kernels that write it: the step loop tests it ~20 times a decision step
        self._yaw_target = np.zeros(self.num_auvs)
        self._unreleased_steps = 1
        self._servos_on = not (m.opt.disableactuator >> SERVO_GROUP) & 1
        # what the compiled decision loop (acsla.firmware.fly) reads and writes
        self._timestep_view = timestep_view(m.ptr)
        self._timestep_model = m.ptr._address  # the model the view reads
        self._setpoint = np.empty((3, self.num_auvs))
        self._yaw_rate = evenly_spaced(self.data.ptr.qvel, self.yaw_dof)
        self._yaw_fluid = evenly_spaced(self.data.ptr.qfrc_fluid, self.yaw_dof)
        self._yaw_damping = evenly_spaced(m.ptr.dof_damping, self.yaw_dof)
        self.yaw_gain = np.zeros(self.num_auvs)  # unused unless split (below)
        self.yaw_inertia = np.zeros(self.num_auvs)
        if not self.yaw_split:
            return
        self.yaw_gain = m.actuator_gainprm[yaw, 0].copy()
        self._yaw_damping[:] = self.yaw_gain
        data = mujoco.MjData(m.ptr)
        mujoco.mj_forward(m.ptr, data)
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m.ptr, data, mass)
        self.yaw_inertia = mass[self.yaw_dof, self.yaw_dof]  # body-frame yaw inertia, armature included

    def step(self, nstep: int = 1) -> None:
        """Advance nstep MuJoCo steps, ticking the attached controller every `control_every` steps.

        The controller is the vehicles' own firmware (the autopilot): ticking it here means that
        any caller that steps the physics (a dm_control Environment with n_sub_steps, a video
        loop, a test) runs the same closed loop. The ticks (the controller's hold law), the split
        yaw servo's clamps and MuJoCo's steps all run in one compiled call, acsla.firmware.fly,
        with the GIL released (so batched worlds on threads overlap); one mj_step1 at the end brings
        positions, contacts and cameras up to date, as dm_control's own step does.
        """
        if self.controller is None:
            super().step(nstep)
            return
        m, d = self.model.ptr, self.data.ptr
        unstable = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        ctrl = self._servo_ctrl
        if m._address != self._timestep_model:  # the structs' addresses are read at every call, never kept stale
            self._timestep_view, self._timestep_model = timestep_view(m), m._address
        self._phase, self.controller.tick, self._any_clamped, self._unreleased_steps = fly(
            m._address, d._address, self._timestep_view, nstep, self._phase, self.controller.tick, self._any_clamped, self._unreleased_steps,
            self.control_every, self._timestep, self._clamped_timestep, *self.controller.hold(),
            self._qpos, self.qpos_adr, self._z, self._setpoint, ctrl["surge"], ctrl["heave"], ctrl["yaw"],
            self.yaw_split, self._yaw_target, self._yaw_rate, self._yaw_fluid, self.yaw_gain, self.yaw_torque_limit, self.yaw_inertia,
            self._yaw_clamped, self._yaw_damping, self._servos_on,
        )
        mujoco.mj_step1(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > unstable or not np.isfinite(d.qvel).all():
            raise UnstablePhysics(
                f"the physics went unstable at t = {d.time:.2f} s (mjWARN_BADQACC): physics.timestep {m.opt.timestep:g} s is too coarse for this "
                f"scenario with the {self.integrator} integrator; use a smaller physics.timestep or physics.preset reference"
            )

    def reset_control_phase(self) -> None:
        """Episode start: the next step begins with a control tick, every yaw servo unclamped."""
        self._phase = 0
        self._yaw_clamped[:] = False
        self._any_clamped = False
        if self.yaw_split and self._servos_on:
            self._yaw_damping[:] = self.yaw_gain

    # --- state, in the world frame (z up, surface at z = 0) ---------------------------------
    def auv_positions(self) -> np.ndarray:
        """(N, 3) hull centres."""
        return self.data.xpos[self.root_body].copy()

    def auv_orientations(self) -> np.ndarray:
        """(N, 3, 3) body-to-world rotations."""
        return self.data.xmat[self.root_body].reshape(-1, 3, 3).copy()

    def auv_headings(self) -> np.ndarray:
        """(N,) yaw of the hull axis, radians, 0 along +x, counter-clockwise: atan2 of the body x
        axis' world y and x, read from the free joint's quaternion (current between mj_steps)."""
        _heading_terms(self._qpos, self.qpos_adr, self._heading_terms)
        return np.arctan2(self._heading_terms[0], self._heading_terms[1])  # numpy's, as every result so far

    def auv_depths(self) -> np.ndarray:
        return -self._z

    def auv_world_velocities(self) -> np.ndarray:
        """(N, 3) linear velocity of the hull centre in the world frame."""
        return self.data.qvel[self.qvel_adr[:, None] + np.arange(3)].copy()

    def auv_body_velocities(self) -> np.ndarray:
        """(N, 3) surge, sway, heave: the hull centre's velocity in the body frame."""
        return np.einsum("nji,nj->ni", self.auv_orientations(), self.auv_world_velocities())

    def auv_angular_velocities(self) -> np.ndarray:
        """(N, 3) roll, pitch, yaw rates in the body frame."""
        return self.data.qvel[self.qvel_adr[:, None] + np.arange(3, 6)].copy()

    def sonar_origins(self) -> np.ndarray:
        return self.data.site_xpos[self.sonar_site].copy()

    def target_positions(self) -> np.ndarray:
        return self.data.mocap_pos[self.target_mocap].copy()

    # --- writes allowed only at episode start ---------------------------------------------
    def place_auvs(self, xy: np.ndarray, depth: float, headings: np.ndarray) -> None:
        """Put the hulls at rest (episode start only: during a mission they move by force alone)."""
        qpos = self.data.qpos
        for i, adr in enumerate(self.qpos_adr):
            qpos[adr : adr + 3] = (xy[i, 0], xy[i, 1], -depth)
            half = 0.5 * headings[i]
            qpos[adr + 3 : adr + 7] = (np.cos(half), 0.0, 0.0, np.sin(half))
        self.data.qvel[:] = 0.0
        self.data.ctrl[:] = 0.0

    def place_targets(self, xyz: np.ndarray) -> None:
        self.data.mocap_pos[self.target_mocap] = xyz

    # --- actuators -------------------------------------------------------------------------
    def set_servo_setpoints(self, speed: np.ndarray, yaw_rate: np.ndarray, heave_rate: np.ndarray) -> None:
        ctrl = self._servo_ctrl
        ctrl["surge"][:] = speed
        ctrl["heave"][:] = heave_rate
        if self.yaw_split:
            self.command_yaw(yaw_rate)
        else:
            ctrl["yaw"][:] = yaw_rate

    def command_yaw(self, rate: np.ndarray) -> None:
        """Split yaw servo: a new setpoint clamps the servo where the velocity servo would (its
        error times kv beyond ±F): damping off, the motor at ±F, until _release_yaw."""
        self._any_clamped = _command_yaw(np.asarray(rate, dtype=float), self._yaw_target, self._yaw_rate, self.yaw_gain, self.yaw_torque_limit, self._yaw_clamped, self._yaw_damping, self._servo_ctrl["yaw"], self._servos_on)
        self._unreleased_steps = 1  # the first refined step tests the release

    def enable_actuator_group(self, group: int, enabled: bool) -> None:
        """Switch an actuator group on or off; the split yaw servo's damping goes with its group."""
        bit = 1 << group
        opt = self.model.opt
        opt.disableactuator = (opt.disableactuator & ~bit) | (0 if enabled else bit)
        if group == SERVO_GROUP:
            self._servos_on = enabled
            if self.yaw_split:
                self._yaw_clamped[:] = False
                self._any_clamped = False
                self._yaw_damping[:] = self.yaw_gain if enabled else 0.0

    def seabed_contacts(self) -> int:
        """Contacts between any geom and the seabed or a rock (a hull touching the bottom)."""
        if self.data.ncon == 0:
            return 0
        geoms = np.stack([self.data.contact.geom1[: self.data.ncon], self.data.contact.geom2[: self.data.ncon]])
        ground = np.concatenate([[self.seabed_hfield_geom], self.rock_geoms])
        return int(np.isin(geoms, ground).any(axis=0).sum())

    def warnings(self) -> int:
        """Total count of MuJoCo warnings raised so far (instability, contact overflow, ...)."""
        return int(sum(w.number for w in self.data.warning))


def world_mjcf(scenario: Scenario) -> tuple[str, dict[str, bytes]]:
    """The world's MJCF text and assets, written once per scenario in a process: printing the
    seabed mesh's 90,000 numbers is most of a world's build time, and a batched env, an evaluation
    worker or a test suite builds the same world again and again."""
    key = repr(scenario)  # the whole scenario, seabed file name included (its depths load once per file too)
    if key not in _MJCF:
        while len(_MJCF) >= MJCF_CACHE_SIZE:
            _MJCF.pop(next(iter(_MJCF)))  # the oldest
        root = build_model(scenario, SeabedMap.from_scenario(scenario))
        _MJCF[key] = (root.to_xml_string(), root.get_assets())
    return _MJCF[key]


def make_physics(scenario: Scenario) -> WorldPhysics:
    physics = WorldPhysics.from_xml_string(*world_mjcf(scenario))
    physics.setup(scenario, SeabedMap.from_scenario(scenario))
    return physics
