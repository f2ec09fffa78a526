"""A MuJoCo world built from a :class:`~kinotamp.world.scene.Scene`: the simulator of the planner.

One :class:`World` holds one compiled model and one ``MjData``. A :class:`Snapshot` saves the
full dynamic state (qpos, qvel, act, ctrl, the solver's warm start, time), so a hybrid node stores
a snapshot, never a model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from kinotamp.model.state import CarryRef, SleepState, Snapshot
from kinotamp.world.meshes import mesh_parts
from kinotamp.world.robots import (
    OBJECT_GROUP,
    ROBOT_GROUP,
    WORLD_GROUP,
    RobotSpec,
    add_self_collision_excludes,
    build_robot,
    place_base,
)
from kinotamp.world.scene import Box, Scene

__all__ = ["CarryRef", "HandExtent", "Snapshot", "World", "build_world", "build_spec", "TIMESTEP"]

TIMESTEP = 0.002
# MuJoCo's sleeping islands: a kinematic tree at rest (every velocity under
# ``opt.sleep_tolerance``, 1 mm/s, for mjMINAWAKE steps) leaves the pipeline until something
# awake touches it, its qpos is written, or its velocity is set. Blocks standing in stacks are
# most of a large scene's contacts, so this is what makes a step cheap in a large scene (n=20 at
# rest: 111 -> 27 us a step; replaying a 106-action plan: 38 -> 12 s; `benchmarks/sleep_speed.py`).
# The robot is actuated, so it never sleeps.
SLEEP = True
_SLEEP_ARRAYS = (
    "tree_asleep",
    "tree_awake",
    "body_awake",
    "body_awake_ind",
    "parent_awake_ind",
    "dof_awake_ind",
)
_SLEEP_COUNTS = ("ntree_awake", "nbody_awake", "nparent_awake", "nv_awake")


def _look_at_quat(pos, target) -> np.ndarray:
    """A camera orientation looking from ``pos`` at ``target`` with world +z up in the image."""
    fwd = np.asarray(target, float) - np.asarray(pos, float)
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 0.0, 1.0])
    if abs(fwd @ up) > 0.999:
        up = np.array([1.0, 0.0, 0.0])  # looking straight down: image up is world +x
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)
    mat = np.stack([right, cam_up, -fwd], axis=1)  # camera looks along its -z
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, mat.flatten())
    return q


def build_spec(scene: Scene) -> tuple[mujoco.MjSpec, RobotSpec]:
    """The MuJoCo model specification of ``scene`` (robot, table, fixtures, objects, cameras) and its
    robot."""
    spec, robot = build_robot(scene.robot)
    add_self_collision_excludes(spec, robot)
    spec.modelname = f"kinotamp-{scene.domain or 'scene'}"
    _set_options(spec)
    world = spec.worldbody
    place_base(spec, robot, scene.robot_base)
    _add_surfaces(world, scene)
    _add_fixtures(spec, world, scene)
    _add_drawers(world, scene)
    _add_objects(spec, world, scene)
    for c in scene.cameras:
        world.add_camera(name=c.name, pos=list(c.pos), quat=_look_at_quat(c.pos, c.lookat), fovy=c.fovy)
    return spec, robot


def _set_options(spec: mujoco.MjSpec) -> None:
    """The physics (time step, elliptic cones, implicit-fast integrator) and the offscreen view."""
    opt = spec.option
    opt.timestep = TIMESTEP
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if SLEEP:
        opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]


def _add_surfaces(world: Any, scene: Scene) -> None:
    """The light, the floor, the table and the regions' slabs."""
    light = world.add_light(name="sun", pos=[0.3, 0, 3.0], dir=[0, 0, -1])
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.diffuse = [0.45, 0.45, 0.45]
    light.specular = [0.05, 0.05, 0.05]
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, min(0.0, scene.table.pos[2] - scene.table.size[2] / 2)],
        rgba=[0.82, 0.82, 0.8, 1],
        contype=WORLD_GROUP,
        conaffinity=OBJECT_GROUP,
    )
    t = scene.table
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[s / 2 for s in t.size],
        pos=list(t.pos),
        rgba=[0.76, 0.6, 0.42, 1],
        contype=WORLD_GROUP,
        conaffinity=OBJECT_GROUP | ROBOT_GROUP,
        friction=[1.0, 0.005, 0.0001],
    )
    for r in scene.regions:
        if r.height <= 0:  # a marking on the table top: drawn, never touched
            world.add_geom(
                name=r.name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[r.size[0] / 2, r.size[1] / 2, 0.0002],
                pos=[r.center[0], r.center[1], scene.table_top + 0.0002],
                rgba=list(r.rgba),
                contype=0,
                conaffinity=MARK_GROUP,  # a bit no geom's contype has: never in contact
            )
            continue
        # A thin slab whose top is the region's surface; objects stand on it.
        world.add_geom(
            name=r.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[r.size[0] / 2, r.size[1] / 2, r.slab / 2],
            pos=[r.center[0], r.center[1], scene.table_top + r.height - r.slab / 2],
            rgba=list(r.rgba),
            contype=WORLD_GROUP,
            conaffinity=OBJECT_GROUP | ROBOT_GROUP,
            friction=[1.0, 0.005, 0.0001],
        )


