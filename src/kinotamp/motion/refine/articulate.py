"""A drawer opened or closed (:class:`ArticulateRefiner`): sampled grasps of its handle bar (from
the front, from above or between, the fingers closing across the bar), each checked with the straight
pull or push of the tool frame along the drawer's slide that follows it (IK at every
``PULL_STEP``, the drawer moved along in the collision checker) and the back-off after the release;
the transit planned to the first reachable grasp, then transit, approach, grasp, pull (or push),
release, retreat and settle executed in the simulator, where the drawer moves only because the
fingers hold its handle by friction, then the arm back to its home posture (a grasp whose pull
ends where the arm cannot plan its way home is refused: a pull can leave the arm folded against
its own joint limits, a poor start for whatever comes next).

The monitors watch it like a carry: the drawer must stay within the slip bound of where it sat in
the hand when the fingers closed (a hand that opens mid-pull loses it), the robot may touch the
handle with its pads only, and objects standing in the drawer must ride along with it (each within
``DISTURB_TOL`` of where the drawer's motion takes it). At the end the drawer must be past its
``open_at`` (an open) or within its ``closed_at`` (a close)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinotamp.geometry import Pose
from kinotamp.model.refinement import Refinement, Segment
from kinotamp.model.violations import ExecutionCause, Violation, ViolationKind
from kinotamp.motion.collision import Contact, segment_states
from kinotamp.motion.execute import ExecutionLog, Watch, run
from kinotamp.motion.refine.base import MAX_JOINT_STEP, GoalFailures, RefinerBase, path_length
from kinotamp.motion.rrt import RRTQuery, plan_path
from kinotamp.motion.timing import hold
from kinotamp.stopwatch import Stopwatch
from kinotamp.world.abstraction import in_drawer
from kinotamp.world.mujoco_world import World

__all__ = ["ArticulateRefiner", "PULL_STEP", "default_target", "check_articulate"]

HANDLE_CLEARANCE = 0.008  # m each pad stays from the handle bar until the hand closes (the panel is near)
PULL_STEP = 0.02  # m of the tool frame's straight pull between two IK waypoints
HANDLE_BACK = 0.004  # m the tool frame stays short of the bar's axis, back along the approach
# degrees below the horizontal the approach to a handle may dip (each drawn as often as listed,
# jittered by 5): straight at the panel most often, straight down where the panel leaves room
PITCHES = (0.0, 0.0, 15.0, 30.0, 45.0, 90.0, 90.0)


def default_target(travel: float, open_at: float, opening: bool) -> float:
    """Where an open pulls a drawer to (short of its stop, past ``open_at``) and a close pushes it
    (just short of its stop, well within any ``closed_at``)."""
    if not opening:
        return 0.003
    return float(min(travel - 0.01, max(open_at + 0.02, 0.9 * travel)))


class ArticulateRefiner(RefinerBase):
    """Refines opens and closes of drawers (:meth:`articulate`) in one world."""

    def articulate(
        self, drawer: str, to: float, rng: np.random.Generator, opening: bool | None = None
    ) -> Refinement:
        """Grasp ``drawer``'s handle, move it to joint value ``to`` (m out), let go and back off: an
        open (``opening``; None: an open when ``to`` is further out than the drawer is now) or a
        close, judged by the drawer's threshold of that kind."""
        w = self.world
        q0 = w.drawer_q(drawer)
        kind = "open" if (to > q0 if opening is None else opening) else "close"
        ref = Refinement(kind, drawer)
        ref.params.update(joint_start=round(q0, 6), joint_target=round(float(to), 6))
        clock = Stopwatch(ref.times)
        self.checker.sync()
        dr = w.scene.drawer(drawer)
        samples = self._handle_samples(drawer, rng)
        fingers = min(self.travel, dr.BAR / 2 + HANDLE_CLEARANCE)  # each finger's opening

        def pull(q_grasp: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._pull_contact(drawer, to - q0, fingers, rng, q_grasp, payload)

        start = w.arm_q
        failures = GoalFailures()
        got = self._plan(
            start,
            self._goal_configs(samples, start, rng, ref, clock, failures, after=pull),
            failures,
            ref,
            clock,
            int(rng.integers(1 << 30)),
            lambda payload: (None, fingers),
        )
        if isinstance(got, Violation):
            ref.violation = got
            return ref
        self._execute(ref, clock, drawer, fingers, *got)
        return ref

    def _handle_samples(self, drawer: str, rng: np.random.Generator) -> Iterator[tuple[Pose, Pose, dict]]:
        """Grasps of the drawer's handle bar: (tool frame, pre-grasp, payload). The approach lies in
        the plane across the bar, from straight at the panel (pitch 0) to straight down (pitch 90
        degrees), mostly from the front; the fingers close across the bar in that plane. Each at a
        random point of the bar, either way round."""
        w, c = self.world, self.config
        dr = w.scene.drawer(drawer)
        gid = w.model.geom(f"{drawer}_handle").id
        bar = w.data.geom_xpos[gid].copy()
        u = np.array([*dr.u, 0.0])
        v = np.array([*dr.v, 0.0])
        z = np.array([0.0, 0.0, 1.0])
        room = max(0.0, dr.handle_length / 2 - 0.025)
        for _ in range(c.goal_samples):
            pitch = float(np.clip(np.radians(rng.choice(PITCHES) + rng.uniform(-5.0, 5.0)), 0.0, np.pi / 2))
            s = float(rng.uniform(-room, room))
            flip = 1.0 if rng.random() < 0.5 else -1.0
            az = -np.cos(pitch) * u - np.sin(pitch) * z  # the approach: into the panel, or down
            ay = flip * (np.sin(pitch) * u - np.cos(pitch) * z)  # the fingers close across the bar
            ax = np.cross(ay, az)
            tcp = Pose(bar + s * v - HANDLE_BACK * az, np.stack([ax, ay, az], axis=1))
            payload = {"approach": f"pitch {np.degrees(pitch):.0f}", "tcp": tcp, "back": -az}
            yield tcp, tcp.translated(-az * c.retreat), payload

    def _pull_contact(
        self,
        drawer: str,
        dist: float,
        opening: float,
        rng: np.random.Generator,
        q_grasp: np.ndarray,
        payload: dict,
    ) -> Contact | None:
        """IK along the straight pull of ``dist`` m (signed, out of the front positive) from the grasp
        and along the back-off after it, each checked with the drawer where it will then be; the
        waypoints go into ``payload["pull"]``, the back-off's (and the lift above it, where the arm
        can) into ``payload["retreat"]`` and the way home into ``payload["home"]`` (:meth:`_leave`)."""
        w, ck = self.world, self.checker
        dr = w.scene.drawer(drawer)
        u = np.array([*dr.u, 0.0])
        tcp: Pose = payload["tcp"]
        adr = w.drawer_qpos[drawer]
        q0 = w.drawer_q(drawer)
        riders, ride = self._riders(drawer, u)
        n = max(1, int(np.ceil(abs(dist) / PULL_STEP)))
        qpos = w.data.qpos.copy()
        start = qpos.copy()
        ck.set_query(None, opening)
        path = [q_grasp]
        try:
            for k in range(1, n + 1):
                frac = k / n
                r = self.ik.solve(tcp.translated(u * dist * frac), path[-1], rng, 0)
                if not r.converged or np.abs(r.q - path[-1]).max() > MAX_JOINT_STEP:
                    where = f"{abs(dist) * frac * 100:.0f} cm along it"
                    return Contact(
                        drawer, f"the {'pull' if dist > 0 else 'push'} (no IK solution {where})", 0.0
                    )
                states = list(segment_states(path[-1], r.q, 0.01))
                for i, q in enumerate(states):  # the drawer moves along with the hand
                    moved = dist * (k - 1 + i / max(1, len(states) - 1)) / n
                    qpos[adr] = q0 + moved
                    qpos[riders] = start[riders] + moved * ride
                    ck.sync(qpos)
                    hit = ck.contact(q)
                    if hit is not None:
                        return hit
                path.append(r.q)
            hit = self._leave(drawer, tcp.translated(u * dist), path[-1], rng, payload)
            if hit is not None:
                return hit
        finally:
            ck.sync()
        payload["pull"] = np.stack(path)
        return None

    def _leave(
        self, drawer: str, end: Pose, q_end: np.ndarray, rng: np.random.Generator, payload: dict
    ) -> Contact | None:
        """The back-off from the hand's pose ``end`` at the pull's end (and a lift above it, where the
        arm can), then a path to the arm's home posture, in the checker's state as the pull leaves
        it; into ``payload["retreat"]`` and ``payload["home"]``."""
        w, c, ck = self.world, self.config, self.checker
        back = end.translated(payload["back"] * c.retreat)
        r = self.ik.solve(back, q_end, rng, 0)
        if not r.converged:
            return Contact(drawer, "the back-off (no IK solution)", 0.0)
        hit = ck.segment_contact(q_end, r.q)
        if hit is not None:
            return hit
        retreat = [r.q]
        # then up, where the arm can: the next transit starts clear above the fixture
        up = self.ik.solve(back.translated([0.0, 0.0, c.retreat]), r.q, rng, 0)
        if (
            up.converged
            and np.abs(up.q - r.q).max() <= MAX_JOINT_STEP
            and ck.segment_contact(r.q, up.q) is None
        ):
            retreat.append(up.q)
        # a pull can end with the arm folded against its own limits: keep only ends it can leave
        home = np.asarray(w.robot.home, float)
        way = plan_path(RRTQuery(retreat[-1], home, w.arm_limits, int(rng.integers(1 << 30))), ck)
        if way.path is None:
            return Contact(drawer, "the way back from it (no path to the arm's home posture)", 0.0)
        payload["retreat"], payload["home"] = np.stack(retreat), way.path
        return None

    def _riders(self, drawer: str, u: np.ndarray) -> tuple[list[int], np.ndarray]:
        """The qpos entries (x, y) of what stands in the drawer, and the direction each moves with
        it (what stands in the drawer moves with it in the collision checker too)."""
        w = self.world
        riders = [a for n in in_drawer(w, drawer) for a in range(w.object_qpos[n], w.object_qpos[n] + 2)]
        return riders, np.tile(u[:2], len(riders) // 2)

    def _execute(
        self,
        ref: Refinement,
        clock: Stopwatch,
        drawer: str,
        opening: float,
        path: np.ndarray,
        q_grasp: np.ndarray,
        q_pre: np.ndarray,
        payload: dict,
    ) -> None:
        """Time the transit, approach, grasp, pull, release, retreat and settle, run them in the
        simulator and record the outcome in ``ref``."""
        c = self.config
        dt = c.control_dt
        pull: np.ndarray = payload["pull"]
        q_end, retreat = pull[-1], payload["retreat"]
        label = "pull" if ref.primitive == "open" else "push"
        ref.params.update(
            handle_grasp={"approach": payload["approach"], "tcp": payload["tcp"].to_dict()},
            q_pregrasp=q_pre.round(6).tolist(),
            q_grasp=q_grasp.round(6).tolist(),
        )
        ref.segments = [
            Segment("transit", self._timed(path), opening),
            Segment("approach", self._timed(np.stack([q_pre, q_grasp]), slow=True), opening),
            Segment("grasp", hold(q_grasp, c.close_time, dt), 0.0),
            Segment(label, self._timed(pull, slow=True), 0.0, drawer),
            Segment("release", hold(q_end, c.close_time, dt), opening),
            Segment("retreat", self._timed(np.vstack([q_end[None], retreat]), slow=True), opening),
            Segment("transit", self._timed(payload["home"]), opening),  # back to the home posture
            Segment("settle", hold(payload["home"][-1], c.settle_time, dt), opening),
        ]
        ref.segments = [s.as_written() for s in ref.segments]
        ref.motion_cost = (
            path_length(path)
            + 2 * path_length(np.stack([q_pre, q_grasp]))
            + path_length(pull)
            + path_length(payload["home"])
        )
        clock.lap("timing")
        log = run(self.world, ref.segments, Watch(fixture=drawer))
        ref.sim_seconds = log.sim_seconds
        ref.margins = log.margins()
        ref.violation = check_articulate(self.world, log, drawer, ref.primitive == "open")
        ref.params["joint_end"] = round(self.world.drawer_q(drawer), 6)
        clock.lap("simulation")


def check_articulate(world: World, log: ExecutionLog, drawer: str, opening: bool) -> Violation | None:
    """The monitors' verdict, then the drawer's: held after the grasp, and at the end past its
    ``open_at`` (an open) or within its ``closed_at`` (a close)."""
    if log.violation is not None:
        return log.violation
    if drawer not in log.held_after.get("grasp", []):
        return Violation(
            ViolationKind.EXECUTION_VIOLATION,
            f"grasp failed: the fingers closed but {drawer}'s handle is not between both pads",
            (drawer,),
            ExecutionCause.GRASP_FAILED,
            {"segment": "grasp"},
        )
    dr = world.scene.drawer(drawer)
    q = world.drawer_q(drawer)
    if opening and q < dr.open_at:
        detail = f"{drawer} stopped {q * 100:.1f} cm out; it is open from {dr.open_at * 100:.1f} cm"
    elif not opening and q > dr.closed_at:
        detail = f"{drawer} stopped {q * 100:.1f} cm out; it is closed within {dr.closed_at * 100:.1f} cm"
    else:
        return None
    return Violation(
        ViolationKind.EXECUTION_VIOLATION,
        detail,
        (drawer,),
        ExecutionCause.FIXTURE_SHORT,
        {"segment": "pull" if opening else "push", "value": round(q, 6)},
    )
