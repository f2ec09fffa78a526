"""Running a planned primitive in the simulator, and checking that physics went along with it.

A primitive is a list of :class:`Segment` s: a timed joint trajectory with a gripper command.
:func:`run` follows them with the arm's position servos (the command leads the reference by the
servo lag, ``q + (kv/kp) qd``, so the arm tracks the timed trajectory closely) and records what
the checks need. The checks (:func:`check_pick`, :func:`check_place`) are the paper's execution
constraints:

- grasp: the object is between both pads after closing, and while carried it stays within
  ``slip_tol`` of where it sat in the hand;
- release: after the hand opens and backs off, the object moved at most ``move_tol`` and stands
  upright;
- no other object moved more than ``move_tol`` during the primitive (a knocked stack, a pushed
  distractor).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from kinotamp.geometry import Pose
from kinotamp.motion.feedback import Violation, ViolationKind
from kinotamp.motion.timing import Trajectory
from kinotamp.world.abstraction import TILT_TOL
from kinotamp.world.mujoco_world import World

__all__ = ["Segment", "ExecutionLog", "run", "check_pick", "check_place", "SLIP_TOL", "MOVE_TOL"]

SLIP_TOL = 0.01  # m, object relative to the hand while carried
MOVE_TOL = 0.01  # m, object after release, and every other object


@dataclass(frozen=True, slots=True)
class Segment:
    label: str  # "transit", "approach", "grasp", "lift", "transfer", "descend", "release", "retreat", "settle"
    trajectory: Trajectory
    gripper: float  # finger opening commanded during the segment, m
    carrying: str | None = None  # the object that should be in the hand throughout

    def to_dict(self) -> dict:
        return {
            "label": self.label, "gripper": round(self.gripper, 6), "carrying": self.carrying,
            "trajectory": self.trajectory.to_dict(),
        }  # fmt: skip


@dataclass(slots=True)
class ExecutionLog:
    start_poses: dict[str, np.ndarray]
    sim_seconds: float = 0.0
    max_slip: float = 0.0  # largest drift of a carried object in the hand, m
    slip_object: str | None = None
    end_of: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # label -> object poses
    held_after: dict[str, list[str]] = field(default_factory=dict)


def _rel(world: World, name: str) -> np.ndarray:
    p, r = world.tcp_pose()
    return r.T @ (world.object_pose(name)[0] - p)


def run(world: World, segments: list[Segment]) -> ExecutionLog:
    """Execute ``segments`` from the world's current state (the state is changed in place)."""
    m, d = world.model, world.data
    kp = np.array(world.robot.kp)
    kv = np.array(world.robot.kv)
    lead = kv / kp
    log = ExecutionLog(world.object_poses())
    t0 = d.time
    for seg in segments:
        traj = seg.trajectory
        steps = max(1, int(round(traj.dt / m.opt.timestep)))
        world.command_gripper(seg.gripper)
        ref = _rel(world, seg.carrying) if seg.carrying else None
        for i in range(len(traj.q)):
            world.command_arm(np.clip(traj.q[i] + lead * traj.qd[i], world.arm_limits[:, 0], world.arm_limits[:, 1]))
            mujoco.mj_step(m, d, nstep=steps)
            if ref is not None and i % 10 == 9:
                slip = float(np.linalg.norm(_rel(world, seg.carrying) - ref))
                if slip > log.max_slip:
                    log.max_slip, log.slip_object = slip, seg.carrying
        log.end_of[seg.label] = world.object_poses()
        log.held_after[seg.label] = world.held_objects()
    log.sim_seconds = float(d.time - t0)
    return log


def _moved(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a[:3] - b[:3]))


def _others_moved(world: World, log: ExecutionLog, obj: str, move_tol: float) -> Violation | None:
    now = world.object_poses()
    moved = sorted(
        ((n, _moved(now[n], log.start_poses[n])) for n in world.object_names if n != obj),
        key=lambda x: -x[1],
    )
    bad = [(n, dist) for n, dist in moved if dist > move_tol]
    if bad:
        names = ", ".join(f"{n} by {dist * 100:.1f} cm" for n, dist in bad)
        return Violation(ViolationKind.EXECUTION_VIOLATION, f"moving {obj} disturbed other objects: {names}",
                         (obj, *[n for n, _ in bad]))  # fmt: skip
    return None


def check_pick(world: World, log: ExecutionLog, obj: str, slip_tol: float = SLIP_TOL,
               move_tol: float = MOVE_TOL) -> Violation | None:  # fmt: skip
    """The grasp constraint after a pick (grasp, lift), and that nothing else moved."""
    if obj not in log.held_after.get("grasp", []):
        return Violation(ViolationKind.EXECUTION_VIOLATION,
                         f"grasp failed: the fingers closed but {obj} is not between both pads", (obj,))  # fmt: skip
    if obj not in world.held_objects():
        return Violation(ViolationKind.EXECUTION_VIOLATION, f"{obj} slipped out of the hand while lifting", (obj,))
    if log.max_slip > slip_tol:
        return Violation(ViolationKind.EXECUTION_VIOLATION,
                         f"{obj} slipped {log.max_slip * 100:.1f} cm in the hand while lifting (limit {slip_tol * 100:.0f} cm)",
                         (obj,))  # fmt: skip
    return _others_moved(world, log, obj, move_tol)


def check_place(world: World, log: ExecutionLog, obj: str, support: str, slip_tol: float = SLIP_TOL,
                move_tol: float = MOVE_TOL) -> Violation | None:  # fmt: skip
    """The grasp constraint while carrying, the release constraint, and that nothing else moved."""
    if log.max_slip > slip_tol:
        return Violation(ViolationKind.EXECUTION_VIOLATION,
                         f"{obj} slipped {log.max_slip * 100:.1f} cm in the hand while carried (limit {slip_tol * 100:.0f} cm)",
                         (obj,))  # fmt: skip
    if obj in world.held_objects():
        return Violation(ViolationKind.EXECUTION_VIOLATION, f"{obj} stayed in the hand after it opened", (obj,))
    at_release = log.end_of.get("descend")
    if at_release is not None:
        moved = _moved(world.object_poses()[obj], at_release[obj])
        if moved > move_tol:
            return Violation(ViolationKind.EXECUTION_VIOLATION,
                             f"{obj} moved {moved * 100:.1f} cm after release on {support} (limit {move_tol * 100:.0f} cm): "
                             f"the support did not hold it", (obj, support))  # fmt: skip
    if world.tilt(obj) > TILT_TOL:
        return Violation(ViolationKind.EXECUTION_VIOLATION,
                         f"{obj} tilted {np.degrees(world.tilt(obj)):.0f} degrees after release on {support}",
                         (obj, support))  # fmt: skip
    return _others_moved(world, log, obj, move_tol)


def hand_pose(world: World) -> Pose:
    p, r = world.tcp_pose()
    return Pose(p, r)
