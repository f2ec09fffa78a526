"""Placement poses: where a carried object is put down, and where the hand must be to put it there.

A :class:`PlaceTarget` is a rectangle of a supporting surface: a table area, a region (sink,
stove) or the top face of another object. A placement draws the object's centre uniformly inside
the rectangle (shrunk so the object's footprint stays on it), and a roll of the hand about the
vertical drawn at random among those that square the object with the rectangle (the four
quarter turns within 90 degrees of the hand's heading, plus a small random jitter), so objects
pack neatly on a crowded stove and stack squarely. The object keeps its pose in the hand, so its
pose at release follows from the hand's, lowered until its lowest corner is ``gap`` above the
surface. :func:`packing_order` sorts sampled spots corner-first, so free room on a crowded region
stays in one piece, or farthest from the other objects first, so stacks on a table stay apart and
the arm can reach down between them. A target may also keep to a disk (``reach``), the part of a
table that an arm reaches from above even when a tower has grown on the spot; there "spread" takes,
among the spots with room enough, the farthest from the arm first, so that a tower does not stand
between the arm and the others.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from kinotamp.geometry import Pose, rot_z

if TYPE_CHECKING:
    from kinotamp.world.mujoco_world import World
    from kinotamp.world.scene import SupportArea

__all__ = [
    "PlaceTarget",
    "Placement",
    "sample_placement",
    "half_turn_placement",
    "place_headings",
    "held_footprint",
    "turned_extents",
    "lowest_corner",
    "packing_order",
    "heading",
    "hand_pose_kind",
    "hand_heading",
    "support_area_target",
    "container_target",
    "drawer_target",
    "shelf_target",
]


@dataclass(frozen=True, slots=True)
class PlaceTarget:
    """A supporting rectangle: centre (x, y), half-extents, yaw, height of the surface, and the
    geom it belongs to (which the placed object may touch)."""

    kind: str  # "area", "region" or "object"
    name: str  # the region, object or area name
    support_geom: str
    center: tuple[float, float]
    half: tuple[float, float]
    yaw: float
    top: float
    clearance: float = 0.01  # m of free room kept around the placed object
    pack: str = (
        "none"  # order of the sampled spots: "corner" first (a crowded stove), "spread" out, or "none"
    )
    # (x, y, r): the placed object's centre also stays within r of (x, y), the part of the
    # rectangle an arm reaches; None: the whole rectangle
    reach: tuple[float, float, float] | None = None
    # the other objects the goal puts here: a spot is taken only where they still fit
    # (kinotamp.motion.layout); empty: each spot on its own
    incoming: tuple[str, ...] = ()
    wall: float = 0.0  # how high the walls stand above the surface (a container's), m

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (x, y) lies on the rectangle."""
        lx, ly = self.local(x, y)
        return abs(lx) <= self.half[0] and abs(ly) <= self.half[1]

    def local(self, x: float, y: float) -> tuple[float, float]:
        """World (x, y) in the rectangle's frame (its centre the origin, its edges the axes)."""
        dx, dy = x - self.center[0], y - self.center[1]
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * dx + s * dy, -s * dx + c * dy

    def world(self, x: float, y: float) -> tuple[float, float]:
        """A point (x, y) of the rectangle's frame in the world (the inverse of :meth:`local`)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.center[0] + c * x - s * y, self.center[1] + s * x + c * y


def turned_extents(sx: float, sy: float, yaw: float) -> tuple[float, float]:
    """Full extents along a frame's axes of a box ``sx`` x ``sy`` turned by ``yaw`` in that frame."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return c * sx + s * sy, s * sx + c * sy


@dataclass(frozen=True, slots=True)
class Placement:
    """Putting the carried ``obj`` down on ``target``: the object's pose at release, and the tool
    frame there and before it (``preplace``, above)."""

    obj: str
    target: PlaceTarget
    obj_pose: Pose  # at release
    tcp: Pose
    preplace: Pose

    def to_dict(self) -> dict:
        """The placement as JSON-ready data: object, target, object pose, tool frame, pre-place."""
        return {
            "object": self.obj,
            "on": self.target.name,
            "object_pose": self.obj_pose.to_dict(),
            "tcp": self.tcp.to_dict(),
            "preplace": self.preplace.to_dict(),
        }


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def heading(rot: np.ndarray) -> float:
    """The heading (yaw) of a frame's x axis about the world's vertical."""
    return math.atan2(rot[1, 0], rot[0, 0])


