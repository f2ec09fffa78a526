"""One refinement of a pick or a place: goal sampling, IK, collision checks, RRT-Connect, timing,
execution in the simulator and the execution checks (the paper's Sec. IV-B.1 and IV-B.2).

A :class:`Refiner` owns, for one world, the collision checker and the IK solver; it is built once
per process. :meth:`Refiner.pick` and :meth:`Refiner.place` start from the world's current state
and leave the world in the state the primitive ends in; each returns a :class:`Refinement`, whose
``violation`` says why it failed (or None), with the time spent in each stage.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from kinotamp.config import MotionConfig
from kinotamp.geometry import Pose
from kinotamp.model.refinement import STAGES, Refinement, Segment
from kinotamp.model.violations import Violation, ViolationKind
from kinotamp.motion.collision import Carry, CollisionChecker, Contact
from kinotamp.motion.execute import Watch, check_pick, check_place, run
from kinotamp.motion.grasps import Grasp, HandFit, pre_opening, sample_grasp
from kinotamp.motion.ik import IKSolver
from kinotamp.motion.placements import (
    Placement,
    PlaceTarget,
    hand_heading,
    hand_pose_kind,
    heading,
    packing_order,
    sample_placement,
)
from kinotamp.motion.rrt import RRTQuery, plan_path
from kinotamp.motion.timing import hold, time_parameterise
from kinotamp.stopwatch import Stopwatch
from kinotamp.world.mujoco_world import World

__all__ = ["MotionConfig", "Primitive", "PrimitiveKind", "Refinement", "Refiner", "STAGES"]

PICK_CLEARANCE = 0.01  # m the transit to a grasp keeps from the object to be grasped


class PrimitiveKind(str, Enum):
    """The kinds of motion primitive an action refines to."""

    PICK = "pick"
    PLACE = "place"
    NONE = "none"  # a symbolic-only action (clean, cook): the world does not change


@dataclass(frozen=True, slots=True)
class Primitive:
    """What a domain's binding makes of one ground action."""

    kind: PrimitiveKind
    obj: str = ""
    support: str | None = None  # pick: the geom the object stands on
    target: PlaceTarget | None = None  # place: where it goes
    approaches: tuple[str, ...] = ("top",)

    def __post_init__(self) -> None:
        if self.kind is PrimitiveKind.PLACE and self.target is None:
            raise ValueError("a place primitive needs a target")


def _path_length(path: np.ndarray) -> float:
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


