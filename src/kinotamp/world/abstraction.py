"""Geometric tests that turn a continuous world state into facts, with documented tolerances.

These tests know nothing of PDDL: a domain's binding (``kinotamp.domains.<d>.binding``) maps its
predicate names onto them.

Tolerances:

- ``Z_TOL`` = 1 cm: an object *rests on* a surface when its bottom face is within 1 cm of the
  surface's top and it is not tilted by more than ``TILT_TOL`` = 0.2 rad (about 11 degrees);
- ``XY_MARGIN`` = 0 cm: its centre lies inside the supporting face (object, region or table);
- an object is *held* when both finger pads touch it;
- an object is *in a drawer* when it stands upright on the drawer's floor (bottom within
  ``Z_TOL``) with its centre inside the drawer's walls at the drawer's joint value now; a drawer is
  *open* when its slide joint is at least its ``open_at``, *closed* when at most its ``closed_at``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Protocol

from kinotamp.model.atoms import Atom
from kinotamp.world.mujoco_world import World

__all__ = [
    "Z_TOL",
    "TILT_TOL",
    "XY_MARGIN",
    "bottom_z",
    "top_z",
    "rests_on_object",
    "rests_on_table",
    "rests_in_region",
    "rests_in_drawer",
    "in_drawer",
    "drawer_open",
    "drawer_closed",
    "held_objects",
    "world_yaw",
    "disagreement",
    "Binding",
    "consistent",
]

Z_TOL = 0.01
TILT_TOL = 0.2
XY_MARGIN = 0.0


def bottom_z(world: World, name: str) -> float:
    """The height of object ``name``'s bottom face."""
    pos, _ = world.object_pose(name)
    return float(pos[2] - world.object_size(name)[2] / 2)


def top_z(world: World, name: str) -> float:
    """The height of object ``name``'s top face."""
    pos, _ = world.object_pose(name)
    return float(pos[2] + world.object_size(name)[2] / 2)


def _upright(world: World, name: str) -> bool:
    return world.tilt(name) <= TILT_TOL


def held_objects(world: World) -> list[str]:
    """The objects the gripper holds."""
    return world.held_objects()


def rests_on_object(world: World, a: str, b: str, held: Iterable[str] = ()) -> bool:
    """``a`` stands on top of ``b``: bottom on b's top face, centre over b's face, upright."""
    if a == b or a in held or not _upright(world, a):
        return False
    if abs(bottom_z(world, a) - top_z(world, b)) > Z_TOL:
        return False
    pa, _ = world.object_pose(a)
    pb, _ = world.object_pose(b)
    half = world.object_size(b)[:2] / 2 - XY_MARGIN
    # the centre of a, expressed in b's yaw frame, lies inside b's top face
    yaw = world_yaw(world, b)
    dx, dy = pa[0] - pb[0], pa[1] - pb[1]
    lx = math.cos(yaw) * dx + math.sin(yaw) * dy
    ly = -math.sin(yaw) * dx + math.cos(yaw) * dy
    return abs(lx) <= half[0] and abs(ly) <= half[1]


def world_yaw(world: World, name: str) -> float:
    """Object ``name``'s rotation about the world's z axis, in radians."""
    _, q = world.object_pose(name)
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def rests_on_table(world: World, a: str, held: Iterable[str] = ()) -> bool:
    """``a`` stands on the bare table top (not on a region slab, not on another object)."""
    if a in held or not _upright(world, a):
        return False
    if abs(bottom_z(world, a) - world.scene.table_top) > Z_TOL:
        return False
    pos, _ = world.object_pose(a)
    if any(r.contains(float(pos[0]), float(pos[1])) for r in world.scene.regions):
        return False  # it stands on a region's slab, not on the bare table
    t = world.scene.table
    return abs(pos[0] - t.pos[0]) <= t.size[0] / 2 and abs(pos[1] - t.pos[1]) <= t.size[1] / 2


def rests_in_region(world: World, a: str, region: str, held: Iterable[str] = ()) -> bool:
    """``a`` stands on the region's slab with its centre inside the region."""
    if a in held or not _upright(world, a):
        return False
    r = world.scene.region(region)
    if abs(bottom_z(world, a) - (world.scene.table_top + r.height)) > Z_TOL:
        return False
    pos, _ = world.object_pose(a)
    return r.contains(float(pos[0]), float(pos[1]), XY_MARGIN)


def rests_in_drawer(world: World, a: str, drawer: str, held: Iterable[str] = ()) -> bool:
    """``a`` stands on the drawer's floor, its centre inside the drawer's walls where it is now."""
    if a in held or not _upright(world, a):
        return False
    d = world.scene.drawer(drawer)
    q = world.drawer_q(drawer)
    if abs(bottom_z(world, a) - d.area(world.scene.table_top, q).top) > Z_TOL:
        return False
    pos, _ = world.object_pose(a)
    return d.contains(float(pos[0]), float(pos[1]), q)


def in_drawer(world: World, drawer: str) -> list[str]:
    """The objects standing in the drawer now (what rides along when it moves)."""
    held = world.held_objects()
    return [n for n in world.object_names if rests_in_drawer(world, n, drawer, held)]


def drawer_open(world: World, drawer: str) -> bool:
    """The drawer is out by at least its ``open_at``."""
    return world.drawer_q(drawer) >= world.scene.drawer(drawer).open_at


def drawer_closed(world: World, drawer: str) -> bool:
    """The drawer is in to within its ``closed_at``."""
    return world.drawer_q(drawer) <= world.scene.drawer(drawer).closed_at


def disagreement(observed: Iterable[str], symbolic: Iterable[str], predicates: Iterable[str]) -> list[str]:
    """Atoms of the given predicates on which the world and the symbolic state differ.

    ``+atom``: true in the world, false in the symbolic state; ``-atom``: the other way round.
    Empty when the two agree.
    """
    preds = set(predicates)

    def keep(a: str) -> bool:
        return Atom.parse(a).pred in preds

    obs = {a for a in observed if keep(a)}
    sym = {a for a in symbolic if keep(a)}
    return sorted(f"+{a}" for a in obs - sym) + sorted(f"-{a}" for a in sym - obs)


class Binding(Protocol):
    """What a domain's binding module provides (see ``kinotamp.domains.<d>.binding``)."""

    @property
    def GEOMETRIC(self) -> tuple[str, ...]:  # noqa: N802 (a constant of the binding, read-only)
        """The predicates that `abstract` decides from the world (those :func:`consistent` compares)."""
        ...

    def abstract(self, world: World) -> frozenset[str]:
        """The geometric atoms that hold in ``world``."""


def consistent(world: World, state: Iterable[str], binding: Binding) -> list[str]:
    """The geometric atoms on which ``world`` and the symbolic ``state`` disagree (empty: consistent)."""
    return disagreement(binding.abstract(world), state, binding.GEOMETRIC)