# The hand's orientation at heading 0: pointing down (a top grasp), or horizontal along +x with its
# x axis up (a side grasp).
HAND_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
HAND_SIDE = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


LEVEL_TILT = 0.1  # rad: an object the canonical hand would hold tilted by more is levelled


def level_hand(down: np.ndarray, tcp_T_obj: Pose) -> np.ndarray:
    """The hand rotation ``down`` turned so that the object it holds at ``tcp_T_obj`` (its pose in
    the tool frame) stands upright, where ``down`` would hold it tilted by more than
    :data:`LEVEL_TILT` (a bowl held by its sloping rim, the hand tilted with the wall); ``down``
    itself otherwise (a small tilt in the hand, which the object settles off on its own)."""
    up = (down @ tcp_T_obj.rot)[:, 2]  # the object's z axis in the world with the hand at ``down``
    tilt = math.acos(max(-1.0, min(1.0, float(up[2]))))
    if tilt <= LEVEL_TILT:
        return down
    axis = np.cross(up, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    turn = np.eye(3) + math.sin(tilt) * k + (1 - math.cos(tilt)) * (k @ k)  # Rodrigues: up onto z
    return turn @ down


def hand_pose_kind(rot: np.ndarray) -> str:
    """'side' when the hand's approach axis is closer to horizontal than to vertical, else 'top'."""
    return "side" if abs(float(rot[2, 2])) < math.sqrt(0.5) else "top"


def hand_heading(rot: np.ndarray) -> float:
    """The heading :func:`sample_placement` expects for a hand at ``rot``."""
    if hand_pose_kind(rot) == "top":
        return heading(rot)
    return math.atan2(rot[1, 2], rot[0, 2])


ROOM_ENOUGH = 0.18  # m from the nearest other object beyond which "spread" prefers spots far from the arm
ROOM_TIGHT = 0.14  # m: still room for the fingers between two 8 cm blocks; far from the arm again first


def packing_order(placements: list[Placement], others: Iterable[npt.ArrayLike] = ()) -> list[Placement]:
    """The sampled spots in the target's packing order (ties keep the sampled order).

    ``others``: (x, y) of the objects already standing around, for ``pack="spread"``."""
    around = [np.asarray(o, float)[:2] for o in others]

    def key(p: Placement) -> tuple[float, float]:
        t = p.target
        if t.kind == "object" or t.pack == "none":
            return 0.0, 0.0
        xy = p.obj_pose.pos[:2]
        if t.pack == "spread":
            room = min((float(np.linalg.norm(xy - o)) for o in around), default=math.inf)
            if t.reach is None:
                return -room, 0.0
            # with room enough, the farther from the arm the better: a tower near the arm's base
            # stands between the arm and everything behind it. On a crowded table (less room than
            # that) still the farther the better among the spots with room to grasp between, so
            # the band in front of the arm stays free as long as there is room elsewhere
            far = -math.dist(xy, t.reach[:2])
            if room >= ROOM_ENOUGH:
                return -ROOM_ENOUGH, far
            if room >= ROOM_TIGHT:
                return -ROOM_TIGHT, far
            return -room, far
        dx, dy = xy[0] - t.center[0], xy[1] - t.center[1]
        c, s = math.cos(t.yaw), math.sin(t.yaw)
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return math.hypot(t.half[0] - abs(lx), t.half[1] - abs(ly)), 0.0

    return sorted(placements, key=key)


def lowest_corner(pose: Pose, size: npt.ArrayLike) -> float:
    """z of the lowest corner of a box of ``size`` (3,) at ``pose``."""
    half = np.asarray(size, float) / 2
    return float(pose.pos[2] - np.abs(pose.rot[2, :]) @ half)


def sample_placement(
    obj: str,
    size: npt.ArrayLike,
    tcp_T_obj: Pose,
    hand_yaw: float,
    target: PlaceTarget,
    rng: np.random.Generator,
    gap: float = 0.004,
    retreat: float = 0.06,
    jitter: float = 0.0,
    yaw_jitter: float = 0.05,
    hand: str = "top",
    yaw: float | None = None,
) -> Placement | None:
    """One random placement of the carried ``obj`` on ``target``; None when it cannot fit.

    ``jitter``: for a target that is an object's top, how far (m) the centre may stray from the
    middle; 0 uses the whole face less the object's footprint. ``hand``: how the object is held,
    "top" (the hand points down; ``hand_yaw`` is the heading of its x axis) or "side" (the hand is
    horizontal with its x axis up; ``hand_yaw`` is the heading of its approach axis, see
    :func:`hand_heading`); ``yaw``: one of :func:`place_headings` to use (default: one at random)."""
    size = np.asarray(size, float)
    down = level_hand(HAND_DOWN if hand == "top" else HAND_SIDE, tcp_T_obj)
    offset = heading((Pose(np.zeros(3), down) @ tcp_T_obj).rot)
    if yaw is None:
        options = place_headings(tcp_T_obj, hand_yaw, target, hand)
        yaw = float(options[int(rng.integers(len(options)))])
    yaw = yaw + rng.uniform(-yaw_jitter, yaw_jitter)
    obj_yaw = yaw + offset - target.yaw
    ex, ey = turned_extents(size[0], size[1], obj_yaw)
    fx, fy = ex / 2, ey / 2  # footprint half-extents in the target's frame
    if target.kind == "object":
        hx = hy = jitter
    else:
        hx, hy = target.half[0] - fx, target.half[1] - fy
        if hx < 0 or hy < 0:
            return None
    u = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy)])
    c, s = math.cos(target.yaw), math.sin(target.yaw)
    xy = np.array(target.center) + np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
    if target.reach is not None and math.dist(xy, target.reach[:2]) > target.reach[2]:
        return None
    tcp_rot = rot_z(yaw) @ down
    # object pose for a hand at the origin with that rotation, then shift to the sampled spot
    obj0 = Pose(np.zeros(3), tcp_rot) @ tcp_T_obj
    shift = np.array([xy[0] - obj0.pos[0], xy[1] - obj0.pos[1], target.top + gap - lowest_corner(obj0, size)])
    obj_pose = Pose(obj0.pos + shift, obj0.rot)
    tcp = Pose(shift, tcp_rot)
    pre = tcp.translated([0.0, 0.0, retreat])
    return Placement(obj, target, obj_pose, tcp, pre)


