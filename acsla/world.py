"""The physical world: N AUV hulls over a seabed, stepped through MuJoCo, read in domain words.

`build_model` assembles the MJCF (arena + seabed + rocks + target markers + hulls) with
dm_control.mjcf; `WorldPhysics` is the compiled model with methods named for what a searcher
needs to know (positions, headings, speeds, target cells). The seabed exists twice: a heightfield
for contact and pictures, and a mesh copy of the same triangulation in geom group 3 that only the
sonar's rays see (it traces several times faster with identical distances).
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
from dm_control import mjcf
from dm_control import mujoco as dm_mujoco

from acsla import paths
from acsla.scenario import Scenario
from acsla.seabed import SeabedMap

# Geom groups: 0 rocks and targets, 1 hulls, 2 heightfield and decoration, 3 ray-only seabed mesh,
# 4 hidden trim masses. The sonar sees groups 0, 1 and 3.
SONAR_GEOM_GROUPS = np.array([1, 1, 0, 1, 0, 0], dtype=np.uint8)
HFIELD_BASE = 1.0  # m of solid under the deepest point of the heightfield
SERVO_GROUP, HEAVE_GROUP, THRUST_GROUP = 0, 1, 3
MJCF_CACHE_SIZE = 8  # scenarios whose world MJCF a process keeps
_MJCF: dict[str, tuple[str, dict[str, bytes]]] = {}


class Controller(Protocol):
    def update(self) -> None:
        """Set the actuator controls from the current state."""


def auv_prefix(i: int) -> str:
    return f"auv{i}"


def build_model(scenario: Scenario, seabed: SeabedMap) -> mjcf.RootElement:
    """The MJCF of the whole world for this scenario (no per-episode state: targets are mocap)."""
    paths.require_checkout()
    arena = mjcf.from_path(str(paths.ARENA_XML), escape_separators=True)
    sx, sy = scenario.region.size
    ph = scenario.physics
    arena.option.timestep = ph.timestep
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
        frame = arena.worldbody.attach(hull)
        frame.add("freejoint")
    return arena


class WorldPhysics(dm_mujoco.Physics):
    """The compiled world; every getter is vectorised over the AUVs."""

    def setup(self, scenario: Scenario, seabed: SeabedMap) -> None:
        """Cache ids and write the seabed heights; called once after compiling."""
        m = self.model
        self.controller: Controller | None = None
        self.control_every = scenario.physics.control_every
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

    def step(self, nstep: int = 1) -> None:
        """Advance nstep MuJoCo steps, ticking the attached controller every `control_every` steps.

        The controller is the vehicles' own firmware (the autopilot): ticking it here means that
        any caller that steps the physics (a dm_control Environment with n_sub_steps, a video
        loop, a test) runs the same closed loop.
        """
        if self.controller is None:
            super().step(nstep)
            return
        while nstep > 0:
            if self._phase == 0:
                self.controller.update()
            block = min(nstep, self.control_every - self._phase)
            super().step(block)
            self._phase = (self._phase + block) % self.control_every
            nstep -= block

    def reset_control_phase(self) -> None:
        self._phase = 0

    # --- state, in the world frame (z up, surface at z = 0) ---------------------------------
    def auv_positions(self) -> np.ndarray:
        """(N, 3) hull centres."""
        return self.data.xpos[self.root_body].copy()

    def auv_orientations(self) -> np.ndarray:
        """(N, 3, 3) body-to-world rotations."""
        return self.data.xmat[self.root_body].reshape(-1, 3, 3).copy()

    def auv_headings(self) -> np.ndarray:
        """(N,) yaw of the hull axis, radians, 0 along +x, counter-clockwise."""
        xmat = self.data.xmat[self.root_body]
        return np.arctan2(xmat[:, 3], xmat[:, 0])

    def auv_depths(self) -> np.ndarray:
        return -self.data.xpos[self.root_body, 2]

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
        ctrl = self.data.ctrl
        ctrl[self.act["surge"]] = speed
        ctrl[self.act["yaw"]] = yaw_rate
        ctrl[self.act["heave"]] = heave_rate

    def enable_actuator_group(self, group: int, enabled: bool) -> None:
        bit = 1 << group
        opt = self.model.opt
        opt.disableactuator = (opt.disableactuator & ~bit) | (0 if enabled else bit)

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
