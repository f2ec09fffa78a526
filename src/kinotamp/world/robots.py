"""Robot models, built for MuJoCo from robot files (see :mod:`kinotamp.world.robot_file`).

A robot is described, not coded: a robot file names the model (URDF or MJCF, in an installed
package or at a path), the arm joints, the base, the limits and the hand; :func:`build_robot`
turns any such file into an MjSpec with actuators, and nothing here names a robot. The shipped
files are in ``kinotamp/world/robot_files/`` (see :mod:`kinotamp.world.robot_registry`).

The built-in hand: a palm and two box fingers on slide joints, kept symmetric by a joint equality
and driven together through a fixed tendon by one position actuator with a bounded force, so an
object is held by friction only. Its tool frame is the site ``tcp`` between the finger pads; the
hand approaches along the site's +z axis and closes along its y axis. A model's own two-finger
gripper is adapted to the same interface (same tendon, servo, equality, ``tcp`` site and
``pad_left``/``pad_right`` geoms), so the rest of kinotamp cannot tell the two apart.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from kinotamp.errors import RobotModelError
from kinotamp.world.robot_file import BUILTIN_TRAVEL, BuiltinHand, ModelHand, RobotFile
from kinotamp.world.robot_registry import find_robot

__all__ = [
    "RobotSpec",
    "HAND",
    "build_robot",
    "robot_spec",
    "place_base",
    "self_collision_excludes",
    "add_self_collision_excludes",
    "touching_pairs",
    "ROBOT_GROUP",
    "WORLD_GROUP",
    "OBJECT_GROUP",
]

# Collision bits: the world (table, fixtures), free objects and the robot.
WORLD_GROUP, OBJECT_GROUP, ROBOT_GROUP = 1, 2, 4


@dataclass(frozen=True, slots=True)
class HandSpec:
    """The gripper's dimensions, grip force and finger travel."""

    finger_travel: float = BUILTIN_TRAVEL  # each finger's opening from closed, m
    finger_len: float = 0.055  # along the approach axis
    finger_width: float = 0.022  # across the closing direction
    finger_thick: float = 0.01
    palm: tuple[float, float, float] = (0.03, 0.075, 0.02)  # half-extents
    grip_force: float = 20.0  # N on the tendon, about 10 N per finger
    kp: float = 1000.0


HAND = HandSpec()


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """What the world needs to know about a robot after :func:`build_robot`."""

    name: str
    arm_joints: tuple[str, ...]
    home: tuple[float, ...]
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    base_body: str
    vel_limits: tuple[float, ...] = ()  # rad/s per arm joint
    acc_limits: tuple[float, ...] = ()  # rad/s^2 per arm joint
    hand_body: str = "hand"
    tcp_site: str = "tcp"
    finger_joints: tuple[str, str] = ("finger_left", "finger_right")
    gripper_actuator: str = "gripper"
    moving_root: str = ""  # the first body that the arm joints move; everything above it is fixed
    key: str = ""  # what the robot was built from: a registered name or a robot file's path
    finger_travel: float = BUILTIN_TRAVEL  # each finger's opening from closed, m
    pad_geoms: tuple[str, str] = ("pad_left", "pad_right")
    base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    # the fingers hold only multiples of finger_travel / this (0: any opening; 1: a gripper
    # commanded only open or closed, robot file: hand.opens_fully)
    opening_steps: int = 0

    @property
    def open_width(self) -> float:
        """The widest object the hand opens around (between the pads), m."""
        return 2 * self.finger_travel


def _quat_mul(a, b):
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.asarray(a, float), np.asarray(b, float))
    return q


def _axis_angle(axis, angle):
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, float), float(angle))
    return q


def _freeze(spec: mujoco.MjSpec, values: dict[str, float], keep: set[str]) -> None:
    """Delete every joint not in ``keep``, folding ``values[name]`` into its child's frame."""
    for j in list(spec.joints):
        if j.name in keep:
            continue
        q = values.get(j.name, 0.0)
        body = j.parent
        if q != 0.0:
            if j.type == mujoco.mjtJoint.mjJNT_HINGE:
                body.quat = _quat_mul(body.quat, _axis_angle(j.axis, q))
            elif j.type == mujoco.mjtJoint.mjJNT_SLIDE:
                mat = np.zeros(9)
                mujoco.mju_quat2Mat(mat, np.asarray(body.quat, float))
                body.pos = np.asarray(body.pos) + mat.reshape(3, 3) @ (np.asarray(j.axis) * q)
        spec.delete(j)
    for e in list(spec.equalities):
        spec.delete(e)


