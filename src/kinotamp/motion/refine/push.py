"""A push refined (:class:`PushRefiner`): a non-prehensile push of an object along the surface it
stands on (the table) to a spot of its target, an area of that surface or a region marked on it. A
sample draws the spot (inside the target's rectangle, clear of its edges by the object's
footprint), pushes straight from the object's centre towards it, and puts the closed fingers low
behind the object's face, square to the push. The object's sweep to the spot is checked against
everything else it could meet; IK along the hand's straight push every ``PUSH_STEP``, each
waypoint checked with the object moved along ahead of the hand; the transit planned to the first
start whose push and lift are free; then transit, approach, push, retreat and settle executed in
the simulator, where only the pressing fingers move the object.

The monitors watch it like any action: the robot may touch the pushed object only during the push,
the pushed object may touch only what it slides on, and every other object stays within
``DISTURB_TOL`` (a push that knocks a neighbour fails). Whether it ended in its target is the
symbolic effect's check, as for a place."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from kinotamp.geometry import Pose, quat_to_mat
from kinotamp.model.refinement import Refinement, Segment
from kinotamp.model.violations import ExecutionCause, Violation, ViolationKind
from kinotamp.motion.collision import Contact
from kinotamp.motion.execute import ExecutionLog, Watch, run
from kinotamp.motion.placements import PlaceTarget
from kinotamp.motion.refine.base import MAX_JOINT_STEP, GoalFailures, RefinerBase, path_length
from kinotamp.motion.timing import hold
from kinotamp.stopwatch import Stopwatch
from kinotamp.world.abstraction import TILT_TOL
from kinotamp.world.mujoco_world import World

__all__ = ["PushRefiner", "PUSH_STEP", "check_push"]

PUSH_STEP = 0.02  # m of the hand's straight push between two IK waypoints
PUSH_GAP = 0.015  # m between the fingers and the object's face where the push starts
PUSH_LOW = 0.005  # m the fingertips stay above the surface the object slides on
PALM_CLEAR = 0.006  # m the palm's underside stays above the object's top (it overhangs the face)
BACK_OFF = 0.02  # m the hand draws back along the push before it lifts (off the object's face)


class PushRefiner(RefinerBase):
    """Refines pushes (:meth:`push`) in one world."""

    def push(
        self, obj: str, target: PlaceTarget, rng: np.random.Generator, support: str = "table"
    ) -> Refinement:
        """Push ``obj`` (standing on the geom ``support``) along the surface to a spot of ``target``."""
        w = self.world
        ref = Refinement("push", obj)
        clock = Stopwatch(ref.times)
        self.checker.sync()
        samples = self._push_samples(obj, target, rng)
        allow = (support,)  # it slides on its own surface; a raised slab in the way stops it

        def along(q_start: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._push_contact(obj, allow, rng, q_start, payload)

        start = w.arm_q
        failures = GoalFailures()
        got = self._plan(
            start,
            self._goal_configs(samples, start, rng, ref, clock, failures, after=along),
            failures,
            ref,
            clock,
            int(rng.integers(1 << 30)),
            lambda payload: (None, 0.0),
        )
        if isinstance(got, Violation):
            ref.violation = got
            return ref
        self._execute_push(ref, clock, support, target, *got)
        return ref

    def _push_samples(
        self, obj: str, target: PlaceTarget, rng: np.random.Generator
    ) -> Iterator[tuple[Pose, Pose, dict]]:
        """(the hand's start, above it, payload with the push's direction, length and spot)."""
        w, c = self.world, self.config
        pos, quat = w.object_pose(obj)
        rot = quat_to_mat(quat)
        half = w.object_size(obj) / 2
        fit = self._hand_fit()
        reach, pad_x = fit.pad_reach, fit.pad_half_x
        palm_low = -fit.palm_front  # how far above the tool frame the palm's underside is
        r = float(np.hypot(half[0], half[1]))  # the footprint's radius: any turn on the way fits
        hx, hy = target.half[0] - r, target.half[1] - r
        for _ in range(c.goal_samples):
            if hx < 0 or hy < 0:
                return
            spot = np.array(target.world(float(rng.uniform(-hx, hx)), float(rng.uniform(-hy, hy))))
            d = spot - pos[:2]
            dist = float(np.linalg.norm(d))
            if dist < 0.01:
                continue
            d = np.array([*(d / dist), 0.0])
            face = abs(d @ rot[:, 0]) * half[0] + abs(d @ rot[:, 1]) * half[1]  # centre to face along -d
            # the tool frame: fingertips PUSH_LOW above the bottom, the palm PALM_CLEAR over the top
            z = max(pos[2] - half[2] + PUSH_LOW + reach, pos[2] + half[2] + PALM_CLEAR - palm_low)
            tcp_pos = np.array([pos[0], pos[1], z]) - d * (face + pad_x + PUSH_GAP)
            ax, az = d, np.array([0.0, 0.0, -1.0])
            ay = np.cross(az, ax)
            tcp = Pose(tcp_pos, np.stack([ax, ay, az], axis=1))
            payload = {"dir": d, "dist": dist, "spot": spot, "tcp": tcp}
            yield tcp, tcp.translated([0.0, 0.0, c.retreat]), payload

    def _push_contact(
        self, obj: str, allow: tuple[str, ...], rng: np.random.Generator, q_start: np.ndarray, payload: dict
    ) -> Contact | None:
        """The first contact of the push from ``q_start`` (the object swept ahead of the hand, the
        hand along its straight line) and of the lift after it; the waypoints go into
        ``payload["push"]``, the lift's end into ``payload["q_lift"]``."""
        w, c, ck = self.world, self.config, self.checker
        d, dist = payload["dir"], payload["dist"] + PUSH_GAP
        tcp: Pose = payload["tcp"]
        pos, quat = w.object_pose(obj)
        rot = quat_to_mat(quat)
        for s in np.arange(0.0, payload["dist"] + 1e-9, 0.01):  # the object's sweep
            hit = ck.object_contact(obj, Pose(pos + d * s, rot), 0.003, allow)
            if hit is not None:
                return hit
        n = max(1, math.ceil(dist / PUSH_STEP))
        a = w.object_qpos[obj]
        qpos = ck.data.qpos.copy()
        ck.set_query(None, 0.0)
        path = [q_start]
        try:
            for k in range(1, n + 1):
                r = self.ik.solve(tcp.translated(d * dist * k / n), path[-1], rng, 0)
                if not r.converged or np.abs(r.q - path[-1]).max() > MAX_JOINT_STEP:
                    return Contact(
                        obj, f"the push (no IK solution {dist * k / n * 100:.0f} cm along it)", 0.0
                    )
                qpos[a : a + 3] = pos + d * dist * k / n  # ahead of the hand by the start's gap
                ck.sync(qpos)
                hit = ck.segment_contact(path[-1], r.q)
                if hit is not None:
                    return hit
                path.append(r.q)
            end = tcp.translated(d * (dist - BACK_OFF))  # off the face first, then up
            back = self.ik.solve(end, path[-1], rng, 0)
            up = (
                self.ik.solve(end.translated([0.0, 0.0, c.retreat]), back.q, rng, 0)
                if back.converged
                else None
            )
            if up is None or not up.converged:
                return Contact(obj, "the lift after the push (no IK solution)", 0.0)
            hit = ck.segment_contact(path[-1], back.q) or ck.segment_contact(back.q, up.q)
        finally:
            ck.sync()
        if hit is not None:
            return hit
        payload["push"], payload["q_back"], payload["q_lift"] = np.stack(path), back.q, up.q
        return None

    def _execute_push(
        self,
        ref: Refinement,
        clock: Stopwatch,
        support: str,
        target: PlaceTarget,
        path: np.ndarray,
        q_start: np.ndarray,
        q_pre: np.ndarray,
        payload: dict,
    ) -> None:
        """Time the transit, approach, push, retreat and settle, run them and record the outcome."""
        c = self.config
        dt = c.control_dt
        push: np.ndarray = payload["push"]
        ref.params.update(
            push={
                "direction": payload["dir"][:2].round(6).tolist(),
                "distance": round(payload["dist"], 6),
                "spot": payload["spot"].round(6).tolist(),
                "tcp": payload["tcp"].to_dict(),
            },
            q_prepush=q_pre.round(6).tolist(),
            q_push=q_start.round(6).tolist(),
        )
        ref.segments = [
            Segment("transit", self._timed(path), 0.0),
            Segment("approach", self._timed(np.stack([q_pre, q_start]), slow=True), 0.0),
            # the push ends drawn back off the face, still a push: the fingers may touch it until then
            Segment("push", self._timed(np.vstack([push, payload["q_back"][None]]), slow=True), 0.0),
            Segment("retreat", self._timed(np.stack([payload["q_back"], payload["q_lift"]]), slow=True), 0.0),
            Segment("settle", hold(payload["q_lift"], c.settle_time, dt), 0.0),
        ]
        ref.segments = [s.as_written() for s in ref.segments]
        ref.motion_cost = path_length(path) + path_length(push)
        clock.lap("timing")
        watch = Watch(ref.obj, pick_support=support, place_support=target.support_geom, push=True)
        log = run(self.world, ref.segments, watch)
        ref.sim_seconds = log.sim_seconds
        ref.margins = log.margins()
        ref.violation = check_push(self.world, log, ref.obj)
        clock.lap("simulation")


def check_push(world: World, log: ExecutionLog, obj: str) -> Violation | None:
    """The monitors' verdict, then the pushed object's: upright and out of the hand's touch."""
    if log.violation is not None:
        return log.violation
    if world.tilt(obj) > TILT_TOL:
        return Violation(
            ViolationKind.EXECUTION_VIOLATION,
            f"{obj} tipped over in the push ({math.degrees(world.tilt(obj)):.0f} degrees)",
            (obj,),
            ExecutionCause.RELEASE_FAILED,
            {"segment": "push"},
        )
    return None