def _add_fixtures(spec: mujoco.MjSpec, world: Any, scene: Scene) -> None:
    """The scene's fixtures (containers' walls included) as static geoms."""
    for f in scene.all_fixtures:
        if f.shape == "box":
            world.add_geom(
                name=f.name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[s / 2 for s in f.size],
                pos=list(f.pos),
                quat=list(f.quat),
                rgba=list(f.rgba),
                contype=WORLD_GROUP,
                conaffinity=OBJECT_GROUP | ROBOT_GROUP,
            )
        else:
            kw = dict(rgba=list(f.rgba), contype=WORLD_GROUP, conaffinity=OBJECT_GROUP | ROBOT_GROUP)
            g = world.add_geom(name=f.name, pos=list(f.pos), quat=list(f.quat), **kw)
            _shape(spec, g, f, world, dict(kw, quat=list(f.quat)))


MARK_GROUP = 128  # the collision bit of a region marked on the table (height 0): kept, never touched
DRAWER_DAMPING = 8.0  # N s/m on a drawer's slide: it stops within a few mm once let go
DRAWER_FRICTION = 0.5  # N of dry friction in the slide: at rest it stays where it was left
DRAWER_MASS = 0.6  # kg of a drawer (its floor, panel and walls together)


def _add_drawers(world: Any, scene: Scene) -> None:
    """Each drawer as a body on a slide joint ``{name}_slide`` along its front's direction (the
    cabinet's panels are fixtures); its boxes are the scene's at the closed position, so joint value
    q is q metres out. Contact groups are the fixtures': objects and the robot touch it."""
    top = scene.table_top
    for dr in scene.drawers:
        parts = dr.drawer_parts(top, 0.0)
        floor = parts[0]
        body = world.add_body(name=dr.name, pos=list(floor.pos))
        ux, uy = dr.u
        body.add_joint(
            name=f"{dr.name}_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[ux, uy, 0.0],
            range=[0.0, dr.travel],
            damping=DRAWER_DAMPING,
            frictionloss=DRAWER_FRICTION,
            armature=0.05,
        )
        vol = sum(p.size[0] * p.size[1] * p.size[2] for p in parts)
        for p in parts:
            body.add_geom(
                name=p.name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[x / 2 for x in p.size],
                pos=[a - b for a, b in zip(p.pos, floor.pos)],
                rgba=list(p.rgba),
                mass=DRAWER_MASS * p.size[0] * p.size[1] * p.size[2] / vol,
                friction=[1.0, 0.005, 0.0001],
                condim=4 if p.name.endswith(("_handle", "_floor")) else 3,
                contype=WORLD_GROUP,
                conaffinity=OBJECT_GROUP | ROBOT_GROUP,
            )


