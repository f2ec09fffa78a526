"""Collision checking of robot configurations on a scratch copy of the world.

A :class:`CollisionChecker` compiles its own copy of the scene's model with collision bits of its
own, so MuJoCo's broad and narrow phase generate only the pairs that matter and any generated
contact means "in collision" (after the allowed pairs a query names):

====================  =======  ==============================
geoms                 contype  collide with
====================  =======  ==============================
world (table, fixtures, regions, the robot's fixed parts)   W      arm, hand, carried
free objects          OB       arm, hand, carried
arm links             A|S      world, objects, carried, self
hand (palm, fingers)  H|S      world, objects, self
the carried object    C        world, objects, arm
====================  =======  ==============================

Every robot geom carries a margin of ``ROBOT_MARGIN`` (3 mm): a configuration is valid when the
robot keeps that far from everything, so a path checked at a fine joint step does not graze an
obstacle between two checked states.

Self-collision: every pair of robot bodies is checked except those that touch by construction
(:func:`kinotamp.world.robots.self_collision_excludes`; the simulation excludes the same pairs).

The simulated world is never touched: :meth:`CollisionChecker.sync` copies the world's object
poses into the checker's own ``MjData``; queries then set the arm (and a carried object, moved
along with the tool frame) there.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from kinotamp.geometry import Pose, quat_to_mat
from kinotamp.world.mujoco_world import World, build_spec

__all__ = ["Carry", "Contact", "CollisionChecker", "CARRY_MARGIN", "segment_states"]

W, OB, A, H, C, S, P = 1, 2, 4, 8, 16, 32, 64  # P: an object probed alone, robot ignored
CARRY_MARGIN = 0.003  # a carried object is inflated by 3 mm
ROBOT_MARGIN = 0.003  # the arm and hand must stay 3 mm clear of everything


@dataclass(frozen=True, slots=True)
class Carry:
    """An object carried in the hand: its pose in the tool frame, and how far the fingers are open."""

    name: str
    tcp_T_obj: Pose
    opening: float
    margin: float = CARRY_MARGIN  # how far the carried object keeps from everything


@dataclass(frozen=True, slots=True)
class Contact:
    """The first offending contact of a configuration, by body or geom names."""

    a: str
    b: str
    depth: float

    def __str__(self) -> str:
        if self.depth < 0:
            return f"{self.a} comes within {-self.depth * 1000:.1f} mm of {self.b}"
        return f"{self.a} touches {self.b} ({self.depth * 1000:.1f} mm deep)"


class CollisionChecker:
    """Is a joint configuration of the arm free of collisions in a world's current state?"""

    def __init__(self, world: World) -> None:
        self.world = world
        spec, _ = build_spec(world.scene)
        hand_bodies = _subtree(spec.body(world.robot.hand_body))
        moving_bodies = _subtree(spec.body(world.robot.moving_root))
        object_bodies = set(world.object_names)
        for g in spec.geoms:
            body = g.parent.name
            if body in object_bodies:
                g.contype, g.conaffinity = OB, A | H | C
            elif body in hand_bodies:
                g.contype, g.conaffinity, g.margin = H | S, W | OB | S, ROBOT_MARGIN
            elif body in moving_bodies:
                g.contype, g.conaffinity, g.margin = A | S, W | OB | C | S, ROBOT_MARGIN
            elif g.contype == 0:  # a region marked on the table: nothing collides with it
                continue
            else:  # table, regions, fixtures, floor, and the robot's fixed parts
                g.contype, g.conaffinity = W, A | H | C
        # the pairs that touch by construction come excluded from the world's own build
        self.model = spec.compile()
        # never stepped, so nothing would sleep; off all the same, so that every pair is checked
        self.model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        self.data = mujoco.MjData(self.model)
        m = self.model
        if m.nq != world.model.nq:  # pragma: no cover - the two builds share one builder
            raise RuntimeError("collision model does not mirror the world model")
        # geom ids differ from the world's (the world discards the robot's non-colliding parts)
        # every geom of each object (a mesh of several parts has one a part)
        self.object_geoms = {n: np.flatnonzero(m.geom_bodyid == m.body(n).id) for n in world.object_names}
        self._changed: list[int] = []  # object geoms whose bits the current query changed
        self._allowed: frozenset[frozenset[int]] = frozenset()
        self.checks = 0
        self._carry: Carry | None = None
        self.sync()

    # -- state --------------------------------------------------------------------------------

    def sync(self, qpos: np.ndarray | None = None) -> None:
        """Take the object poses (and everything else) from the world, or from ``qpos``."""
        self.data.qpos[:] = self.world.data.qpos if qpos is None else qpos

    def _set_bits(self, g: int, contype: int, conaffinity: int, margin: float) -> None:
        """Change a free object's collision bits. MuJoCo's broad phase filters body pairs by
        per-body bits compiled from the geoms', so the body's bits must change too."""
        m = self.model
        m.geom_contype[g], m.geom_conaffinity[g], m.geom_margin[g] = contype, conaffinity, margin
        b = m.geom_bodyid[g]
        m.body_contype[b], m.body_conaffinity[b] = contype, conaffinity
        m.body_margin[b] = margin

    def name_of(self, geom: int) -> str:
        """A readable name of geom ``geom``: its own, or its body's."""
        m = self.model
        g = m.geom(geom)
        if g.name:
            return g.name
        return m.body(m.geom_bodyid[geom]).name

    def nearest_point(self, name: str, point: np.ndarray, other_than: str = "") -> np.ndarray | None:
        """The point nearest ``point`` of the thing named ``name`` as a contact names it (a geom,
        else a body's geoms), from their bounding boxes in their own frames, where the checker
        last posed them; None for a part of the robot or of the body ``other_than``, or a name
        not in the model."""
        m, d = self.model, self.data
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid >= 0:
            geoms = [gid]
        else:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            geoms = [] if bid < 0 else [int(g) for g in np.flatnonzero(m.geom_bodyid == bid)]
        best = None
        for g in geoms:
            if m.geom_contype[g] & (A | H) or m.body(m.geom_bodyid[g]).name == other_than:
                return None  # the arm, the hand, or the body left out
            rot, box = d.geom_xmat[g].reshape(3, 3), m.geom_aabb[g]  # centre, half sizes (own frame)
            local = np.clip(rot.T @ (point - d.geom_xpos[g]), box[:3] - box[3:], box[:3] + box[3:])
            near = d.geom_xpos[g] + rot @ local
            if best is None or np.linalg.norm(near - point) < np.linalg.norm(best - point):
                best = near
        return best

    def geom_id(self, name: str) -> int:
        """The id of the geom named ``name``."""
        return self.model.geom(name).id

    def geom_ids(self, name: str) -> list[int]:
        """The geoms of the object ``name`` (all its parts), or the one geom of that name."""
        if name in self.object_geoms:
            return [int(g) for g in self.object_geoms[name]]
        return [self.geom_id(name)]

    # -- queries ------------------------------------------------------------------------------

    def set_query(
        self,
        carry: Carry | None = None,
        opening: float | None = None,
        allow: tuple[tuple[str, str], ...] = (),
        clear: tuple[str, float] | None = None,
    ) -> None:
        """Fix what the next :meth:`contact` calls assume: the carried object, the finger opening,
        pairs of geoms allowed to touch (e.g. a lifted object and its support) and a free object
        the robot must keep a larger distance from (``clear``: its name and the distance, m)."""
        m = self.model
        for g in self._changed:  # back to a plain free object
            self._set_bits(g, OB, A | H | C, 0.0)
        self._changed = []
        if clear is not None:
            for g in self.geom_ids(clear[0]):
                self._set_bits(g, OB, A | H | C, clear[1])
                self._changed.append(g)
        self._carry = carry
        if carry is not None:
            geoms = self.geom_ids(carry.name)
            for g in geoms:
                self._set_bits(g, C, W | OB | A, carry.margin)
                self._changed.append(g)
            opening = carry.opening
            # the carried body's frames in the tool frame: each query sets their world poses
            # straight from the tool frame's, with no second kinematics pass (the broad phase
            # reads the body's inertial frame, the narrow phase the geoms')
            d, b, t = self.data, int(m.geom_bodyid[geoms[0]]), carry.tcp_T_obj
            inertial = t @ Pose(m.body_ipos[b].copy(), quat_to_mat(m.body_iquat[b]))
            frames = [(d.xpos, d.xmat, b, t.pos, t.rot), (d.xipos, d.ximat, b, inertial.pos, inertial.rot)]
            for g in geoms:
                geom = t @ Pose(m.geom_pos[g].copy(), quat_to_mat(m.geom_quat[g]))
                frames.append((d.geom_xpos, d.geom_xmat, g, geom.pos, geom.rot))
            self._carried_frames = tuple(frames)
        if opening is None:
            opening = float(m.actuator_ctrlrange[self.world.grip_act][1])
        self.data.qpos[self.world.finger_qpos] = opening
        self._allowed = frozenset(
            frozenset((ga, gb)) for a, b in allow for ga in self.geom_ids(a) for gb in self.geom_ids(b)
        )

    def contact(self, q: npt.ArrayLike) -> Contact | None:
        """The first offending contact at arm configuration ``q``, or None when it is free."""
        m, d, w = self.model, self.data, self.world
        self.checks += 1
        d.qpos[w.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        if self._carry is not None:
            r, p = d.site_xmat[w.tcp].reshape(3, 3), d.site_xpos[w.tcp]
            for pos, mat, i, fp, fr in self._carried_frames:
                pos[i], mat[i] = p + r @ fp, (r @ fr).ravel()
        mujoco.mj_collision(m, d)
        for i in range(d.ncon):
            c = d.contact[i]
            if self._allowed and frozenset((int(c.geom1), int(c.geom2))) in self._allowed:
                continue
            return Contact(self.name_of(c.geom1), self.name_of(c.geom2), float(-c.dist))
        return None

    def valid(self, q: npt.ArrayLike) -> bool:
        """True when the arm at ``q`` touches nothing it must not."""
        return self.contact(q) is None

    def segment_contact(
        self, q0: npt.ArrayLike, q1: npt.ArrayLike, resolution: float = 0.01
    ) -> Contact | None:
        """The first offending contact on the straight joint-space segment q0 -> q1, checked at
        steps of at most ``resolution`` radians per joint (both ends included)."""
        for q in segment_states(q0, q1, resolution):
            hit = self.contact(q)
            if hit is not None:
                return hit
        return None

    def path_contact(self, path: np.ndarray, resolution: float = 0.01) -> Contact | None:
        """The first contact along ``path`` (checked every ``resolution`` rad); None when it is free."""
        for a, b in zip(path[:-1], path[1:]):
            hit = self.segment_contact(a, b, resolution)
            if hit is not None:
                return hit
        return None

    def object_contact(
        self, name: str, pose: Pose, clearance: float = 0.0, allow: tuple[str, ...] = ()
    ) -> Contact | None:
        """Would the free object ``name`` at ``pose`` touch another object or a fixture (within
        ``clearance``)? The robot is left where it is and ignored; ``allow`` names geoms it may touch."""
        for other, dist in self._object_contacts(name, pose, clearance, allow):
            return Contact(name, self.name_of(other), float(clearance - dist))
        return None

    def object_clearance(self, name: str, pose: Pose, upto: float, allow: tuple[str, ...] = ()) -> float:
        """How far the free object ``name`` at ``pose`` is from the nearest other object or
        fixture (the robot ignored, ``allow``'s geoms too), up to ``upto``; negative when it
        penetrates one."""
        return min((dist for _, dist in self._object_contacts(name, pose, upto, allow)), default=upto)

    def _object_contacts(
        self, name: str, pose: Pose, clearance: float, allow: tuple[str, ...]
    ) -> list[tuple[int, float]]:
        """The geoms that the free object ``name`` at ``pose`` comes within ``clearance`` of (other
        than ``allow``'s), with their distances, in MuJoCo's contact order."""
        m, d, w = self.model, self.data, self.world
        geoms = self.geom_ids(name)
        a = w.object_qpos[name]
        saved = d.qpos[a : a + 7].copy()
        bits = [(g, m.geom_contype[g], m.geom_conaffinity[g], m.geom_margin[g]) for g in geoms]
        for g in geoms:
            self._set_bits(g, P, W | OB, clearance)
        try:
            d.qpos[a : a + 3] = pose.pos
            d.qpos[a + 3 : a + 7] = pose.quat
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            allowed = {g for x in allow for g in self.geom_ids(x)}
            mine = set(geoms)
            out = []
            for i in range(d.ncon):
                c = d.contact[i]
                if c.geom1 not in mine and c.geom2 not in mine:
                    continue
                other = int(c.geom2 if c.geom1 in mine else c.geom1)
                if other not in allowed:
                    out.append((other, float(c.dist)))
            return out
        finally:
            for g, ct, ca, mg in bits:
                self._set_bits(g, ct, ca, mg)
            d.qpos[a : a + 7] = saved


def segment_states(q0: npt.ArrayLike, q1: npt.ArrayLike, step: float) -> Iterator[np.ndarray]:
    """States along the straight joint-space segment q0 -> q1, both ends included, at most
    ``step`` radians apart per joint."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    n = max(1, math.ceil(float(np.abs(q1 - q0).max()) / step))
    for i in range(n + 1):
        yield q0 + (q1 - q0) * (i / n)


def _subtree(body) -> set[str]:
    out = {body.name}
    for c in body.bodies:
        out |= _subtree(c)
    return out
