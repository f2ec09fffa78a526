"""Running a planned primitive in the simulator, and watching that physics goes along with it.

A primitive is a list of :class:`Segment` s: a timed joint trajectory with a gripper command.
:func:`run` follows them with the arm's position servos (the command leads the reference by the
servo lag, ``q + (kv/kp) qd``, so the arm tracks the timed trajectory closely) and watches every
physics step (2 ms); the first thing that goes wrong stops the execution and becomes an
:class:`~kinotamp.model.Violation` with its :class:`ExecutionCause`, the segment, the
simulated time and, for a contact, the two geoms and the depth:

- **unplanned contact**: a robot geom touches anything other than the handled object through
  the finger pads (pads may touch it in the grasp, lift, transfer, descend and release segments
  and the settle of a carry), or the carried object touches anything but the pads and the support
  it is lifted off (in the lift) or put down on (in the descent). A contact counts when it is
  deeper than ``CONTACT_TOL`` = 0.05 mm (MuJoCo reports touching geoms at depth 0 or just below);
- **object disturbed**: an object the primitive does not handle moves more than ``DISTURB_TOL`` =
  5 mm from where it was when the primitive started, at any moment;
- **slip**: from the moment the fingers closed (the pick) to the moment they open (the place) the
  point of the carried object that was at the tool frame then (between the pads) stays within
  ``SLIP_TOL`` = 3 mm of it, and the object within ``SLIP_ROT_TOL`` = 0.35 rad (20 degrees) of how
  it sat in the hand (an object held off its centre, a bowl by its rim, turns a little about the
  pads without slipping under them; the reference travels with the world's snapshots, so it holds
  across actions and tree nodes), and between both pads; 3 mm is the margin a plan must keep (a
  grasp that creeps further under fast motion would lose the object on a real robot, whose
  friction and timing are not the model's);
- **release**: from its release on, a placed object stays within ``MOVE_TOL`` = 1 cm of where the
  hand let it go;
- **tracking**: the arm stays within ``TRACKING_TOL`` = 0.05 rad per joint of the commanded
  trajectory sample (in normal runs the error stays below 0.013 rad), and within ``SPEED_TOL`` =
  1.1 times each joint's speed limit (plans use at most 0.8 of it: see ``MotionConfig.speed``).

Contacts and tracking are checked after every physics step; object displacement, slip and joint
speeds after every control period (two physics steps, 4 ms).

Beside the verdicts, the monitors record the action's :class:`~kinotamp.model.margins.Margins`
(``ExecutionLog.margins()``): the peak slip and turn of the carried object in the hand, the peak
friction-cone usage of the grip on it (the pads' tangential forces over their friction limits,
summed over the contacts, every ``GRIP_EVERY`` = 5 control periods (20 ms) while it is carried:
every period would cost a fifth of the simulation's time), the
peak tracking error and, when :func:`run` is asked to (``clearance=True``: the replay does, the
planner's own executions do not, to keep them fast), the smallest distance between the robot or
the carried object and any object the action does not handle, every control period, up to
``CLEARANCE_RANGE`` = 5 cm (farther is reported as not measured).

After the segments, :func:`check_pick` and :func:`check_place` test the paper's grasp and release
constraints that the per-step monitors do not already watch (held after closing; out of the hand
and upright after release: its "not moved more than ``MOVE_TOL``" is the release monitor), and
:func:`settle` lets a final scene come to rest (every object slower than ``REST_SPEED`` = 1 cm/s
and ``REST_SPIN`` = 0.1 rad/s) under the same monitors.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from kinotamp.geometry import Pose
from kinotamp.model.margins import Margins
from kinotamp.model.refinement import Segment
from kinotamp.model.state import CarryRef
from kinotamp.model.violations import ExecutionCause, Violation, ViolationKind
from kinotamp.world.abstraction import TILT_TOL, in_drawer
from kinotamp.world.mujoco_world import World
from kinotamp.world.robots import ROBOT_GROUP

__all__ = [
    "Segment",
    "SETTLE_S",
    "Watch",
    "ExecutionLog",
    "run",
    "settle",
    "check_pick",
    "check_place",
    "SLIP_TOL",
    "SLIP_ROT_TOL",
    "MOVE_TOL",
    "DISTURB_TOL",
    "CONTACT_TOL",
    "TRACKING_TOL",
    "SPEED_TOL",
    "REST_SPEED",
    "REST_SPIN",
    "PAD_SEGMENTS",
    "CLEARANCE_RANGE",
]

SLIP_TOL = 0.003  # m, carried object relative to the hand, from the grasp to the release
SLIP_ROT_TOL = 0.35  # rad, the same for its orientation
MOVE_TOL = 0.01  # m, the placed object after release
DISTURB_TOL = 0.005  # m, any object the primitive does not handle, at any moment
CONTACT_TOL = 5e-5  # m, deeper than this a contact counts
TRACKING_TOL = 0.05  # rad per joint between the arm and its commanded trajectory sample
SPEED_TOL = 1.1  # times the joint speed limit
REST_SPEED = 0.01  # m/s: an object at rest moves slower
REST_SPIN = 0.1  # rad/s: and turns slower
CLEARANCE_RANGE = 0.05  # m: clearances are measured up to this distance
# m/s: faster than any geom of the robot or of the carried object moves (the hands reach about
# 2 m/s); the clearance is not measured again until the bounding spheres could have closed their gap
CLEARANCE_SPEED = 4.0
GRIP_EVERY = 5  # control periods between two measurements of the grip's friction usage (20 ms)
SETTLE_S = 1.0  # s a final scene is left to settle before a goal is checked (search and replay)
# segments in which the finger pads may touch the handled object (the settle of a carry, too)
PAD_SEGMENTS = frozenset({"grasp", "lift", "transfer", "descend", "release", "pull", "push"})

# geom classes of the contact monitor
_PASSIVE, _PAD, _ROBOT, _HANDLED, _PICK_SUPPORT, _PLACE_SUPPORT = range(6)


@dataclass(frozen=True, slots=True)
class Watch:
    """What one primitive handles: the object, and the supports it may touch while carried."""

    obj: str | None = None
    pick_support: str | None = None  # the geom it is lifted off (contact allowed in the lift)
    lift_off: tuple[str, ...] = ()  # whatever else it stands on (World.resting_under): the same
    place_support: str | None = None  # the geom it is put down on (contact allowed in the descent)
    slip_tol: float = SLIP_TOL  # m the carried object may slip in the hand
    # open, close: the drawer whose handle is grasped; what stands in it rides along
    fixture: str | None = None
    push: bool = False  # the robot pushes ``obj`` (no grasp): any robot geom may touch it in the "push"


@dataclass(slots=True)
class ExecutionLog:
    """What executing a refinement in the simulator left: the first violation, time taken, peaks the monitors
    saw."""

    start_poses: dict[str, np.ndarray]
    sim_seconds: float = 0.0
    violation: Violation | None = None  # the first monitor that fired; execution stopped there
    held_after: dict[str, list[str]] = field(default_factory=dict)
    # the largest values the monitors saw (m, rad, or a fraction of the speed limit)
    peaks: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(
            ("contact_depth", "disturbance", "slip", "slip_rot", "tracking", "speed", "friction"), 0.0
        )
    )
    # (disturbance: the largest displacement of an unhandled object along one axis, m; friction:
    # the largest friction-cone usage of a pad contact on the carried object)
    clearance: float = math.inf  # m, the smallest measured (run(..., clearance=True)); inf: none

    def margins(self) -> Margins:
        """The margins of what ran: peak slip, friction usage, tracking; smallest clearance."""
        p = self.peaks
        return Margins(p["slip"], p["slip_rot"], p["friction"], self.clearance, p["tracking"])


class _Monitor:
    """The per-step checks of one primitive on one world (vectorised over contacts and objects)."""

    def __init__(self, world: World, watch: Watch, log: ExecutionLog, clearance: bool = False) -> None:
        m = world.model
        self.world, self.watch, self.log = world, watch, log
        cls = np.full(m.ngeom, _PASSIVE, np.int8)
        cls[(m.geom_contype & ROBOT_GROUP) != 0] = _ROBOT
        cls[list(world.pad_geoms)] = _PAD
        named = [(watch.pick_support, _PICK_SUPPORT), (watch.place_support, _PLACE_SUPPORT)]
        for name, c in [*named, *((n, _PICK_SUPPORT) for n in watch.lift_off)]:
            if name is not None:
                cls[world.geoms_named(name)] = c
        if watch.obj is not None:
            cls[world.object_geoms[watch.obj]] = _HANDLED
        if watch.fixture is not None:
            cls[world.handle_geom[watch.fixture]] = _HANDLED
        self.cls = cls  # _PASSIVE is 0: a contact of two passive geoms has class codes (0, 0)
        others = [n for n in world.object_names if n != watch.obj]
        self.other_names = others
        self.other_idx = np.array([world.object_qpos[n] + k for n in others for k in range(3)], int)
        self.other_flat = world.data.qpos[self.other_idx].copy()
        self._riders(world, watch.fixture)
        a = world.arm_qpos  # a slice (a view, no copy) where the arm's joints are contiguous, as usual
        self.arm_qpos = (
            slice(int(a[0]), int(a[-1]) + 1) if np.array_equal(a, np.arange(a[0], a[-1] + 1)) else a
        )
        self.placed_idx = np.array([], int)  # the placed object's position, watched from its release on
        self.placed_at = np.zeros(3)
        self.peak_tracking = 0.0
        b = world.arm_dof
        self.arm_dof = (
            slice(int(b[0]), int(b[-1]) + 1) if np.array_equal(b, np.arange(b[0], b[-1] + 1)) else b
        )
        self.inv_vel = 1.0 / np.array(world.robot.vel_limits, float)
        self.t0 = float(world.data.time)
        self.lut = np.zeros((6, 6), bool)
        self.force = np.zeros(6)
        self.periods = 0
        self.is_pad = np.zeros(m.ngeom, bool)
        self.is_pad[list(world.pad_geoms)] = True
        self.elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self.clearance = clearance
        if clearance:
            self.robot_geoms = np.flatnonzero((cls == _ROBOT) | (cls == _PAD))
            parts = [world.object_geoms[n] for n in others]
            self.other_geoms = np.concatenate(parts).astype(int) if parts else np.zeros(0, int)
            supports = [
                g
                for n in (watch.pick_support, watch.place_support, *watch.lift_off)
                if n is not None
                for g in world.geoms_named(n)
            ]
            self.support_cols = np.isin(self.other_geoms, supports)  # the carried object stands on these
            self.clear_after = -math.inf  # no pair can be nearer than the smallest so far before this time
            self.clear_carry: str | None = None

    def _riders(self, world: World, drawer: str | None) -> None:
        """The objects standing in the drawer being moved: they are to move with it (their entries
        of ``other_idx`` shift by the drawer's travel times ``ride``, its direction)."""
        self.drawer_adr, self.drawer_q0 = -1, 0.0
        self.ride = np.zeros(len(self.other_idx))
        if drawer is None:
            return
        riders = set(in_drawer(world, drawer))
        u = np.array([*world.scene.drawer(drawer).u, 0.0])
        for k, n in enumerate(self.other_names):
            if n in riders:
                self.ride[3 * k : 3 * k + 3] = u
        if self.ride.any():
            self.drawer_adr = world.drawer_qpos[drawer]
            self.drawer_q0 = float(world.data.qpos[self.drawer_adr])

    def segment(self, seg: Segment | None) -> None:
        """Which contacts are unplanned during ``seg`` (None: a final settle)."""
        lut = np.zeros((6, 6), bool)
        robot = (_PAD, _ROBOT)
        for a in robot:
            lut[a, :] = lut[:, a] = True
        carrying = seg is not None and seg.carrying is not None
        pads_ok = seg is not None and (seg.label in PAD_SEGMENTS or (seg.label == "settle" and carrying))
        if pads_ok:
            lut[_PAD, _HANDLED] = lut[_HANDLED, _PAD] = False
        if self.watch.push and seg is not None and seg.label == "push":
            for a in robot:
                lut[a, _HANDLED] = lut[_HANDLED, a] = False
        if seg is not None and carrying:
            for other in (_PASSIVE, _PICK_SUPPORT, _PLACE_SUPPORT):
                lut[_HANDLED, other] = lut[other, _HANDLED] = True
            if seg.label == "lift":
                lut[_HANDLED, _PICK_SUPPORT] = lut[_PICK_SUPPORT, _HANDLED] = False
            if seg.label == "descend":
                lut[_HANDLED, _PLACE_SUPPORT] = lut[_PLACE_SUPPORT, _HANDLED] = False
        self.lut = lut
        if (
            seg is not None
            and seg.label == "release"
            and self.watch.place_support is not None
            and self.watch.obj is not None
            and not len(self.placed_idx)
        ):
            a = self.world.object_qpos[self.watch.obj]
            self.placed_idx = np.arange(a, a + 3)
            self.placed_at = self.world.data.qpos[self.placed_idx].copy()

    def _fail(self, cause: ExecutionCause, detail: str, objects, seg: Segment | None, **where) -> Violation:
        w = self.world
        info = {
            "segment": "settle" if seg is None else seg.label,
            "time": round(float(w.data.time) - self.t0, 4),
        }
        info.update({k: (round(v, 6) if isinstance(v, float) else v) for k, v in where.items()})
        return Violation(
            ViolationKind.EXECUTION_VIOLATION,
            f"{detail} in the {info['segment']} at t={info['time']:.3f} s",
            tuple(objects),
            cause,
            info,
        )

    def contacts(self, seg: Segment | None) -> Violation | None:
        """Every physics step: the deepest unplanned contact, if one is deeper than ``CONTACT_TOL``."""
        d = self.world.data
        if d.ncon == 0:
            return None
        con = d.contact
        g = con.geom
        c = self.cls[g]
        if not c.any():  # only passive geoms in contact (objects at rest, the table): nothing to watch
            return None
        depth = -con.dist
        bad = self.lut[c[:, 0], c[:, 1]] & (depth > CONTACT_TOL)
        if not bad.any():
            return None
        i = int(np.argmax(np.where(bad, depth, -1.0)))
        self.log.peaks["contact_depth"] = max(self.log.peaks["contact_depth"], float(depth[i]))
        a, b = self.world.geom_label(int(g[i, 0])), self.world.geom_label(int(g[i, 1]))
        pos = [round(float(x), 4) for x in con.pos[i]]
        return self._fail(
            ExecutionCause.UNPLANNED_CONTACT,
            f"{a} touched {b} ({depth[i] * 1000:.2f} mm deep)",
            (a, b),
            seg,
            geoms=[a, b],
            depth=float(depth[i]),
            pos=pos,
        )

    def tracking(self, seg: Segment | None, q_ref: np.ndarray) -> Violation | None:
        """Every physics step: the arm within ``TRACKING_TOL`` of the commanded sample."""
        w = self.world
        err = np.abs(w.data.qpos[self.arm_qpos] - q_ref)
        worst = err.max()
        if worst > self.peak_tracking:
            self.peak_tracking = self.log.peaks["tracking"] = float(worst)
        if worst <= TRACKING_TOL:
            return None
        j = int(np.argmax(err))
        name = w.robot.arm_joints[j]
        return self._fail(
            ExecutionCause.TRACKING,
            f"{name} was {err[j]:.3f} rad off its trajectory (limit {TRACKING_TOL} rad)",
            (name,),
            seg,
            value=worst,
            limit=TRACKING_TOL,
        )

    def state(self, seg: Segment | None) -> Violation | None:
        """Every control period (two physics steps): objects not handled stay put, the carried
        object stays in the hand, the joints keep to their speed limits; the grip's friction usage
        and (when asked) the clearance are recorded."""
        self.periods += 1
        if self.periods % GRIP_EVERY == 0:
            self._grip()
        if self.clearance and len(self.other_geoms):
            self._clear()
        for check in (self._disturbed, self._moved_after_release, self._slipped, self._too_fast):
            v = check(seg)
            if v is not None:
                return v
        return None

    def _grip(self) -> None:
        """The friction-cone usage of the grip on the carried object, now: the pad contacts'
        tangential forces over their friction limits, summed over the contacts (sum |f_t| / sum
        mu f_n). Single contacts reach their cone's edge whenever the soft pads creep (as the
        lift takes up the object's weight); the sum says how much of what the grip can hold the
        motion uses. With elliptic cones (every shipped world) the contact forces are read
        straight from the constraint forces, vectorised."""
        w = self.world
        ref, d = w.carry, w.data
        if ref is None or d.ncon == 0 or ref.name not in w.object_geoms:  # (a drawer's handle: not measured)
            return
        con = d.contact
        g = con.geom
        ogs = w.object_geoms[ref.name]
        pad = self.is_pad
        if len(ogs) == 1:
            a, b = g[:, 0] == ogs[0], g[:, 1] == ogs[0]
        else:
            a, b = np.isin(g[:, 0], ogs), np.isin(g[:, 1], ogs)
        hit = np.flatnonzero((a & pad[g[:, 1]]) | (b & pad[g[:, 0]]))
        if not len(hit):
            return
        mu = con.friction[hit, 0]
        if self.elliptic:
            adr = con.efc_address[hit]
            f = d.efc_force
            fn, ft = np.maximum(f[adr], 0.0), np.hypot(f[adr + 1], f[adr + 2])
        else:
            fn, ft = np.empty(len(hit)), np.empty(len(hit))
            for k, i in enumerate(hit):
                mujoco.mj_contactForce(w.model, d, int(i), self.force)
                fn[k], ft[k] = max(self.force[0], 0.0), math.hypot(self.force[1], self.force[2])
        limit = float((mu * fn).sum())
        if limit > 1e-9:
            use = float(ft.sum()) / limit
            if use > self.log.peaks["friction"]:
                self.log.peaks["friction"] = use

    def _clear(self) -> None:
        """The smallest distance between the robot (and the carried object) and the objects the
        primitive does not handle (the carried object and the object it is lifted off or put
        down on excepted), now, if nearer than both ``CLEARANCE_RANGE`` and the smallest
        so far (bounding spheres first: only the pairs that could be nearer are measured)."""
        w = self.world
        m, d = w.model, w.data
        carry = w.carry.name if w.carry is not None and w.carry.name in w.object_geoms else None
        if d.time < self.clear_after and carry == self.clear_carry:
            return
        self.clear_carry = carry
        mine = self.robot_geoms
        carried = 0
        if carry is not None:
            carried = len(w.object_geoms[carry])
            mine = np.append(mine, w.object_geoms[carry])
        other = self.other_geoms
        rb = m.geom_rbound
        gap = np.linalg.norm(d.geom_xpos[mine][:, None] - d.geom_xpos[other][None], axis=2)
        gap -= rb[mine][:, None] + rb[other][None]
        if carry is not None:
            gap[-carried:, self.support_cols] = np.inf  # lifted off it, put down on it: no clearance to keep
        best = min(self.log.clearance, CLEARANCE_RANGE)
        # the objects not handled stand still: the nearest pair of spheres closes no faster than
        # CLEARANCE_SPEED, and the smallest clearance so far only shrinks
        self.clear_after = d.time + (float(gap.min()) - best) / CLEARANCE_SPEED
        near = np.argwhere(gap < best)
        if not len(near):
            return
        for i, j in near[np.argsort(gap[near[:, 0], near[:, 1]])]:
            if gap[i, j] >= best:
                break
            best = min(best, mujoco.mj_geomDistance(m, d, int(mine[i]), int(other[j]), best, None))
        if best < CLEARANCE_RANGE:
            self.log.clearance = max(0.0, float(best))

    def _disturbed(self, seg: Segment | None) -> Violation | None:
        """An object not handled that moved more than ``DISTURB_TOL``."""
        d, peaks = self.world.data, self.log.peaks
        if len(self.other_idx):
            ref = self.other_flat
            if self.drawer_adr >= 0:  # what stands in the moving drawer is to move with it
                ref = ref + (float(d.qpos[self.drawer_adr]) - self.drawer_q0) * self.ride
            shift = np.abs(d.qpos[self.other_idx] - ref).max()
            if shift > peaks["disturbance"]:
                peaks["disturbance"] = float(shift)  # the largest displacement along an axis
            if shift > DISTURB_TOL / 1.7320508:  # some object may have moved DISTURB_TOL: measure each
                moved = np.sqrt(((d.qpos[self.other_idx] - ref).reshape(-1, 3) ** 2).sum(1))
                k = int(np.argmax(moved))
                dist = float(moved[k])
                if dist > DISTURB_TOL:
                    n = self.other_names[k]
                    return self._fail(
                        ExecutionCause.OBJECT_DISTURBED,
                        f"{n} moved {dist * 1000:.1f} mm (limit {DISTURB_TOL * 1000:.0f} mm)",
                        (n,) + ((self.watch.obj,) if self.watch.obj else ()),
                        seg,
                        value=dist,
                        limit=DISTURB_TOL,
                    )
        return None

    def _moved_after_release(self, seg: Segment | None) -> Violation | None:
        """The placed object moving more than ``MOVE_TOL`` after its release."""
        d = self.world.data
        if len(self.placed_idx):
            moved = float(np.linalg.norm(d.qpos[self.placed_idx] - self.placed_at))
            if moved > MOVE_TOL:
                obj, support = self.watch.obj, self.watch.place_support
                return self._fail(
                    ExecutionCause.RELEASE_FAILED,
                    f"{obj} moved {moved * 100:.1f} cm after its release "
                    f"on {support} (limit {MOVE_TOL * 100:.0f} cm): the support did not hold it",
                    (obj, support),
                    seg,
                    value=moved,
                    limit=MOVE_TOL,
                )
        return None

    def _slipped(self, seg: Segment | None) -> Violation | None:
        """The carried object slipping or turning in the hand beyond its limits."""
        w, peaks = self.world, self.log.peaks
        ref = w.carry
        if ref is not None:
            pos, rot = w.in_hand(ref.name)
            # where the point of the object that was at the tool frame (between the pads) is now
            slip = float(np.linalg.norm(pos - rot @ (ref.rot.T @ ref.pos)))
            cosang = (float(np.vdot(ref.rot, rot)) - 1.0) / 2.0  # trace(ref.rot^T rot)
            turn = math.acos(min(1.0, max(-1.0, cosang)))
            peaks["slip"], peaks["slip_rot"] = max(peaks["slip"], slip), max(peaks["slip_rot"], turn)
            tol = self.watch.slip_tol
            if slip > tol:
                return self._fail(
                    ExecutionCause.SLIP,
                    f"{ref.name} slipped {slip * 1000:.1f} mm in the hand (limit {tol * 1000:.0f} mm)",
                    (ref.name,),
                    seg,
                    value=slip,
                    limit=tol,
                )
            if turn > SLIP_ROT_TOL:
                return self._fail(
                    ExecutionCause.SLIP,
                    f"{ref.name} turned {math.degrees(turn):.0f} degrees in the hand "
                    f"(limit {math.degrees(SLIP_ROT_TOL):.0f})",
                    (ref.name,),
                    seg,
                    value=turn,
                    limit=SLIP_ROT_TOL,
                )
        return None

    def _too_fast(self, seg: Segment | None) -> Violation | None:
        """A joint moving faster than ``SPEED_TOL`` times its speed limit."""
        w, d, peaks = self.world, self.world.data, self.log.peaks
        ratio = np.abs(d.qvel[self.arm_dof]) * self.inv_vel
        worst = float(ratio.max())
        if worst > peaks["speed"]:
            peaks["speed"] = worst
        if worst > SPEED_TOL:
            name = w.robot.arm_joints[int(np.argmax(ratio))]
            return self._fail(
                ExecutionCause.TRACKING,
                f"{name} moved at {worst:.2f} times its speed limit (limit {SPEED_TOL})",
                (name,),
                seg,
                value=worst,
                limit=SPEED_TOL,
            )
        return None


def _carry_ref(world: World, name: str) -> CarryRef:
    pos, rot = world.in_hand(name)
    return CarryRef(name, pos, rot)


def run(
    world: World,
    segments: list[Segment],
    watch: Watch = Watch(),
    on_period: Callable[[], None] | None = None,
    stop: bool = True,
    clearance: bool = False,
    delay: int = 0,
) -> ExecutionLog:
    """Execute ``segments`` from the world's current state (the state is changed in place). The
    first violation is ``log.violation``; with ``stop`` (the planner's way) execution ends there,
    otherwise it goes on to the end with the monitors off (a replay under perturbation).
    ``on_period()`` is called after every control period (for a video); with ``clearance`` the
    monitors also measure the clearance to the objects not handled (``log.clearance``). ``delay``
    holds every arm command back by that many control periods (a servo that lags: a perturbed
    replay); the monitors still compare the arm with the trajectory's own sample."""
    m, d = world.model, world.data
    lead = np.array(world.robot.kv) / np.array(world.robot.kp)
    lo, hi = world.arm_limits[:, 0], world.arm_limits[:, 1]
    log = ExecutionLog(world.object_poses())
    mon = _Monitor(world, watch, log, clearance)
    line: deque[np.ndarray] = deque(maxlen=delay + 1)
    t0 = d.time
    for seg in segments:
        traj = seg.trajectory
        steps = max(1, int(round(traj.dt / m.opt.timestep)))
        if seg.carrying is not None and (world.carry is None or world.carry.name != seg.carrying):
            world.carry = _carry_ref(world, seg.carrying)  # the fingers have just closed on it
        elif seg.carrying is None and seg.gripper > 0 and world.carry is not None:
            world.carry = None  # the hand opens: the carry ends
        world.command_gripper(seg.gripper)
        mon.segment(seg)
        commands = np.clip(traj.q + lead * traj.qd, lo, hi)
        ctrl, act = d.ctrl, world.arm_act
        for i in range(len(traj.q)):
            line.append(commands[i])
            ctrl[act] = line[0]
            q_ref = traj.q[i]
            if log.violation is not None:  # not stopping: run on unwatched
                mujoco.mj_step(m, d, nstep=steps)
            else:
                for _ in range(steps):
                    mujoco.mj_step(m, d)
                    v = mon.contacts(seg) or mon.tracking(seg, q_ref)
                    if v is not None:
                        break
                else:
                    v = mon.state(seg)
                if v is not None:
                    log.violation = v
                    if stop:
                        log.sim_seconds = float(d.time - t0)
                        return log
            if on_period is not None:
                on_period()
        log.held_after[seg.label] = world.held_objects()
    log.sim_seconds = float(d.time - t0)
    return log


def settle(
    world: World, seconds: float = 1.0, on_period: Callable[[], None] | None = None, stop: bool = True
) -> tuple[Violation | None, ExecutionLog]:
    """Hold the arm and the fingers where they are for ``seconds`` under the monitors (nothing may
    be touched or move more than ``DISTURB_TOL``), then require every object to be at rest."""
    m, d = world.model, world.data
    log = ExecutionLog(world.object_poses())
    mon = _Monitor(world, Watch(), log)
    mon.segment(None)
    t0 = d.time
    q = world.arm_q
    world.command_arm(q)
    for k in range(max(1, int(round(seconds / m.opt.timestep)))):
        mujoco.mj_step(m, d)
        if on_period is not None and k % 2:
            on_period()
        if log.violation is not None:
            continue
        v = mon.contacts(None) or mon.tracking(None, q) or (mon.state(None) if k % 2 else None)
        if v is not None:
            log.violation = v
            if stop:
                break
    log.sim_seconds = float(d.time - t0)
    if log.violation is None:
        for n in world.object_names:
            lin, ang = world.object_velocity(n)
            if lin > REST_SPEED or ang > REST_SPIN:
                log.violation = mon._fail(
                    ExecutionCause.UNSETTLED,
                    f"{n} was still moving after {seconds:g} s ({lin * 100:.1f} cm/s, "
                    f"{ang:.2f} rad/s; at rest below {REST_SPEED * 100:.0f} cm/s and {REST_SPIN} rad/s)",
                    (n,),
                    None,
                    value=lin,
                    limit=REST_SPEED,
                )
                break
    return log.violation, log


def _exec(cause: ExecutionCause, detail: str, objects, segment: str) -> Violation:
    return Violation(ViolationKind.EXECUTION_VIOLATION, detail, tuple(objects), cause, {"segment": segment})


def check_pick(world: World, log: ExecutionLog, obj: str) -> Violation | None:
    """The monitors' verdict, then the grasp constraint after a pick (grasp, lift)."""
    if log.violation is not None:
        return log.violation
    if obj not in log.held_after.get("grasp", []):
        return _exec(
            ExecutionCause.GRASP_FAILED,
            f"grasp failed: the fingers closed but {obj} is not between both pads",
            (obj,),
            "grasp",
        )
    if obj not in world.held_objects():
        return _exec(ExecutionCause.SLIP, f"{obj} slipped out of the hand while lifting", (obj,), "lift")
    return None


def check_place(world: World, log: ExecutionLog, obj: str, support: str) -> Violation | None:
    """The monitors' verdict (which watched the placed object from its release on), then the rest
    of the release constraint after a place: out of the hand, upright."""
    if log.violation is not None:
        return log.violation
    if obj in world.held_objects():
        return _exec(
            ExecutionCause.RELEASE_FAILED, f"{obj} stayed in the hand after it opened", (obj,), "release"
        )
    if world.tilt(obj) > TILT_TOL:
        return _exec(
            ExecutionCause.RELEASE_FAILED,
            f"{obj} tilted {np.degrees(world.tilt(obj)):.0f} degrees after release on {support}",
            (obj, support),
            "release",
        )
    return None


def hand_pose(world: World) -> Pose:
    """The tool centre point's pose in the world."""
    p, r = world.tcp_pose()
    return Pose(p, r)