class Refiner:
    """Refines picks and places in one world; reuses its checker and IK solver across calls."""

    def __init__(self, world: World, config: MotionConfig = MotionConfig()) -> None:
        self.world = world
        self.config = config
        self.checker = CollisionChecker(world)
        self.ik = IKSolver(world)
        self.vel = np.array(world.robot.vel_limits)
        self.acc = np.array(world.robot.acc_limits)
        self.travel = world.robot.finger_travel

    # -- shared pieces ------------------------------------------------------------------------

    def _timed(self, path, slow: bool = False):
        c = self.config
        return time_parameterise(path, self.vel, self.acc, c.control_dt, c.slow if slow else c.speed)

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
    ):
        """IK and collision checks of (pose, pre-pose, payload) samples, in order; yields the
        (q_goal, q_pre, payload) that pass, and adds why the others failed to ``failures``.
        ``after(q_goal, q_pre, payload)`` checks what follows the goal (the lift, the back-off) and
        returns the offending contact or None."""
        for pose, pre, payload in samples:
            clock.lap("sampling")
            r_pre = self.ik.solve(pre, seed_q, rng, self.config.ik_restarts)
            r_goal = self.ik.solve(pose, r_pre.q, rng, 1) if r_pre.converged else None
            clock.lap("ik")
            if r_goal is None or not r_goal.converged:
                which = "pre-pose" if r_goal is None else "pose"
                err = r_pre.pos_error if r_goal is None else r_goal.pos_error
                failures.add(
                    Violation(
                        ViolationKind.NO_IK,
                        f"no IK solution for the {which} at "
                        f"{np.round((pre if r_goal is None else pose).pos, 3).tolist()} "
                        f"(closest {err * 100:.1f} cm away)",
                        (ref.obj,),
                    )
                )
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

    def refine(self, primitive: Primitive, rng: np.random.Generator) -> Refinement:
        """Refine and execute one primitive from the world's current state."""
        if primitive.kind is PrimitiveKind.PICK:
            return self.pick(primitive.obj, rng, primitive.support, primitive.approaches)
        if primitive.kind is PrimitiveKind.PLACE and primitive.target is not None:  # __post_init__ ensures it
            return self.place(primitive.obj, primitive.target, rng)
        return Refinement("none", primitive.obj)

    # -- pick -----------------------------------------------------------------------------------

    def pick(
        self,
        obj: str,
        rng: np.random.Generator,
        support: str | None = None,
        approaches: tuple[str, ...] = ("top",),
    ) -> Refinement:
        """Grasp ``obj`` (standing on the geom ``support``) and lift it by the retreat distance."""
        w = self.world
        ref = Refinement("pick", obj)
        clock = Stopwatch(ref.times)
        self.checker.sync()
        pos, quat = w.object_pose(obj)
        samples = self._grasp_samples(obj, Pose.from_pos_quat(pos, quat), rng, approaches)
        if support:  # a container or a shelf names the part the object stands on
            support = self.world.support_geom(support, obj)
        allow = ((obj, support),) if support else ()

        def lift(q_grasp: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._lift_contact(obj, allow, rng, q_grasp, q_pre, payload)

        start = w.arm_q
        failures = GoalFailures()
        got = self._plan(
            start,
            self._goal_configs(samples, start, rng, ref, clock, failures, after=lift),
            failures,
            ref,
            clock,
            int(rng.integers(1 << 30)),
            _pick_hand,
            keep_clear=obj,
        )
        if isinstance(got, Violation):
            ref.violation = got
            return ref
        self._execute_pick(ref, clock, support, *got)
        return ref

    def _grasp_samples(
        self, obj: str, obj_pose: Pose, rng: np.random.Generator, approaches: tuple[str, ...]
    ) -> Iterator[tuple[Pose, Pose, dict]]:
        """Sampled grasps of ``obj``: (grasp pose, pre-grasp pose, payload with the grasp and the
        pre-grasp opening), up to ``goal_samples`` tries."""
        c, w = self.config, self.world
        size = w.object_size(obj)
        shape = w.object_shape(obj)
        max_width = 2 * (self.travel - 0.005)
        hand = self._hand_fit()
        for _ in range(c.goal_samples):
            approach = str(rng.choice(approaches))
            g = sample_grasp(
                obj, obj_pose, size, rng, max_width, approach, retreat=c.retreat, shape=shape, hand=hand
            )
            if g is not None:
                yield g.tcp, g.pregrasp, {"grasp": g, "opening": pre_opening(g.width, self.travel)}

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

    def _lift_contact(
        self,
        obj: str,
        allow: tuple[tuple[str, str], ...],
        rng: np.random.Generator,
        q_grasp: np.ndarray,
        q_pre: np.ndarray,
        payload: dict,
    ) -> Contact | None:
        """The first contact of the lift from ``q_grasp`` carrying ``obj`` (off its support: that
        contact is expected); the lift's end goes into ``payload["q_lift"]``."""
        c = self.config
        g = payload["grasp"]
        q_up = q_pre
        if g.approach == "side":  # a side grasp lifts straight up, not back along the approach
            up = self.ik.solve(g.tcp.translated([0.0, 0.0, c.retreat]), q_grasp, rng, 1)
            if not up.converged:
                return Contact(obj, "the lift (no IK solution above the grasp)", 0.0)
            q_up = up.q
        payload["q_lift"] = q_up
        self.checker.set_query(Carry(obj, g.obj_T_tcp.inverse(), g.width / 2), allow=allow)
        return self.checker.segment_contact(q_grasp, q_up)

    def _execute_pick(
        self,
        ref: Refinement,
        clock: Stopwatch,
        support: str | None,
        path: np.ndarray,
        q_grasp: np.ndarray,
        q_pre: np.ndarray,
        payload: dict,
    ) -> None:
        """Time the transit, approach, grasp, lift and settle, run them in the simulator and record
        the outcome in ``ref``."""
        c, obj = self.config, ref.obj
        grasp: Grasp = payload["grasp"]
        _, opening = _pick_hand(payload)
        ref.params.update(
            grasp=grasp.to_dict(), q_pregrasp=q_pre.round(6).tolist(), q_grasp=q_grasp.round(6).tolist()
        )
        dt = c.control_dt
        q_lift = payload["q_lift"]
        ref.segments = [
            Segment("transit", self._timed(path), opening),
            Segment("approach", self._timed(np.stack([q_pre, q_grasp]), slow=True), opening),
            Segment("grasp", hold(q_grasp, c.close_time, dt), 0.0),
            Segment("lift", self._timed(np.stack([q_grasp, q_lift]), slow=True), 0.0, obj),
            Segment("settle", hold(q_lift, c.settle_time, dt), 0.0, obj),
        ]
        ref.segments = [s.as_written() for s in ref.segments]  # what solution.json will hold
        ref.motion_cost = _path_length(path) + 2 * _path_length(np.stack([q_pre, q_grasp]))
        clock.lap("timing")
        log = run(self.world, ref.segments, Watch(obj, pick_support=support))
        ref.sim_seconds = log.sim_seconds
        ref.violation = check_pick(self.world, log, obj)
        clock.lap("simulation")

    # -- place ----------------------------------------------------------------------------------

    def carried(self, obj: str) -> Carry:
        """How ``obj`` sits in the hand now (as measured in the simulator)."""
        p, r = self.world.tcp_pose()
        pos, quat = self.world.object_pose(obj)
        tcp_T_obj = Pose(p, r).inverse() @ Pose.from_pos_quat(pos, quat)
        return Carry(obj, tcp_T_obj, self.world.finger_opening)

    def place(
        self, obj: str, target: PlaceTarget, rng: np.random.Generator, jitter: float = 0.004
    ) -> Refinement:
        """Put the carried ``obj`` down on ``target``, open the hand and back off."""
        w = self.world
        ref = Refinement("place", obj)
        clock = Stopwatch(ref.times)
        self.checker.sync()
        carry = self.carried(obj)
        _, hand_rot = w.tcp_pose()
        opening = pre_opening(2 * carry.opening, self.travel)
        blocked: Counter = Counter()
        samples = self._placement_samples(obj, carry, hand_rot, target, rng, jitter, ref, blocked)

        def back_off(q_place: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._back_off_contact(obj, opening, q_place, q_pre, payload)

        start = w.arm_q
        failures = GoalFailures()
        got = self._plan(
            start,
            self._goal_configs(
                samples,
                start,
                rng,
                ref,
                clock,
                failures,
                carry=carry,
                allow=((obj, target.support_geom),),
                after=back_off,
            ),
            failures,
            ref,
            clock,
            int(rng.integers(1 << 30)),
            lambda payload: (carry, None),
        )
        if isinstance(got, Violation):
            ref.violation = _blocked_spot(got, obj, target, blocked)
            return ref
        path, q_place, q_pre, payload = got
        pl: Placement = payload["placement"]
        ref.params.update(
            placement=pl.to_dict(), q_preplace=q_pre.round(6).tolist(), q_place=q_place.round(6).tolist()
        )
        self._execute_place(ref, clock, target, path, q_place, q_pre, opening)
        return ref

    def _placement_samples(
        self,
        obj: str,
        carry: Carry,
        hand_rot: np.ndarray,
        target: PlaceTarget,
        rng: np.random.Generator,
        jitter: float,
        ref: Refinement,
        blocked: Counter,
    ) -> Iterator[tuple[Pose, Pose, dict]]:
        """Sampled free spots for ``obj`` on ``target`` in packing order: (place pose, pre-place pose,
        payload with the placement); the objects in the way of the others are counted in
        ``blocked`` (and ``ref.params["blocked"]``)."""
        c, w = self.config, self.world
        size = w.object_size(obj)
        held = hand_pose_kind(hand_rot)
        hand_yaw = heading(hand_rot) if held == "top" else hand_heading(hand_rot)
        free = []
        for _ in range(c.spot_samples):
            pl = sample_placement(
                obj, size, carry.tcp_T_obj, hand_yaw, target, rng, retreat=c.retreat, jitter=jitter, hand=held
            )
            if pl is None:
                continue
            hit = self.checker.object_contact(
                obj, pl.obj_pose, target.clearance, allow=(target.support_geom,)
            )
            if hit is not None:
                blocked[hit.b] += 1
                continue
            free.append(pl)
            if len(free) >= 2 * c.goal_samples:
                break
        if blocked:
            ref.params["blocked"] = dict(blocked)
        others = [w.object_pose(n)[0] for n in w.object_names if n != obj]
        for pl in packing_order(free, others)[: c.goal_samples]:
            yield pl.tcp, pl.preplace, {"placement": pl}

    def _back_off_contact(
        self, obj: str, opening: float, q_place: np.ndarray, q_pre: np.ndarray, payload: dict
    ) -> Contact | None:
        """The first contact of the open hand backing off from ``q_place`` once ``obj`` stands at
        its placement."""
        w = self.world
        pl = payload["placement"]
        qpos = self.checker.data.qpos.copy()
        a = w.object_qpos[obj]
        qpos[a : a + 3], qpos[a + 3 : a + 7] = pl.obj_pose.pos, pl.obj_pose.quat
        self.checker.sync(qpos)
        self.checker.set_query(None, opening)
        hit = self.checker.segment_contact(q_place, q_pre)
        self.checker.sync()
        return hit

    def _execute_place(
        self,
        ref: Refinement,
        clock: Stopwatch,
        target: PlaceTarget,
        path: np.ndarray,
        q_place: np.ndarray,
        q_pre: np.ndarray,
        opening: float,
    ) -> None:
        """Time the transfer, descent, release, retreat and settle, run them in the simulator and
        record the outcome in ``ref``."""
        c, obj = self.config, ref.obj
        dt = c.control_dt
        ref.segments = [
            Segment("transfer", self._timed(path), 0.0, obj),
            Segment("descend", self._timed(np.stack([q_pre, q_place]), slow=True), 0.0, obj),
            Segment("release", hold(q_place, c.close_time, dt), opening),
            Segment("retreat", self._timed(np.stack([q_place, q_pre]), slow=True), opening),
            Segment("settle", hold(q_pre, c.settle_time, dt), opening),
        ]
        ref.segments = [s.as_written() for s in ref.segments]  # what solution.json will hold
        ref.motion_cost = _path_length(path) + 2 * _path_length(np.stack([q_pre, q_place]))
        clock.lap("timing")
        log = run(self.world, ref.segments, Watch(obj, place_support=target.support_geom))
        ref.sim_seconds = log.sim_seconds
        ref.violation = check_place(self.world, log, obj, target.name)
        clock.lap("simulation")


def _pick_hand(payload: dict) -> tuple[None, float]:
    """The hand of a pick's transit and approach: open to the pre-grasp width, carrying nothing."""
    return None, payload["opening"]


def _blocked_spot(got: Violation, obj: str, target: PlaceTarget, blocked: Counter) -> Violation:
    """A place's failure, naming the objects that blocked every sampled spot where that is why."""
    if got.kind is ViolationKind.NO_GOAL_SAMPLE and blocked:
        names = ", ".join(f"{n} (x{k})" for n, k in blocked.most_common())
        return Violation(
            ViolationKind.NO_GOAL_SAMPLE,
            f"no free spot for {obj} on {target.name}: blocked by {names}",
            (obj, target.name, *blocked),
        )
    return got