def _add_hand(parent: mujoco.MjsBody, pos, quat, hand: HandSpec = HAND) -> None:
    """Attach the parallel-jaw hand to ``parent``; its +z axis points away from the flange."""
    body = parent.add_body(name="hand", pos=pos, quat=quat)
    body.gravcomp = 1
    hx, hy, hz = hand.palm
    body.add_geom(
        name="palm",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        pos=[0, 0, hz],
        rgba=[0.25, 0.25, 0.28, 1],
        mass=0.3,
    )
    tcp_z = 2 * hz + hand.finger_len / 2
    body.add_site(name="tcp", pos=[0, 0, tcp_z], size=[0.005, 0.005, 0.005], rgba=[1, 0, 0, 0.5])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        f = body.add_body(name=f"finger_{side}_link", pos=[0, 0, 2 * hz])
        f.gravcomp = 1
        f.add_joint(
            name=f"finger_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, sign, 0],
            range=[0, hand.finger_travel],
            damping=5.0,
            armature=0.01,
        )
        t = hand.finger_thick / 2
        f.add_geom(
            name=f"pad_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[hand.finger_width / 2, t, hand.finger_len / 2],
            pos=[0, sign * t, hand.finger_len / 2],
            rgba=[0.15, 0.15, 0.15, 1],
            mass=0.05,
            friction=[1.5, 0.02, 0.002],
            condim=4,
            solref=[0.005, 1],
            solimp=[0.95, 0.99, 0.001, 0.5, 2],
        )


def _finish_hand(
    spec: mujoco.MjSpec, hand: HandSpec = HAND, fingers: tuple[str, str] = ("finger_left", "finger_right")
) -> None:
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=fingers[0], name2=fingers[1])
    eq.data[:5] = [0, 1, 0, 0, 0]
    ten = spec.add_tendon(name="grip")
    ten.wrap_joint(fingers[0], 0.5)
    ten.wrap_joint(fingers[1], 0.5)
    act = spec.add_actuator(name="gripper", target="grip", trntype=mujoco.mjtTrn.mjTRN_TENDON)
    act.set_to_position(kp=hand.kp, kv=20.0)
    act.ctrlrange = [0, hand.finger_travel]
    act.ctrllimited = True
    act.forcerange = [-hand.grip_force, hand.grip_force]
    act.forcelimited = True