def _add_objects(spec: mujoco.MjSpec, world: Any, scene: Scene) -> None:
    """The movable objects, each a free body with one frictional geom (a mesh of several parts:
    one geom a part, the first named after the object)."""
    for o in scene.objects:
        b = world.add_body(name=o.name, pos=list(o.pos), quat=list(o.quat))
        b.add_freejoint(name=f"{o.name}_free")
        kw = dict(
            rgba=list(o.rgba),
            mass=o.mass,
            friction=[o.friction, 0.005, 0.0001],
            condim=4,
            solref=[0.004, 1],
            solimp=[0.99, 0.999, 0.0005, 0.5, 2],
            contype=OBJECT_GROUP,
            conaffinity=WORLD_GROUP | OBJECT_GROUP | ROBOT_GROUP,
        )
        g = b.add_geom(name=o.name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in o.size], **kw)
        if o.shape != "box":
            _shape(spec, g, o, b, kw)


def _shape(spec: mujoco.MjSpec, g: mujoco.MjsGeom, b: Box, parent: Any, kw: dict) -> None:
    """Make geom ``g`` the cylinder or mesh ``b`` describes, its bounding box centred on its frame.
    A mesh collides through its convex hull (MuJoCo's rule); its inertia is the hull's, for ``mass``.
    A mesh of several parts (:func:`~kinotamp.world.meshes.mesh_parts`) is ``g`` for its first and
    one more unnamed geom on ``parent`` (made with ``kw``, as ``g`` was) for each other part;
    ``kw``'s mass, if any, is shared among the parts by the volumes of their bounding boxes."""
    if b.shape == "cylinder":
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = [b.size[0] / 2, b.size[2] / 2, 0.0]
        return
    parts = [p * b.scale for p in mesh_parts(b.mesh, f"{b.name}.mesh")]
    allp = np.concatenate(parts)
    offset = np.asarray(g.pos) - (allp.min(axis=0) + allp.max(axis=0)) / 2
    if len(parts) == 1:
        mesh = spec.add_mesh(name=f"{b.name}_mesh", file=b.mesh, scale=[b.scale] * 3)
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        g.type, g.meshname, g.pos = mujoco.mjtGeom.mjGEOM_MESH, mesh.name, list(offset)
        return
    vols = np.array([np.prod(np.ptp(p, axis=0)) for p in parts])
    for i, p in enumerate(parts):
        mesh = spec.add_mesh(name=f"{b.name}_mesh{i}", uservert=p.ravel().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = g if i == 0 else parent.add_geom(**kw)
        geom.type, geom.meshname, geom.pos = mujoco.mjtGeom.mjGEOM_MESH, mesh.name, list(offset)
        if "mass" in kw:
            geom.mass = float(kw["mass"] * vols[i] / vols.sum())


@dataclass(frozen=True, slots=True)
class HandExtent:
    """Axis-aligned boxes, in the tool frame, around the finger pads, the whole hand and its palm:
    each a (lo, hi) pair of (3,) corners, m. ``pads[1][2]`` is how far the fingertips reach past
    the tool frame along the approach."""

    pads: tuple[np.ndarray, np.ndarray]
    hand: tuple[np.ndarray, np.ndarray]
    palm: tuple[np.ndarray, np.ndarray]  # the hand less its fingers (the bodies the finger joints move)


def _box_in_frame(m, d, geoms: list[int], site: int) -> tuple[np.ndarray, np.ndarray]:
    """The (lo, hi) corners, in the frame of ``site``, of the box around the geoms' bounding boxes
    (``geom_aabb``: centre and half-extents in each geom's frame) at the kinematics in ``d``."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    r_site, p_site = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
    pts = []
    for g in geoms:
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = c + signs * h
        world = d.geom_xpos[g] + local @ d.geom_xmat[g].reshape(3, 3).T
        pts.append((world - p_site) @ r_site)
    allp = np.concatenate(pts)
    return allp.min(axis=0), allp.max(axis=0)


class World:
    """A compiled scene and its simulation state, with helpers for the planner."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        spec, self.robot = build_spec(scene)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.robot.arm_joints])
        self.arm_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in self.robot.arm_joints])
        self.arm_act = np.array([m.actuator(f"act_{j}").id for j in self.robot.arm_joints])
        self.grip_act = m.actuator(self.robot.gripper_actuator).id
        self.finger_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.robot.finger_joints])
        self.tcp = m.site(self.robot.tcp_site).id
        self.object_names = tuple(o.name for o in scene.objects)
        self.object_body = {n: m.body(n).id for n in self.object_names}
        self.object_qpos = {n: m.jnt_qposadr[m.joint(f"{n}_free").id] for n in self.object_names}
        self.object_dof = {n: m.jnt_dofadr[m.joint(f"{n}_free").id] for n in self.object_names}
        self.pad_geoms = (m.geom(self.robot.pad_geoms[0]).id, m.geom(self.robot.pad_geoms[1]).id)
        self.object_sizes = {o.name: np.array(o.size, float) for o in scene.objects}
        self.object_shapes = {o.name: o.shape for o in scene.objects}
        self.object_geom = {n: m.geom(n).id for n in self.object_names}  # its first (or only) geom
        # every geom of each object (a mesh of several parts has one a part)
        self.object_geoms = {n: np.flatnonzero(m.geom_bodyid == b) for n, b in self.object_body.items()}
        self._parts: dict[str, list[np.ndarray]] = {}
        self.hand_bodies = frozenset(
            i for i in range(m.nbody) if self._under(i, m.body(self.robot.hand_body).id)
        )
        self.arm_limits = m.jnt_range[[m.joint(j).id for j in self.robot.arm_joints]].copy()
        self.drawer_names = tuple(d.name for d in scene.drawers)
        self.drawer_qpos = {n: int(m.jnt_qposadr[m.joint(f"{n}_slide").id]) for n in self.drawer_names}
        self.drawer_dof = {n: int(m.jnt_dofadr[m.joint(f"{n}_slide").id]) for n in self.drawer_names}
        self.drawer_body = {n: m.body(n).id for n in self.drawer_names}
        self.handle_geom = {n: m.geom(f"{n}_handle").id for n in self.drawer_names}
        self._hand_extent: HandExtent | None = None
        self.reset()
        self._all_awake = self._get_sleep()  # after a reset every tree is awake

    def _under(self, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = self.model.body_parentid[body]
        return False

    # -- state --------------------------------------------------------------------------------

    def reset(self) -> None:
        """The scene's initial state: objects where the scene puts them, the arm at home, the hand open."""
        mujoco.mj_resetData(self.model, self.data)
        self.carry: CarryRef | None = None
        self.set_arm(self.robot.home)
        self.data.ctrl[self.arm_act] = self.robot.home
        self.data.ctrl[self.grip_act] = self.model.actuator_ctrlrange[self.grip_act][1]
        self.data.qpos[self.finger_qpos] = self.model.actuator_ctrlrange[self.grip_act][1]
        for d in self.scene.drawers:
            self.data.qpos[self.drawer_qpos[d.name]] = d.opening
        mujoco.mj_forward(self.model, self.data)

    def snapshot(self) -> Snapshot:
        """The simulation state, to restore later."""
        d = self.data
        return Snapshot(
            d.time,
            d.qpos.copy(),
            d.qvel.copy(),
            d.act.copy(),
            d.ctrl.copy(),
            d.qacc_warmstart.copy(),
            d.mocap_pos.copy(),
            d.mocap_quat.copy(),
            self.carry,
            self._get_sleep() if self.model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP) else None,
        )

    def restore(self, snap: Snapshot) -> None:
        """Put the simulation back into the state ``snap``."""
        d = self.data
        d.time = snap.time
        d.qpos[:] = snap.qpos
        d.qvel[:] = snap.qvel
        d.act[:] = snap.act
        d.ctrl[:] = snap.ctrl
        d.qacc_warmstart[:] = snap.qacc_warmstart
        d.mocap_pos[:] = snap.mocap_pos
        d.mocap_quat[:] = snap.mocap_quat
        self.carry = snap.carry
        if snap.sleep is not None:
            # Every tree awake for one forward pass, so that the kinematics of all of them are
            # those of the restored qpos (a sleeping tree's are not recomputed), then the sleep
            # state of the snapshot, so that stepping on is what it was from the snapshot.
            self._set_sleep(self._all_awake)
            mujoco.mj_forward(self.model, self.data)
            self._set_sleep(snap.sleep)
        mujoco.mj_forward(self.model, self.data)

    def wake_all(self) -> None:
        """Wake every tree of the simulation (an object moved by hand must not stay asleep where
        it was); the kinematics are recomputed at the next forward pass."""
        self._set_sleep(self._all_awake)

    def _get_sleep(self) -> SleepState:
        """MuJoCo's sleep state: ``tree_asleep`` and what ``mj_updateSleep`` derives from it
        (written back together, or the engine finds contacts of geoms it thinks asleep)."""
        d = self.data
        return SleepState(
            tuple(getattr(d, k).copy() for k in _SLEEP_ARRAYS),
            tuple(int(getattr(d, k)) for k in _SLEEP_COUNTS),
        )

    def _set_sleep(self, s: SleepState) -> None:
        d = self.data
        for k, v in zip(_SLEEP_ARRAYS, s.arrays, strict=True):
            getattr(d, k)[:] = v
        for k, n in zip(_SLEEP_COUNTS, s.counts, strict=True):
            setattr(d, k, n)

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps."""
        mujoco.mj_step(self.model, self.data, nstep=n)

    def simulate(self, seconds: float) -> None:
        """Advance the physics by about ``seconds`` (at least one step)."""
        self.step(max(1, int(round(seconds / self.model.opt.timestep))))

    # -- robot --------------------------------------------------------------------------------

    @property
    def arm_q(self) -> np.ndarray:
        """The arm's joint positions."""
        return self.data.qpos[self.arm_qpos].copy()

    def set_arm(self, q: npt.ArrayLike) -> None:
        """Set the arm's joints to ``q`` at rest (no physics step)."""
        self.data.qpos[self.arm_qpos] = q
        self.data.qvel[self.arm_dof] = 0

    def command_arm(self, q: npt.ArrayLike) -> None:
        """Set the arm's servo targets to ``q``."""
        self.data.ctrl[self.arm_act] = q

    def command_gripper(self, opening: float) -> None:
        """Target opening of each finger in metres (0 closes with the bounded force)."""
        lo, hi = self.model.actuator_ctrlrange[self.grip_act]
        self.data.ctrl[self.grip_act] = float(np.clip(opening, lo, hi))

    @property
    def finger_opening(self) -> float:
        """The fingers' mean opening, m."""
        return float(self.data.qpos[self.finger_qpos].mean())

    def in_hand(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of object (or drawer) ``name`` in the tool frame, now."""
        p, r = self.tcp_pose()
        b = self.object_body[name] if name in self.object_body else self.drawer_body[name]
        return r.T @ (self.data.xpos[b] - p), r.T @ self.data.xmat[b].reshape(3, 3)

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation matrix (3, 3) of the tool frame."""
        return self.data.site_xpos[self.tcp].copy(), self.data.site_xmat[self.tcp].reshape(3, 3).copy()

    # -- objects ------------------------------------------------------------------------------

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and quaternion (w, x, y, z) of a free object."""
        a = self.object_qpos[name]
        return self.data.qpos[a : a + 3].copy(), self.data.qpos[a + 3 : a + 7].copy()

    def object_poses(self) -> dict[str, np.ndarray]:
        """Every object's free-joint pose (position and quaternion)."""
        return {n: self.data.qpos[a : a + 7].copy() for n, a in self.object_qpos.items()}

    def object_velocity(self, name: str) -> tuple[float, float]:
        """Linear (m/s) and angular (rad/s) speed of a free object."""
        a = self.object_dof[name]
        v = self.data.qvel[a : a + 6]
        return float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))

    def geom_label(self, geom: int) -> str:
        """A geom's name, or its body's where the geom has none (a robot link's mesh)."""
        g = self.model.geom(geom)
        return g.name or self.model.body(self.model.geom_bodyid[geom]).name

    def drawer_q(self, name: str) -> float:
        """How far the drawer ``name`` is out, m (its slide joint's value)."""
        return float(self.data.qpos[self.drawer_qpos[name]])

    def drawer_positions(self) -> dict[str, float]:
        """Every drawer's joint value, m."""
        return {n: float(self.data.qpos[a]) for n, a in self.drawer_qpos.items()}

    def set_drawer(self, name: str, q: float) -> None:
        """Put the drawer ``name`` at joint value ``q`` at rest (no physics step; objects in it stay
        where they are)."""
        self.data.qpos[self.drawer_qpos[name]] = q
        self.data.qvel[self.drawer_dof[name]] = 0.0
        self.wake_all()

    def object_size(self, name: str) -> np.ndarray:
        """Full extents (3,) of the object's bounding box in its own frame."""
        return self.object_sizes[name].copy()

    def object_shape(self, name: str) -> str:
        """'box', 'cylinder' or 'mesh'."""
        return self.object_shapes[name]

    def contacts_of(self, geom: int | npt.ArrayLike) -> set[int]:
        """Geoms in contact with ``geom`` (or with any of several geoms: an object's parts) now."""
        d = self.data
        mine = {int(g) for g in np.ravel(np.asarray(geom, int))}
        out = set()
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 in mine:
                out.add(int(c.geom2))
            elif c.geom2 in mine:
                out.add(int(c.geom1))
        return out

    def geoms_named(self, name: str) -> np.ndarray:
        """The geoms of the object ``name`` (all its parts), or the one geom of that name."""
        if name in self.object_geoms:
            return self.object_geoms[name]
        return np.array([self.model.geom(name).id])

    def resting_under(self, name: str, tol: float = 0.005) -> list[str]:
        """The names of the world's and the other objects' geoms that object ``name`` stands on
        now: within ``tol`` of it, their tops within ``tol`` of its lowest point. A bowl on a
        stove stands on the burner and on the region kinotamp keeps under it; a lift may leave
        them all (the robot is not counted)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)  # the geoms where the joints are now
        mine = self.object_geoms[name]
        box = self._aabb(mine)
        bottom = float(box[0][2])
        owner = {int(g): n for n, gs in self.object_geoms.items() for g in gs}
        out = []
        for g in range(m.ngeom):
            if g in mine or not m.geom_contype[g] & (WORLD_GROUP | OBJECT_GROUP):
                continue
            if m.geom_contype[g] & ROBOT_GROUP:
                continue
            (gmin, gmax) = self._aabb([g])
            if gmax[2] > bottom + tol or gmax[2] < bottom - 2 * tol:
                continue
            if np.any(gmin[:2] > box[1][:2] + tol) or np.any(gmax[:2] < box[0][:2] - tol):
                continue
            named = owner.get(g) or m.geom(g).name
            if named and any(mujoco.mj_geomDistance(m, d, int(a), g, tol, None) < tol for a in mine):
                out.append(named)
        return sorted(set(out))

    def _aabb(self, geoms) -> tuple[np.ndarray, np.ndarray]:
        """The world box around ``geoms`` now (their own boxes turned into the world)."""
        m, d = self.model, self.data
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for g in geoms:
            c = d.geom_xpos[g] + d.geom_xmat[g].reshape(3, 3) @ m.geom_aabb[g, :3]
            half = np.abs(d.geom_xmat[g].reshape(3, 3)) @ m.geom_aabb[g, 3:]
            lo, hi = np.minimum(lo, c - half), np.maximum(hi, c + half)
        return lo, hi

    def object_parts(self, name: str) -> list[np.ndarray]:
        """The convex parts of a mesh object of several parts, each as its vertices in the object's
        frame (:func:`~kinotamp.world.meshes.mesh_parts`, centred as the world centres them);
        empty for any other object."""
        if name not in self._parts:
            o = self.scene.object(name)
            parts = mesh_parts(o.mesh, f"{name}.mesh") if o.shape == "mesh" else []
            if len(parts) > 1:
                allp = np.concatenate(parts) * o.scale
                centre = (allp.min(axis=0) + allp.max(axis=0)) / 2
                parts = [p * o.scale - centre for p in parts]
            self._parts[name] = parts if len(parts) > 1 else []
        return self._parts[name]

    def hand_extent(self) -> HandExtent:
        """The hand's bounding boxes in its tool frame (``tcp``: +z the approach, y the closing
        direction), measured once from the compiled model with the fingers closed: the two pads'
        and the whole hand's (every geom on the hand's bodies)."""
        if self._hand_extent is None:
            m = self.model
            d = mujoco.MjData(m)
            d.qpos[:] = self.data.qpos
            d.qpos[self.finger_qpos] = 0.0
            mujoco.mj_kinematics(m, d)
            pads = _box_in_frame(m, d, list(self.pad_geoms), self.tcp)
            hand = [g for g in range(m.ngeom) if m.geom_bodyid[g] in self.hand_bodies]
            fingers = {int(m.jnt_bodyid[m.joint(j).id]) for j in self.robot.finger_joints}
            palm = [g for g in hand if not any(self._under(int(m.geom_bodyid[g]), f) for f in fingers)]
            self._hand_extent = HandExtent(
                pads, _box_in_frame(m, d, hand, self.tcp), _box_in_frame(m, d, palm or hand, self.tcp)
            )
        return self._hand_extent

    def support_geom(self, support: str, obj: str) -> str:
        """The geom that ``support`` names for ``obj`` standing on it: ``support`` itself when it is a
        geom (the table, an object), a drawer's floor for a drawer, else the part of the holder of that
        name (a container's floor, a shelf's board) that ``obj`` touches now, or the holder's first
        part when it touches none.
        ``KeyError`` naming the valid supports when there is no such geom or holder."""
        m = self.model
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, support) >= 0:
            return support
        if support in self.drawer_body:  # what is in a drawer stands on its floor
            return f"{support}_floor"
        parts = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name.startswith(f"{support}_")]
        if not parts:
            holders = sorted(
                {c.name for c in self.scene.containers}
                | {c.name for c in self.scene.shelves}
                | {d.name for d in self.scene.drawers}
            )
            raise KeyError(
                f"'{support}' is no geom or holder of the scene; holders: {', '.join(holders) or 'none'}"
            )
        touching = self.contacts_of(self.object_geoms[obj]) if obj in self.object_geoms else set()
        for name in parts:
            if m.geom(name).id in touching:
                return name
        return parts[0]

    def held_objects(self) -> list[str]:
        """Objects that both finger pads touch, then the drawers whose handle both pads touch."""
        left = self.contacts_of(self.pad_geoms[0])
        right = self.contacts_of(self.pad_geoms[1])
        held = [
            n
            for n, gs in self.object_geoms.items()
            if any(int(g) in left for g in gs) and any(int(g) in right for g in gs)
        ]
        return held + [n for n, g in self.handle_geom.items() if g in left and g in right]

    def tilt(self, name: str) -> float:
        """Angle in radians between the object's z axis and the world's."""
        _, q = self.object_pose(name)
        w, x, y, z = q
        zz = 1 - 2 * (x * x + y * y)
        return math.acos(max(-1.0, min(1.0, zz)))


def build_world(scene: Scene) -> World:
    """A simulated world of ``scene``."""
    return World(scene)