def half_turn_placement(pl: Placement) -> Placement:
    """The same placement with the object (and the hand holding it) turned half a turn about the
    vertical through the object's centre: a box's or a cylinder's footprint is the same, the
    wrist stands half a turn apart."""
    turn = rot_z(math.pi)
    c = pl.obj_pose.pos

    def about(p: Pose) -> Pose:
        return Pose(c + turn @ (p.pos - c), turn @ p.rot)

    return Placement(pl.obj, pl.target, about(pl.obj_pose), about(pl.tcp), about(pl.preplace))


def place_headings(tcp_T_obj: Pose, hand_yaw: float, target: PlaceTarget, hand: str = "top") -> list[float]:
    """The hand headings that put the carried object down squared with ``target`` (the quarter
    turns within 90 degrees of the hand's heading ``hand_yaw``; see :func:`sample_placement`)."""
    down = HAND_DOWN if hand == "top" else HAND_SIDE
    # the object's heading for a hand heading of 0, then the hand headings that square it up
    offset = heading((Pose(np.zeros(3), down) @ tcp_T_obj).rot)
    return [
        a
        for a in (target.yaw + k * math.pi / 2 - offset for k in range(-4, 5))
        if abs(_wrap(a - hand_yaw)) <= math.pi / 2 + 1e-9
    ]


