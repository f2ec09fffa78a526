"""A place refined (:class:`PlaceRefiner`): sampled free spots on the target (in packing order, or
at slots that leave room for what the goal still puts there), each with the hand's back-off
checked, the transfer planned to the first reachable one, then transfer, descent, release, retreat
and settle executed in the simulator; a failure says what blocked or filled the target."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from kinotamp.geometry import Pose
from kinotamp.model.refinement import Refinement, Segment
from kinotamp.model.violations import Violation, ViolationKind
from kinotamp.motion.collision import CARRY_MARGIN, Carry, Contact
from kinotamp.motion.execute import Watch, check_place, run
from kinotamp.motion.grasps import CLEARANCE
from kinotamp.motion.layout import (
    Footprint,
    HandBand,
    Slot,
    future_footprints,
    layout_of,
    leaves_room,
    plan_slots,
)
from kinotamp.motion.placements import (
    Placement,
    PlaceTarget,
    half_turn_placement,
    hand_heading,
    hand_pose_kind,
    heading,
    held_footprint,
    packing_order,
    place_headings,
    sample_placement,
)
from kinotamp.motion.refine.base import GoalFailures, RefinerBase, path_length
from kinotamp.motion.timing import hold
from kinotamp.stopwatch import Stopwatch

SLOT_JITTER = 0.002  # m a placement at a slot may stray from its centre, each way
# the least room an arrangement keeps between objects and from walls: what the carried object's
# inflation needs once a placement has strayed by its jitter and turned by its yaw jitter
SLOT_CLEARANCE = CARRY_MARGIN + SLOT_JITTER + 0.0005

__all__ = ["PlaceRefiner"]


class PlaceRefiner(RefinerBase):
    """Refines places (:meth:`place`) in one world."""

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
        opening = self.opening(2 * carry.opening)
        blocked: Counter = Counter()
        samples = self._placement_samples(obj, carry, hand_rot, target, rng, jitter, ref, blocked)

        def back_off(q_place: np.ndarray, q_pre: np.ndarray, payload: dict) -> Contact | None:
            return self._back_off_contact(obj, opening, q_place, q_pre, payload)

        def turned(payload: dict) -> tuple[Pose, Pose, dict] | None:
            pl = half_turn_placement(payload["placement"])
            if self._spot_contact(obj, pl.obj_pose, target):
                return None
            return pl.tcp, pl.preplace, {"placement": pl}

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
                twin=turned,
            ),
            failures,
            ref,
            clock,
            int(rng.integers(1 << 30)),
            lambda payload: (carry, None),
        )
        if isinstance(got, Violation):
            ref.violation = _full_target(_blocked_spot(got, obj, target, blocked), obj, target, ref)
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
        slotted = self._slotted_samples(obj, carry, hand_yaw, held, target, rng, ref, blocked)
        if slotted is not None:
            yield from slotted
            return
        free = []
        for _ in range(c.spot_samples):
            pl = sample_placement(
                obj, size, carry.tcp_T_obj, hand_yaw, target, rng, retreat=c.retreat, jitter=jitter, hand=held
            )
            if pl is None:
                continue
            hit = self._spot_contact(obj, pl.obj_pose, target)
            if hit is not None:
                blocked[hit.b] += 1
                continue
            free.append(pl)
            if len(free) >= 2 * c.goal_samples:
                break
        if blocked:
            ref.params["blocked"] = dict(blocked)
        others = [w.object_pose(n)[0] for n in w.object_names if n != obj]
        ordered = packing_order(free, others)
        if target.kind == "area" and target.incoming:
            ordered = self._leaving_room(obj, carry, held, target, ordered, ref)
        for pl in ordered[: c.goal_samples]:
            yield pl.tcp, pl.preplace, {"placement": pl}

    def _spot_contact(self, obj: str, pose: Pose, target: PlaceTarget) -> Contact | None:
        """What ``obj`` put down at ``pose`` on ``target`` would touch, within its clearance."""
        return self.checker.object_contact(obj, pose, target.clearance, allow=(target.support_geom,))

    def _hand_band(self) -> tuple[HandBand, float]:
        """The open hand's band beside an object it puts down, and how far its pads reach below
        the tool point."""
        ext = self.world.hand_extent()
        band = HandBand(CLEARANCE + float(ext.pads[1][1]), float(max(-ext.pads[0][0], ext.pads[1][0])))
        return band, float(ext.pads[1][2])

    def _leaving_room(
        self,
        obj: str,
        carry: Carry,
        held: str,
        target: PlaceTarget,
        free: list[Placement],
        ref: Refinement,
    ) -> list[Placement]:
        """The sampled spots of a table area (in their packing order, spread out), those after which
        the objects the goal still puts on it fit too (:func:`~kinotamp.motion.layout.leaves_room`,
        or cannot say) first; the others after them, since the arrangement does not know what the
        arm reaches or what will have left the table by then. Only where ``obj`` itself is one the goal
        puts there: the others standing on a table are on their way elsewhere, and so is an object
        put down for now, so the arrangement is among the goal's own. The table's edges hold an
        object as the sampler does, with no clearance beyond them."""
        if obj not in target.incoming:
            return free
        band, reach = self._hand_band()
        future = future_footprints(self.world, target, obj, reach)
        if not future:
            return free
        edged = replace(target, half=(target.half[0] + target.clearance, target.half[1] + target.clearance))
        layout = layout_of(self.world, edged, obj, band, only=target.incoming)
        size = self.world.object_size(obj)
        kept: list[Placement] = []
        crowding: list[Placement] = []
        for pl in free:
            hand_yaw = heading(pl.tcp.rot) if held == "top" else hand_heading(pl.tcp.rot)
            ex, ey, close_x, tips = held_footprint(size, carry.tcp_T_obj, hand_yaw, target, held, reach)
            x, y = target.local(float(pl.obj_pose.pos[0]), float(pl.obj_pose.pos[1]))
            slot = Slot(x, y, Footprint(ex, ey, close_x, float(size[2]), tips))
            room = leaves_room(layout, slot, future, layout.budget // 10)
            (crowding if room is False else kept).append(pl)
        ref.params["layout"] = {
            "incoming": [n for n in target.incoming if n != obj and n not in layout.names],
            "standing_names": list(layout.names),
            "slots": len(kept),
            "sampled": len(free),
        }
        return kept + crowding

    def _slotted_samples(
        self,
        obj: str,
        carry: Carry,
        hand_yaw: float,
        held: str,
        target: PlaceTarget,
        rng: np.random.Generator,
        ref: Refinement,
        blocked: Counter,
    ) -> list[tuple[Pose, Pose, dict]] | None:
        """Spots for ``obj`` on a target the goal puts other objects on too, each one that leaves
        them room (:mod:`kinotamp.motion.layout`), nearest a corner first; None when the target
        has no such objects or the arrangement is not known (then each spot is sampled on its own).
        ``ref.params["layout"]`` says what the arrangement found."""
        if not target.incoming or target.kind != "region":  # a table area keeps its own order
            return None
        band, reach = self._hand_band()
        roomy = replace(target, clearance=max(target.clearance, SLOT_CLEARANCE))
        layout = layout_of(self.world, roomy, obj, band)
        future = future_footprints(self.world, target, obj, reach)
        if not future:
            return None
        size = self.world.object_size(obj)
        yaws = sorted(
            place_headings(carry.tcp_T_obj, hand_yaw, target, held), key=lambda a: abs(a - hand_yaw)
        )
        options: dict[Footprint, float] = {}
        for a in yaws:
            ex, ey, close_x, tips = held_footprint(size, carry.tcp_T_obj, a, target, held, reach)
            options.setdefault(Footprint(ex, ey, close_x, float(size[2]), tips), a)
        slots = plan_slots(layout, list(options), future, most=self.config.goal_samples)
        ref.params["layout"] = {
            "incoming": [n for n in target.incoming if n != obj and n not in layout.names],
            "standing_names": list(layout.names),
            "slots": None if slots is None else len(slots),
        }
        if slots is None:
            return None
        return self._slot_placements(obj, carry, target, slots, options, held, rng, blocked)

    def _slot_placements(
        self,
        obj: str,
        carry: Carry,
        target: PlaceTarget,
        slots: list[Slot],
        options: dict[Footprint, float],
        held: str,
        rng: np.random.Generator,
        blocked: Counter,
    ) -> list[tuple[Pose, Pose, dict]]:
        """Placements at ``slots`` (a few millimetres of jitter each), the ones with room."""
        c, w = self.config, self.world
        size = w.object_size(obj)
        out = []
        for slot in slots:
            x, y = target.world(slot.x, slot.y)
            window = replace(
                target,
                center=(x, y),
                half=(slot.foot.sx / 2 + SLOT_JITTER, slot.foot.sy / 2 + SLOT_JITTER),
                reach=None,
            )
            for _ in range(3):
                pl = sample_placement(
                    obj,
                    size,
                    carry.tcp_T_obj,
                    options[slot.foot],
                    window,
                    rng,
                    retreat=c.retreat,
                    hand=held,
                    yaw=options[slot.foot],
                    yaw_jitter=0.01,
                )
                if pl is None:
                    continue
                hit = self.checker.object_contact(
                    obj, pl.obj_pose, target.clearance - 0.003, allow=(target.support_geom,)
                )
                if hit is not None:
                    blocked[hit.b] += 1
                    continue
                out.append((pl.tcp, pl.preplace, {"placement": replace(pl, target=target)}))
                break
        return out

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
        caps = self._carry_caps(obj, self.carried(obj).tcp_T_obj, ref)
        ref.segments = [
            Segment("transfer", self._timed(path, caps=caps), 0.0, obj),
            Segment("descend", self._timed(np.stack([q_pre, q_place]), slow=True, caps=caps), 0.0, obj),
            Segment("release", hold(q_place, c.close_time, dt), opening),
            Segment("retreat", self._timed(np.stack([q_place, q_pre]), slow=True), opening),
            Segment("settle", hold(q_pre, c.settle_time, dt), opening),
        ]
        ref.segments = [s.as_written() for s in ref.segments]  # what solution.json will hold
        ref.motion_cost = path_length(path) + 2 * path_length(np.stack([q_pre, q_place]))
        clock.lap("timing")
        log = run(self.world, ref.segments, Watch(obj, place_support=target.support_geom))
        ref.sim_seconds = log.sim_seconds
        ref.margins = log.margins()
        ref.violation = check_place(self.world, log, obj, target.name)
        clock.lap("simulation")


def _full_target(got: Violation, obj: str, target: PlaceTarget, ref: Refinement) -> Violation:
    """A place's failure on a target with no arrangement left for what the goal still puts there,
    said as such: what stands there, and what would not fit."""
    lay = ref.params.get("layout")
    if not lay or lay.get("slots") != 0:
        return got
    coming = ", ".join(lay["incoming"])
    if lay.get("sampled"):
        head = (
            f"each of the {lay['sampled']} free spots sampled for {obj} on {target.name} would leave no "
            f"room for {coming}, which the goal puts there too (the open hand included)"
        )
    elif lay["standing_names"]:
        head = (
            f"{target.name} is full for {obj} after {', '.join(lay['standing_names'])}: no arrangement "
            f"leaves room for {obj} and {coming} (the open hand included)"
        )
    else:
        head = (
            f"{target.name} cannot hold {obj} and {coming} together, as the goal asks: no arrangement "
            "of them leaves room for the open hand"
        )
    return Violation(got.kind, f"{head}; {got.detail}", (obj, target.name, *lay["standing_names"]))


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