def _add_arm_actuators(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    for name, kp, kv in zip(robot.arm_joints, robot.kp, robot.kv):
        j = spec.joint(name)
        j.armature = max(j.armature, 0.05)
        j.damping = [0.0, 0.0, 0.0]
        a = spec.add_actuator(name=f"act_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=kp, kv=kv)
        a.ctrlrange = j.range
        a.ctrllimited = True


def _robot_collisions(spec: mujoco.MjSpec, moving_root: str) -> None:
    """Every robot geom is a physical body: it collides with the world, the objects and (for body
    pairs that do not touch by construction, see :func:`self_collision_excludes`) the robot
    itself. The bodies under ``moving_root`` are gravity-compensated (a real arm's controller does
    that); the fixed parts (base, torso, the other arm) are welded to the world and so never collide
    with the table or with each other."""
    moving: set[str] = set()

    def walk(b):
        moving.add(b.name)
        for c in b.bodies:
            walk(c)

    walk(spec.body(moving_root))
    for g in spec.geoms:
        g.contype, g.conaffinity = ROBOT_GROUP, WORLD_GROUP | OBJECT_GROUP | ROBOT_GROUP
    for b in spec.bodies:
        if b.name in moving:
            b.gravcomp = 1


# (robot key) -> body pairs that touch by construction, measured once per process
_EXCLUDES: dict[str, tuple[tuple[str, str], ...]] = {}
CHAIN_EXCLUDE = 3  # a moving body is never checked against its parent, grandparent or great-grandparent


def _chain(m: mujoco.MjModel, b: int) -> list[int]:
    out = []
    while b > 0:
        out.append(b)
        b = int(m.body_parentid[b])
    return out


def touching_pairs(m: mujoco.MjModel, qpos: np.ndarray, bodies: set[int]) -> set[tuple[str, str]]:
    """Pairs of distinct ``bodies`` whose geoms are in contact at ``qpos`` (names, sorted), with every
    other geom ignored and collision bits opened so that no pair is filtered out."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    saved = (m.geom_contype.copy(), m.geom_conaffinity.copy())
    try:
        inside = np.isin(m.geom_bodyid, list(bodies))
        m.geom_contype[:] = np.where(inside, 1, 0)
        m.geom_conaffinity[:] = np.where(inside, 1, 0)
        mujoco.mj_collision(m, d)
        out = set()
        for i in range(d.ncon):
            c = d.contact[i]
            a, b = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if a != b:
                out.add(tuple(sorted((m.body(a).name, m.body(b).name))))
        return out
    finally:
        m.geom_contype[:], m.geom_conaffinity[:] = saved


def self_collision_excludes(m: mujoco.MjModel, robot: RobotSpec) -> tuple[tuple[str, str], ...]:
    """The robot body pairs that touch by construction, which self-collision must not report.

    A pair is excluded when (a) a moving body and one of its ``CHAIN_EXCLUDE`` nearest ancestors
    (joint neighbours: their geoms overlap at the joint in every configuration), or (b) two robot
    bodies, at least one of them moving, are in contact at the home configuration with the fingers
    fully open or fully closed (the shoulder against the torso, the two finger pads when closed on
    nothing). Every other pair of robot bodies collides. ``m`` is a compiled model of the robot (a
    scene around it does not change the answer)."""
    robot_bodies = {
        b for b in range(1, m.nbody) if _under_root(m, b, robot.base_body) and np.any(m.geom_bodyid == b)
    }
    moving = {b for b in robot_bodies if _under_root(m, b, robot.moving_root)}
    pairs: set[tuple[str, str]] = set()
    for b in moving:
        up = _chain(m, b)
        for k in range(1, CHAIN_EXCLUDE + 1):
            if k < len(up):
                pairs.add(tuple(sorted((m.body(b).name, m.body(up[k]).name))))
    qpos = m.qpos0.copy()
    arm = [m.jnt_qposadr[m.joint(j).id] for j in robot.arm_joints]
    qpos[arm] = robot.home
    fingers = [m.jnt_qposadr[m.joint(j).id] for j in robot.finger_joints]
    for opening in (0.0, float(m.jnt_range[m.joint(robot.finger_joints[0]).id][1])):
        qpos[fingers] = opening
        pairs |= {
            p
            for p in touching_pairs(m, qpos, robot_bodies)
            if m.body(p[0]).id in moving or m.body(p[1]).id in moving
        }
    return tuple(sorted(pairs))


def _under_root(m: mujoco.MjModel, b: int, root_name: str) -> bool:
    root = m.body(root_name).id
    return root in _chain(m, b)


def add_self_collision_excludes(spec: mujoco.MjSpec, robot: RobotSpec) -> tuple[tuple[str, str], ...]:
    """Add :func:`self_collision_excludes` to ``spec`` (measured on a robot-only copy, once per
    robot and process); returns the pairs."""
    key = robot.key or robot.name
    if key not in _EXCLUDES:
        probe, _ = build_robot(key)
        _EXCLUDES[key] = self_collision_excludes(probe.compile(), robot)
    for a, b in _EXCLUDES[key]:
        spec.add_exclude(bodyname1=a, bodyname2=b)
    return _EXCLUDES[key]


# -- building a robot from its file ------------------------------------------------------------

_MESH_FILE = re.compile(r'(<mesh\b[^>]*?\bfilename=")([^"]+)(")')


def _resolve_mesh(uri: str, model: Path, where: str) -> str:
    """An absolute path for a URDF mesh reference: ``package://NAME/rest`` is looked up as
    ``NAME/rest`` in the model file's ancestor folders (where a ROS-style share folder keeps its
    packages), a relative path against the model file's folder."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for folder in model.parents:
            cand = folder / rest
            if cand.is_file():
                return str(cand)
        raise RobotModelError(f"{where}: mesh '{uri}' of {model} is in no folder above the model file")
    p = Path(uri.removeprefix("file://"))
    if not p.is_absolute():
        p = model.parent / p
    if not p.is_file():
        raise RobotModelError(f"{where}: mesh '{uri}' of {model} does not exist (looked at {p})")
    return str(p)


def _model_spec(rf: RobotFile) -> tuple[mujoco.MjSpec, str]:
    """The robot's model as an MjSpec, and the URDF text ('' for MJCF)."""
    where = f"{rf.source}: model"
    path = rf.model.resolve(where)
    text = ""
    try:
        if path.suffix.lower() == ".urdf":
            text = path.read_text(encoding="utf-8")
            where_path = f"{where}.path"
            text = _MESH_FILE.sub(lambda mt: mt[1] + _resolve_mesh(mt[2], path, where_path) + mt[3], text)
            spec = mujoco.MjSpec.from_string(text)
        elif path.suffix.lower() == ".xml":
            spec = mujoco.MjSpec.from_file(str(path))
        else:
            raise RobotModelError(f"{where}.path: {path} is neither a URDF (.urdf) nor an MJCF (.xml) file")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotModelError(f"{where}.path: {path} does not load: {first}") from None
    spec.compiler.balanceinertia = True
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    return spec, text


def _urdf_velocity_map(text: str) -> dict[str, float]:
    found = {}
    if text:
        for j in ET.fromstring(text).iter("joint"):
            lim = j.find("limit")
            if lim is not None and lim.get("velocity") is not None:
                found[str(j.get("name"))] = float(lim.get("velocity"))  # type: ignore[arg-type]
    return found


def _velocities(rf: RobotFile, text: str) -> tuple[float, ...]:
    """Per arm joint: the smaller of the robot file's cap and the model's own limit."""
    model = _urdf_velocity_map(text)
    out = []
    for i, j in enumerate(rf.arm.joints):
        caps = [model[j]] if j in model else []
        if rf.arm.velocity:
            caps.append(rf.arm.velocity[i])
        if not caps:
            raise RobotModelError(
                f"{rf.source}: arm.velocity: the model gives no velocity limit for {j}; "
                "give one per arm joint"
            )
        out.append(min(caps))
    return tuple(out)


def _names(items) -> list[str]:
    return [x.name for x in items if x.name]


def _need_body(spec: mujoco.MjSpec, name: str, where: str) -> mujoco.MjsBody:
    body = spec.body(name) if name else None
    if body is None:
        shown = ", ".join(_names(spec.bodies)[:40])
        raise RobotModelError(f"{where}: '{name}' is not a body of the model; bodies: {shown}")
    return body


def _need_joint(spec: mujoco.MjSpec, name: str, where: str) -> mujoco.MjsJoint:
    joint = spec.joint(name) if name else None
    if joint is None:
        shown = ", ".join(_names(spec.joints)[:40])
        raise RobotModelError(f"{where}: '{name}' is not a joint of the model; joints: {shown or '(none)'}")
    return joint


def _adapt_model_hand(spec: mujoco.MjSpec, hand: ModelHand, where: str) -> None:
    """Give the model's own gripper the built-in hand's interface: the ``tcp`` site, the pads."""
    body = _need_body(spec, hand.body, f"{where}.body")
    for i, name in enumerate(hand.fingers):
        j = _need_joint(spec, name, f"{where}.fingers[{i}]")
        if j.type != mujoco.mjtJoint.mjJNT_SLIDE:
            raise RobotModelError(f"{where}.fingers[{i}]: '{name}' is not a slide (prismatic) joint")
        if float(j.range[1]) < hand.travel - 1e-9:
            raise RobotModelError(
                f"{where}.open_width: {hand.open_width:g} m needs {hand.travel:g} m of travel per finger; "
                f"'{name}' has {float(j.range[1]):g}"
            )
        j.damping = [5.0, 0.0, 0.0]
        j.armature = max(float(j.armature), 0.01)
    body.add_site(
        name="tcp",
        pos=list(hand.tcp_pos),
        quat=list(hand.tcp_quat),
        size=[0.005, 0.005, 0.005],
        rgba=[1, 0, 0, 0.5],
    )
    for i, ((bname, idx), label) in enumerate(zip(hand.pads, ("pad_left", "pad_right"))):
        b = _need_body(spec, bname, f"{where}.pads[{i}].body")
        geoms = list(b.geoms)
        if idx >= len(geoms):
            raise RobotModelError(
                f"{where}.pads[{i}].geom: body '{bname}' has {len(geoms)} geoms; use 0..{len(geoms) - 1}"
            )
        g = geoms[idx]
        g.name = label
        g.friction = [1.5, 0.02, 0.002]
        g.condim = 4
        g.solref = [0.005, 1]
        g.solimp = [0.95, 0.99, 0.001, 0.5, 2]


def robot_spec(key: str | RobotFile) -> RobotSpec:
    """The :class:`RobotSpec` of a robot (a registered name, a robot file's path or a loaded
    file) without building its model: arm joints, gains, limits from the file alone."""
    rf = key if isinstance(key, RobotFile) else find_robot(key)
    travel = rf.hand.travel if isinstance(rf.hand, ModelHand) else HAND.finger_travel
    fingers = rf.hand.fingers if isinstance(rf.hand, ModelHand) else ("finger_left", "finger_right")
    return RobotSpec(
        name=rf.name,
        arm_joints=rf.arm.joints,
        home=rf.arm.home,
        kp=rf.arm.kp,
        kv=rf.arm.kv,
        base_body=rf.arm.base_body,
        vel_limits=rf.arm.velocity,
        acc_limits=rf.arm.acceleration,
        hand_body=rf.hand.body if isinstance(rf.hand, ModelHand) else "hand",
        finger_joints=fingers,
        moving_root=rf.arm.moving_root,
        key=key if isinstance(key, str) else rf.source,
        finger_travel=travel,
        base_quat=rf.arm.base_quat,
        opening_steps=rf.hand.opening_steps if isinstance(rf.hand, ModelHand) else 0,
    )


def build_robot(key: str | RobotFile) -> tuple[mujoco.MjSpec, RobotSpec]:
    """A fresh MjSpec holding the robot with its hand and actuators, and its description.

    ``key``: a registered robot's name, the path of a robot file, or a loaded :class:`RobotFile`."""
    rf = key if isinstance(key, RobotFile) else find_robot(key)
    src = rf.source
    spec, text = _model_spec(rf)
    for i, name in enumerate(rf.model.remove_bodies):
        spec.delete(_need_body(spec, name, f"{src}: model.remove_bodies[{i}]"))
    for name, (dx, dy, dz) in rf.model.move_bodies:
        b = _need_body(spec, name, f"{src}: model.move_bodies.{name}")
        b.pos = [float(b.pos[0]) + dx, float(b.pos[1]) + dy, float(b.pos[2]) + dz]
    for i, name in enumerate(rf.arm.joints):
        j = _need_joint(spec, name, f"{src}: arm.joints[{i}]")
        if j.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise RobotModelError(f"{src}: arm.joints[{i}]: '{name}' is not a hinge or slide joint")
    for name, _ in rf.model.fixed_joints:
        _need_joint(spec, name, f"{src}: model.fixed_joints.{name}")
    _need_body(spec, rf.arm.base_body, f"{src}: arm.base_body")
    moving_root = rf.arm.moving_root or spec.joint(rf.arm.joints[0]).parent.name
    _need_body(spec, moving_root, f"{src}: arm.moving_root")
    hand_joints = set(rf.hand.fingers) if isinstance(rf.hand, ModelHand) else set()
    if isinstance(rf.hand, ModelHand):
        for i, name in enumerate(rf.hand.fingers):
            _need_joint(spec, name, f"{src}: hand.fingers[{i}]")
    _freeze(spec, dict(rf.model.fixed_joints), set(rf.arm.joints) | hand_joints)
    for name, lo, hi in rf.arm.joint_limits:
        j = spec.joint(name)
        j.range = [lo, hi]
        j.limited = True
    base = replace(
        robot_spec(rf),
        key=key if isinstance(key, str) else src,
        moving_root=moving_root,
        vel_limits=_velocities(rf, text),
    )
    if isinstance(rf.hand, BuiltinHand):
        parent = _need_body(spec, rf.hand.attach_body, f"{src}: hand.attach_body")
        _add_hand(parent, pos=list(rf.hand.pos), quat=list(rf.hand.quat))
    else:
        _adapt_model_hand(spec, rf.hand, f"{src}: hand")
    _robot_collisions(spec, moving_root)
    if isinstance(rf.hand, BuiltinHand):
        _finish_hand(spec)
    else:
        adapted = HandSpec(finger_travel=rf.hand.travel, grip_force=rf.hand.grip_force, kp=rf.hand.kp)
        _finish_hand(spec, adapted, rf.hand.fingers)
    _add_arm_actuators(spec, base)
    return spec, base


def place_base(spec: mujoco.MjSpec, robot: RobotSpec, pos: Iterable[float]) -> None:
    """Put the robot's base body at ``pos`` (the scene's ``robot_base``) with the file's orientation."""
    base = spec.body(robot.base_body)
    base.pos = list(pos)
    if robot.base_quat != (1.0, 0.0, 0.0, 0.0):
        base.quat = list(robot.base_quat)
