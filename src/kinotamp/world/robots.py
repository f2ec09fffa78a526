"""Robot models, loaded at run time from installed packages and made ready for MuJoCo.

- ``pr2``: the PR2 of ``example-robot-data``; only the seven left-arm joints move. The torso is
  fixed at a working height and the right arm is fixed in a tucked pose by folding those joint
  angles into the link frames. The PR2's own linkage gripper is replaced by the parallel-jaw
  hand below (its mimic-joint linkage does not grasp reliably in MuJoCo).
- ``iiwa``: the KUKA LBR iiwa 14 of ``pybullet``'s data, with the same parallel-jaw hand.

The hand: a palm and two box fingers on slide joints, kept symmetric by a joint equality and
driven together through a fixed tendon by one position actuator with a bounded force, so an
object is held by friction only. Its tool frame is the site ``tcp`` between the finger pads; the
hand approaches along the site's +z axis and closes along its y axis.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np

from kinotamp.errors import RobotModelError

__all__ = [
    "RobotSpec", "HAND", "build_robot", "self_collision_excludes", "add_self_collision_excludes", "touching_pairs",
    "ROBOT_GROUP", "WORLD_GROUP", "OBJECT_GROUP",
]  # fmt: skip

# Collision bits: the world (table, fixtures), free objects and the robot.
WORLD_GROUP, OBJECT_GROUP, ROBOT_GROUP = 1, 2, 4


@dataclass(frozen=True, slots=True)
class HandSpec:
    finger_travel: float = 0.055  # each finger's opening from closed, m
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


def _dist_path(dist: str, rel: str) -> Path:
    try:
        d = metadata.distribution(dist)
    except metadata.PackageNotFoundError:
        raise RobotModelError(f"the package '{dist}' is not installed; run 'pip install -e .' in the project") from None
    p = Path(str(d.locate_file(rel)))
    if not p.exists():
        raise RobotModelError(f"'{dist}' is installed but has no {rel} (looked at {p})")
    return p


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
        name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz], pos=[0, 0, hz],
        rgba=[0.25, 0.25, 0.28, 1], mass=0.3,
    )  # fmt: skip
    tcp_z = 2 * hz + hand.finger_len / 2
    body.add_site(name="tcp", pos=[0, 0, tcp_z], size=[0.005, 0.005, 0.005], rgba=[1, 0, 0, 0.5])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        f = body.add_body(name=f"finger_{side}_link", pos=[0, 0, 2 * hz])
        f.gravcomp = 1
        f.add_joint(
            name=f"finger_{side}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0],
            range=[0, hand.finger_travel], damping=5.0, armature=0.01,
        )  # fmt: skip
        t = hand.finger_thick / 2
        f.add_geom(
            name=f"pad_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[hand.finger_width / 2, t, hand.finger_len / 2],
            pos=[0, sign * t, hand.finger_len / 2], rgba=[0.15, 0.15, 0.15, 1], mass=0.05,
            friction=[1.5, 0.02, 0.002], condim=4, solref=[0.005, 1], solimp=[0.95, 0.99, 0.001, 0.5, 2],
        )  # fmt: skip


def _finish_hand(spec: mujoco.MjSpec, hand: HandSpec = HAND) -> None:
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="finger_left", name2="finger_right")
    eq.data[:5] = [0, 1, 0, 0, 0]
    ten = spec.add_tendon(name="grip")
    ten.wrap_joint("finger_left", 0.5)
    ten.wrap_joint("finger_right", 0.5)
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
    that); the fixed parts (base, torso, a tucked arm) are welded to the world and so never collide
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


# (robot name) -> body pairs that touch by construction, measured once per process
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
    robot_bodies = {b for b in range(1, m.nbody) if _under_root(m, b, robot.base_body) and np.any(m.geom_bodyid == b)}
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
        pairs |= {p for p in touching_pairs(m, qpos, robot_bodies)
                  if m.body(p[0]).id in moving or m.body(p[1]).id in moving}  # fmt: skip
    return tuple(sorted(pairs))


def _under_root(m: mujoco.MjModel, b: int, root_name: str) -> bool:
    root = m.body(root_name).id
    return root in _chain(m, b)


def add_self_collision_excludes(spec: mujoco.MjSpec, robot: RobotSpec) -> tuple[tuple[str, str], ...]:
    """Add :func:`self_collision_excludes` to ``spec`` (measured on a robot-only copy, once per
    robot and process); returns the pairs."""
    if robot.name not in _EXCLUDES:
        probe, _ = build_robot(robot.name)
        _EXCLUDES[robot.name] = self_collision_excludes(probe.compile(), robot)
    for a, b in _EXCLUDES[robot.name]:
        spec.add_exclude(bodyname1=a, bodyname2=b)
    return _EXCLUDES[robot.name]


PR2_ARM = (
    "l_shoulder_pan_joint", "l_shoulder_lift_joint", "l_upper_arm_roll_joint", "l_elbow_flex_joint",
    "l_forearm_roll_joint", "l_wrist_flex_joint", "l_wrist_roll_joint",
)  # fmt: skip
# The PR2's usual tucked right arm, and the torso near its top (0.31 m) so a top-down grasp reaches
# from a 0.71 m table to the top of a six-block tower.
PR2_FIXED = {
    "torso_lift_joint": 0.30,
    "r_shoulder_pan_joint": -0.0236, "r_shoulder_lift_joint": 1.1073, "r_upper_arm_roll_joint": -1.5567,
    "r_elbow_flex_joint": -2.1244, "r_forearm_roll_joint": -1.4175, "r_wrist_flex_joint": -1.8417,
    "r_wrist_roll_joint": 0.2144, "head_tilt_joint": 0.6,
}  # fmt: skip
IIWA_ARM = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))


def _urdf_velocities(text: str, joints: tuple[str, ...]) -> tuple[float, ...]:
    """The ``<limit velocity=...>`` of each named joint of a URDF."""
    root = ET.fromstring(text)
    found = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("velocity") is not None:
            found[j.get("name")] = float(lim.get("velocity"))
    missing = [j for j in joints if j not in found]
    if missing:
        raise RobotModelError(f"the URDF gives no velocity limit for {', '.join(missing)}")
    return tuple(found[j] for j in joints)


# Acceleration limits are not part of a URDF. These are conservative values for smooth, grasp-safe
# motion (the PR2's arm is light; the iiwa's figures are well inside KUKA's own).
PR2_ACC = (3.0, 3.0, 4.0, 4.0, 6.0, 6.0, 6.0)
# pybullet's iiwa URDF gives a placeholder 10 rad/s for every joint: the LBR iiwa 14 R820 data
# sheet's axis speeds (85, 85, 100, 75, 130, 135, 135 deg/s) are used instead.
IIWA_VEL = tuple(round(math.radians(v), 4) for v in (85, 85, 100, 75, 130, 135, 135))
IIWA_ACC = (3.0, 3.0, 4.0, 4.0, 6.0, 6.0, 6.0)


def _pr2() -> tuple[mujoco.MjSpec, RobotSpec]:
    robots = _dist_path("example-robot-data", "cmeel.prefix/share/example-robot-data/robots")
    urdf = robots / "pr2_description" / "urdf" / "pr2.urdf"
    if not urdf.is_file():
        raise RobotModelError(f"example-robot-data has no PR2 URDF at {urdf}")
    text = urdf.read_text().replace("package://example-robot-data/robots/", str(robots) + "/")
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.balanceinertia = True
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    for name in ("l_gripper_l_finger_link", "l_gripper_r_finger_link", "l_gripper_l_parallel_link", "l_gripper_r_parallel_link"):
        spec.delete(spec.body(name))
    _freeze(spec, PR2_FIXED, set(PR2_ARM))
    for name in ("l_forearm_roll_joint", "l_wrist_roll_joint"):  # continuous in the URDF
        j = spec.joint(name)
        j.range = [-math.pi, math.pi]
        j.limited = True
    robot = RobotSpec(
        name="pr2",
        arm_joints=PR2_ARM,
        home=(1.5, -0.4, 0.0, -2.0, 0.0, -0.5, 0.0),  # folded up, clear of the tallest stacks
        kp=(800.0, 800.0, 400.0, 400.0, 150.0, 150.0, 80.0),
        kv=(80.0, 80.0, 40.0, 40.0, 15.0, 15.0, 8.0),
        base_body="base_footprint",
        moving_root="l_shoulder_pan_link",
        vel_limits=_urdf_velocities(text, PR2_ARM),
        acc_limits=PR2_ACC,
    )
    palm = spec.body("l_gripper_palm_link")
    _add_hand(palm, pos=[0.09, 0, 0], quat=[math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0])
    _robot_collisions(spec, robot.moving_root)
    return spec, robot


def _iiwa() -> tuple[mujoco.MjSpec, RobotSpec]:
    base = _dist_path("pybullet", "pybullet_data/kuka_iiwa")
    urdf = base / "model.urdf"
    text = urdf.read_text().replace('filename="meshes/', f'filename="{base}/meshes/')
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.balanceinertia = True
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    robot = RobotSpec(
        name="iiwa",
        arm_joints=IIWA_ARM,
        home=(0.0, 0.5, 0.0, -1.6, 0.0, 1.05, 0.0),
        kp=(1500.0, 1500.0, 800.0, 800.0, 300.0, 200.0, 100.0),
        kv=(150.0, 150.0, 80.0, 80.0, 30.0, 20.0, 10.0),
        base_body="lbr_iiwa_link_0",
        moving_root="lbr_iiwa_link_1",
        vel_limits=tuple(min(a, b) for a, b in zip(IIWA_VEL, _urdf_velocities(text, IIWA_ARM))),
        acc_limits=IIWA_ACC,
    )
    _add_hand(spec.body("lbr_iiwa_link_7"), pos=[0, 0, 0.045], quat=[1, 0, 0, 0])
    _robot_collisions(spec, robot.moving_root)
    return spec, robot


def build_robot(name: str) -> tuple[mujoco.MjSpec, RobotSpec]:
    """A fresh MjSpec holding the robot with its hand and actuators, and its description."""
    builders = {"pr2": _pr2, "iiwa": _iiwa}
    if name not in builders:
        raise RobotModelError(f"unknown robot '{name}'; valid: {', '.join(builders)}")
    spec, robot = builders[name]()
    _finish_hand(spec)
    _add_arm_actuators(spec, robot)
    return spec, robot
