"""The machinery a pick and a place share (:class:`RefinerBase`): goal samples through IK and
collision checks, RRT-Connect to the first goal configuration it can reach, timing; why goal
samples were refused (:class:`GoalFailures`)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import mujoco
import numpy as np

from kinotamp.config import MotionConfig
from kinotamp.geometry import Pose
from kinotamp.model.refinement import Refinement
from kinotamp.model.violations import Violation, ViolationKind
from kinotamp.motion.carry import CarryLimits, carry_limits
from kinotamp.motion.collision import CollisionChecker
from kinotamp.motion.grasps import HandFit, pre_opening
from kinotamp.motion.ik import IKSolver
from kinotamp.motion.rrt import RRTQuery, plan_path
from kinotamp.motion.timing import Caps, time_parameterise
from kinotamp.stopwatch import Stopwatch
from kinotamp.world.mujoco_world import World

__all__ = ["PICK_CLEARANCE", "MAX_JOINT_STEP", "TWIN_GAIN", "GoalFailures", "RefinerBase", "path_length"]

PICK_CLEARANCE = 0.01  # m the transit to a grasp keeps from the object to be grasped
# rad any joint may turn between two IK waypoints of a straight tool motion (a pull, a push); more:
# the solver jumped to another branch of the arm's solutions
MAX_JOINT_STEP = 0.25
# the twin of a sample (a grasp or a placement turned half a turn) is taken instead when the arm
# reaches it in under this share of the time: only to spare the long way round, since always taking
# the sooner one narrowed the samples (an egg of the paper's Kitchen then slipped on every retry)
TWIN_GAIN = 0.5


def path_length(path: np.ndarray) -> float:
    """The length of a joint-space path: the sum of its steps' absolute joint changes."""
    return float(np.abs(np.diff(path, axis=0)).sum()) if len(path) > 1 else 0.0


@dataclass(slots=True)
class GoalFailures:
    """Why goal samples of one refinement were refused: counts by kind and the first of each."""

    counts: Counter[ViolationKind] = field(default_factory=Counter)
    examples: dict[ViolationKind, Violation] = field(default_factory=dict)

    def add(self, v: Violation) -> None:
        """Count one refused sample."""
        self.counts[v.kind] += 1
        self.examples.setdefault(v.kind, v)

    def summary(self) -> Violation | None:
        """One violation for them all (a collision if any sample collided, else no IK), or None."""
        if not self.counts:
            return None
        kind = (
            ViolationKind.GOAL_IN_COLLISION
            if ViolationKind.GOAL_IN_COLLISION in self.counts
            else ViolationKind.NO_IK
        )
        v = self.examples[kind]
        n = sum(self.counts.values())
        counts = ", ".join(f"{k.label} x{c}" for k, c in self.counts.items())
        return Violation(kind, f"{v.detail} [{n} samples: {counts}]", v.objects)