def held_footprint(
    size: npt.ArrayLike, tcp_T_obj: Pose, yaw: float, target: PlaceTarget, hand: str, pad_reach: float
) -> tuple[float, float, bool, float]:
    """The carried object put down with the hand at heading ``yaw``: its full extents along the
    target's axes, whether the hand closes along the target's x axis, and how high above the
    surface the pads' tips are then (0 for a side hold, whose pads come in from the side)."""
    size = np.asarray(size, float)
    down = HAND_DOWN if hand == "top" else HAND_SIDE
    tcp_rot = rot_z(yaw) @ down
    obj = Pose(np.zeros(3), tcp_rot) @ tcp_T_obj
    rel = yaw + heading((Pose(np.zeros(3), down) @ tcp_T_obj).rot) - target.yaw
    ex, ey = turned_extents(size[0], size[1], rel)
    closing = rot_z(-target.yaw) @ tcp_rot[:, 1]
    tips = max(0.0, -pad_reach - lowest_corner(obj, size)) if hand == "top" else 0.0
    return float(ex), float(ey), bool(abs(closing[0]) > abs(closing[1])), float(tips)


def object_top(world: World, name: str) -> PlaceTarget:
    """The top face of the free object ``name`` as it stands now."""
    from kinotamp.world.abstraction import top_z, world_yaw

    pos, _ = world.object_pose(name)
    size = world.object_size(name)
    return PlaceTarget(
        "object",
        name,
        name,
        (float(pos[0]), float(pos[1])),
        (float(size[0] / 2), float(size[1] / 2)),
        world_yaw(world, name),
        top_z(world, name),
    )


def region_top(world: World, name: str) -> PlaceTarget:
    """A region (sink, stove) of the world's scene."""
    r = world.scene.region(name)
    return PlaceTarget(
        "region",
        name,
        name if r.height > 0 else "table",  # a marking: things stand on the table in it
        tuple(r.center),  # type: ignore[arg-type]
        (r.size[0] / 2, r.size[1] / 2),
        0.0,
        world.scene.table_top + r.height,
        clearance=r.gap,
        pack="corner",
    )


def table_area(
    world: World,
    center: tuple[float, float],
    half: tuple[float, float],
    clearance: float = 0.04,
    pack: str = "spread",
    reach: tuple[float, float, float] | None = None,
) -> PlaceTarget:
    """A rectangle of the bare table top (within ``reach``, (x, y, r), of a point when given);
    objects put there keep ``clearance`` from the others and by default go as far from them as
    the samples allow, so the arm can reach down between."""
    return PlaceTarget(
        "area",
        "table",
        "table",
        tuple(center),  # type: ignore[arg-type]
        tuple(half),  # type: ignore[arg-type]
        0.0,
        world.scene.table_top,
        clearance=clearance,
        pack=pack,
        reach=None if reach is None else tuple(reach),  # type: ignore[arg-type]
    )


def support_area_target(
    area: SupportArea, clearance: float = 0.01, pack: str = "corner", name: str = ""
) -> PlaceTarget:
    """A :class:`~kinotamp.world.scene.SupportArea` (inside a container, on a shelf board) as a place
    target: objects put there stand on ``area.support`` and stay inside the free floor."""
    return PlaceTarget(
        "region",
        name or area.support,
        area.support,
        tuple(area.center),  # type: ignore[arg-type]
        tuple(area.half),  # type: ignore[arg-type]
        0.0,
        area.top,
        clearance=clearance,
        pack=pack,
    )


def container_target(world: World, name: str, clearance: float = 0.01, pack: str = "corner") -> PlaceTarget:
    """The floor inside the walled container ``name`` of the world's scene."""
    scene = world.scene
    c = scene.container(name)
    target = support_area_target(c.area(scene.table_top), clearance, pack, name)
    return replace(target, wall=c.size[2] - c.floor)


def drawer_target(world: World, name: str, clearance: float = 0.01, pack: str = "spread") -> PlaceTarget:
    """The part of the drawer ``name``'s floor that stands out of its cabinet now (where a hand from
    above can put things), walled by the drawer's own low walls."""
    scene = world.scene
    d = scene.drawer(name)
    area = d.area(scene.table_top, world.drawer_q(name), exposed=True)
    return replace(support_area_target(area, clearance, pack, name), wall=d.wall)


def shelf_target(
    world: World, name: str, level: int, clearance: float = 0.01, pack: str = "spread"
) -> PlaceTarget:
    """Level ``level`` of the shelf ``name`` (0: the table under its lowest board)."""
    scene = world.scene
    return support_area_target(scene.shelf(name).area(scene.table_top, level), clearance, pack, name)
