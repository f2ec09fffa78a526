"""A pick refined (:class:`PickRefiner`): sampled grasps, each with its lift checked, the transit
planned to the first reachable one, then transit, approach, grasp, lift and settle executed in the
simulator."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinotamp.geometry import Pose
from kinotamp.model.refinement import Refinement, Segment
from kinotamp.model.violations import Violation
from kinotamp.motion.collision import CARRY_MARGIN, Carry, Contact
from kinotamp.motion.execute import Watch, check_pick, run
from kinotamp.motion.grasps import Grasp, half_turn, sample_grasp
from kinotamp.motion.placements import heading
from kinotamp.motion.refine.base import GoalFailures, RefinerBase, path_length
from kinotamp.motion.timing import hold
from kinotamp.stopwatch import Stopwatch

__all__ = ["PickRefiner"]

LIFT_SPARE = 0.0005  # m: a lift keeps this less than the object's clearance at the start, at most
# m a lift is moved sideways, away from what the object stands under, when lifting it straight back
# along the approach would strike that (a bowl in an open drawer whose back is under the cabinet's
# top): the lift ends this far out, tried in turn
LIFT_AWAY = (0.04, 0.08)


class PickRefiner(RefinerBase):
    """Refines picks (:meth:`pick`) in one world."""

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
        # the lift leaves its support and whatever else the object stands on (a burner under a
        # bowl on a stove), and keeps the object as far from its neighbours as it stands now, up
        # to CARRY_MARGIN (a bowl standing 2 mm from a plate is lifted from there), never nearer
        here = Pose.from_pos_quat(pos, quat)
        under = w.resting_under(obj)
        below = tuple(dict.fromkeys([*([support] if support else []), *under]))
        allow = tuple((obj, s) for s in below)
        now = self.checker.object_clearance(obj, here, CARRY_MARGIN, below)
        margin = max(0.0, min(CARRY_MARGIN, now - LIFT_SPARE))

        def lift(q_grasp: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._lift_contact(obj, allow, rng, q_grasp, q_pre, payload, margin)

        start = w.arm_q
        failures = GoalFailures()
        got = self._plan(
            start,
            self._goal_configs(samples, start, rng, ref, clock, failures, after=lift, twin=_turned_grasp),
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
        self._execute_pick(ref, clock, support, under, *got)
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
        parts = w.object_parts(obj)
        toward = None
        if parts:  # a part grasp turns the hand little from where it points now
            toward = heading(w.tcp_pose()[1]) - heading(obj_pose.rot)
        for _ in range(c.goal_samples):
            approach = str(rng.choice(approaches))
            g = sample_grasp(
                obj,
                obj_pose,
                size,
                rng,
                max_width,
                approach,
                retreat=c.retreat,
                shape=shape,
                hand=hand,
                parts=parts,
                toward=toward,
            )
            if g is not None:
                yield g.tcp, g.pregrasp, {"grasp": g, "opening": self.opening(g.width)}

    def _lift_contact(
        self,
        obj: str,
        allow: tuple[tuple[str, str], ...],
        rng: np.random.Generator,
        q_grasp: np.ndarray,
        q_pre: np.ndarray,
        payload: dict,
        margin: float = CARRY_MARGIN,
    ) -> Contact | None:
        """The first contact of the lift from ``q_grasp`` carrying ``obj`` (off its support: that
        contact is expected) kept ``margin`` from everything; the lift's end goes into
        ``payload["q_lift"]``."""
        c = self.config
        g = payload["grasp"]
        q_up = q_pre
        if g.approach == "side":  # a side grasp lifts straight up, not back along the approach
            up = self.ik.solve(g.tcp.translated([0.0, 0.0, c.retreat]), q_grasp, rng, 1)
            if not up.converged:
                return Contact(obj, "the lift (no IK solution above the grasp)", 0.0)
            q_up = up.q
        payload["q_lift"] = q_up
        self.checker.set_query(Carry(obj, g.obj_T_tcp.inverse(), g.width / 2, margin), allow=allow)
        hit = self.checker.segment_contact(q_grasp, q_up)
        away = None if hit is None or g.approach == "side" else self._away(obj, hit)
        if away is None:
            return hit
        for d in LIFT_AWAY:  # lifted up and out from under it, as far as the straight lift rises
            end = Pose(g.tcp.pos + np.array([0.0, 0.0, c.retreat]) + d * away, g.tcp.rot)
            up = self.ik.solve(end, q_grasp, rng, 1)
            if up.converged and self.checker.segment_contact(q_grasp, up.q) is None:
                payload["q_lift"] = up.q
                return None
        return hit

    def _away(self, obj: str, hit: Contact) -> np.ndarray | None:
        """The level direction from the nearest point of what ``hit`` names (other than ``obj``
        and the robot) to ``obj``'s centre; None when that is the robot or the centre is under it."""
        centre = np.asarray(self.world.object_pose(obj)[0], float)
        for name in (hit.a, hit.b):
            near = self.checker.nearest_point(name, centre, other_than=obj)
            if near is not None:
                out = (centre - near)[:2]
                size = float(np.linalg.norm(out))
                return np.array([out[0] / size, out[1] / size, 0.0]) if size > 1e-6 else None
        return None

    def _execute_pick(
        self,
        ref: Refinement,
        clock: Stopwatch,
        support: str | None,
        under: list[str],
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
        caps = self._carry_caps(obj, grasp.obj_T_tcp.inverse(), ref)
        ref.segments = [
            Segment("transit", self._timed(path), opening),
            Segment("approach", self._timed(np.stack([q_pre, q_grasp]), slow=True), opening),
            Segment("grasp", hold(q_grasp, c.close_time, dt), 0.0),
            Segment("lift", self._timed(np.stack([q_grasp, q_lift]), slow=True, caps=caps), 0.0, obj),
            Segment("settle", hold(q_lift, c.settle_time, dt), 0.0, obj),
        ]
        ref.segments = [s.as_written() for s in ref.segments]  # what solution.json will hold
        ref.motion_cost = path_length(path) + 2 * path_length(np.stack([q_pre, q_grasp]))
        clock.lap("timing")
        log = run(self.world, ref.segments, Watch(obj, pick_support=support, lift_off=tuple(under)))
        ref.sim_seconds = log.sim_seconds
        ref.margins = log.margins()
        ref.violation = check_pick(self.world, log, obj)
        clock.lap("simulation")


def _turned_grasp(payload: dict) -> tuple[Pose, Pose, dict] | None:
    """A top grasp's twin, turned half a turn about the approach (:func:`half_turn`); side grasps
    have none (the hand would hang upside down)."""
    g = payload["grasp"]
    if g.approach != "top":
        return None
    t = half_turn(g)
    return t.tcp, t.pregrasp, {**payload, "grasp": t}


def _pick_hand(payload: dict) -> tuple[None, float]:
    """The hand of a pick's transit and approach: open to the pre-grasp width, carrying nothing."""
    return None, payload["opening"]