class RefinerBase:
    """What a pick and a place share: the world's collision checker and IK solver, the IK and
    collision checks of goal samples, RRT-Connect to the first reachable goal, and timing."""

    def __init__(self, world: World, config: MotionConfig = MotionConfig()) -> None:
        self.world = world
        self.config = config
        self.checker = CollisionChecker(world)
        self.ik = IKSolver(world)
        self.vel = np.array(world.robot.vel_limits)
        self.acc = np.array(world.robot.acc_limits)
        self.travel = world.robot.finger_travel
        self._kinematics: mujoco.MjData | None = None  # scratch data for the carry limits' Jacobians

    def opening(self, width: float) -> float:
        """Each finger's opening before a grasp of (or after releasing) an object ``width`` wide:
        just clear of it, at the next opening up that the gripper holds (robot file:
        ``hand.opening_steps``; fully open for a gripper commanded only open or closed, one step)."""
        clear = pre_opening(width, self.travel)
        steps = self.world.robot.opening_steps
        if steps:
            step = self.travel / steps
            clear = min(self.travel, math.ceil(clear / step - 1e-9) * step)
        return clear

    def _hand_fit(self) -> HandFit:
        """The hand's measurements that decide how low it may grasp (from the world's model)."""
        ext = self.world.hand_extent()
        return HandFit(
            pad_reach=float(ext.pads[1][2]),
            pad_back=float(ext.pads[0][2]),
            pad_half_x=float(max(-ext.pads[0][0], ext.pads[1][0])),
            hand_half_x=float(max(-ext.hand[0][0], ext.hand[1][0])),
            palm_front=float(ext.palm[1][2]),
            palm_half_x=float(max(-ext.palm[0][0], ext.palm[1][0])),
        )

    def _timed(self, path, slow: bool = False, caps: Caps | None = None):
        c = self.config
        return time_parameterise(path, self.vel, self.acc, c.control_dt, c.slow if slow else c.speed, caps)

    def _carry_caps(self, obj: str, tcp_T_obj: Pose, ref: Refinement) -> Caps:
        """The timing bounds of a motion carrying ``obj`` at ``tcp_T_obj``; the limits go into
        ``ref.params["carry_limits"]``."""
        lim: CarryLimits = carry_limits(self.world, obj, tcp_T_obj, self.config.carry_safety)
        ref.params["carry_limits"] = lim.to_dict()
        if self._kinematics is None:
            self._kinematics = mujoco.MjData(self.world.model)
        return lim.caps(self.world, self._kinematics)

    def _goal_configs(
        self,
        samples,
        seed_q,
        rng,
        ref: Refinement,
        clock: Stopwatch,
        failures: GoalFailures,
        carry=None,
        allow=(),
        after=None,
        twin=None,
    ):
        """IK and collision checks of (pose, pre-pose, payload) samples, in order; yields the
        (q_goal, q_pre, payload) that pass, and adds why the others failed to ``failures``.
        ``after(q_goal, q_pre, payload)`` checks what follows the goal (the lift, the back-off) and
        returns the offending contact or None; ``twin(payload)``: an equivalent sample or None
        (:meth:`_pre_solution`)."""
        for sample in samples:
            clock.lap("sampling")
            pose, pre, payload, r_pre = self._pre_solution(sample, seed_q, rng, twin)
            r_goal = self.ik.solve(pose, r_pre.q, rng, 1) if r_pre.converged else None
            clock.lap("ik")
            if r_goal is None or not r_goal.converged:
                which = "pre-pose" if r_goal is None else "pose"
                err, at = (r_pre.pos_error, pre) if r_goal is None else (r_goal.pos_error, pose)
                why = f"no IK solution for the {which} at {np.round(at.pos, 3).tolist()} "
                why += f"(closest {err * 100:.1f} cm away)"
                failures.add(Violation(ViolationKind.NO_IK, why, (ref.obj,)))
                continue
            hit = self._goal_contact(r_goal.q, r_pre.q, payload, carry, allow, after)
            clock.lap("collision")
            for _ in range(self.config.ik_collision_restarts):
                if hit is None:
                    break
                # another arm posture for the same pose may be free (elbow up, shoulder turned)
                r_pre2 = self.ik.solve(pre, rng.uniform(self.ik.limits[:, 0], self.ik.limits[:, 1]), rng, 0)
                r_goal2 = self.ik.solve(pose, r_pre2.q, rng, 0) if r_pre2.converged else None
                clock.lap("ik")
                if r_goal2 is None or not r_goal2.converged:
                    continue
                hit2 = self._goal_contact(r_goal2.q, r_pre2.q, payload, carry, allow, after)
                clock.lap("collision")
                if hit2 is None:
                    r_goal, r_pre, hit = r_goal2, r_pre2, None
            if hit is not None:
                failures.add(
                    Violation(
                        ViolationKind.GOAL_IN_COLLISION,
                        f"at the {ref.primitive} pose for {ref.obj}: {hit}",
                        tuple(x for x in (ref.obj, hit.a, hit.b) if x),
                    )
                )
                continue
            yield r_goal.q, r_pre.q, payload
        ref.params.setdefault("goal_failures", {k.value: v for k, v in failures.counts.items()})

    def _pre_solution(self, sample, seed_q, rng, twin):
        """``sample`` (pose, pre-pose, payload) and the IK solution of its pre-pose from ``seed_q``,
        or its twin's where that is reached in under :data:`TWIN_GAIN` of the time (the slowest
        joint's at the arm's speed limits): a top grasp and the same grasp turned half a turn hold
        alike, but one may turn the wrist the long way round, against its limit."""
        r_pre = self.ik.solve(sample[1], seed_q, rng, self.config.ik_restarts)
        alt = None if twin is None else twin(sample[2])
        if alt is None:
            return (*sample, r_pre)
        r_alt = self.ik.solve(alt[1], seed_q, rng, self.config.ik_restarts)
        if not r_alt.converged:
            return (*sample, r_pre)
        if r_pre.converged:
            seed = np.asarray(seed_q, float)
            took = np.max(np.abs(r_pre.q - seed) / self.vel)
            if np.max(np.abs(r_alt.q - seed) / self.vel) >= TWIN_GAIN * took:
                return (*sample, r_pre)
        return (*alt, r_alt)

    def _goal_contact(self, q_goal, q_pre, payload, carry, allow, after):
        self.checker.set_query(carry, None if carry else payload.get("opening"), allow)
        hit = self.checker.contact(q_goal) or self.checker.contact(q_pre)
        if hit is None:
            hit = self.checker.segment_contact(q_pre, q_goal)
        if hit is None and after is not None:
            hit = after(q_goal, q_pre, payload)
        return hit

    def _plan(
        self,
        start,
        goals,
        failures: GoalFailures,
        ref: Refinement,
        clock: Stopwatch,
        seed: int,
        hand,
        keep_clear: str | None = None,
    ):
        """RRT-Connect from ``start`` to the first goal configuration it can reach. ``hand(payload)``
        gives the (carried object, finger opening) of the goal's motion exactly as it will be
        executed: the same value the segment is then built with. The path keeps
        ``PICK_CLEARANCE`` from the object ``keep_clear`` (the one about to be grasped: the hand
        sweeping past it at speed must not brush it). Without a path: why, as a violation (the
        goal ``failures`` when no goal configuration was left to plan to)."""
        last = None
        for k, (q_goal, q_pre, payload) in enumerate(goals):
            if k >= self.config.rrt_goals:
                break
            carry, opening = hand(payload)
            self.checker.sync()
            self.checker.set_query(carry, opening, clear=(keep_clear, PICK_CLEARANCE) if keep_clear else None)
            res = plan_path(
                RRTQuery(start, q_pre, self.world.arm_limits, seed + k, max_checks=self.config.rrt_checks),
                self.checker,
            )
            clock.lap("motion_planning")
            if res.path is not None:
                return res.path, q_goal, q_pre, payload
            last = res
        if last is not None:
            return Violation(
                ViolationKind.NO_MOTION_PLAN,
                f"to the {ref.primitive} of {ref.obj}: {last.reason}",
                tuple(
                    x
                    for x in (ref.obj, *(() if last.contact is None else (last.contact.a, last.contact.b)))
                    if x
                ),
            )
        return failures.summary() or Violation(
            ViolationKind.NO_GOAL_SAMPLE,
            f"no {ref.primitive} pose for {ref.obj} could be sampled",
            (ref.obj,),
        )
