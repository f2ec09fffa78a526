"""The layout checks of a scene: every box upright, on the table, resting on a support (the table,
a region's slab or another box), and no two interpenetrating; footprints compared along the edges
of both boxes, heights as they are."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from kinotamp.errors import SceneError
from kinotamp.world.scene.parts import Box, Container, Drawer, Shelf

if TYPE_CHECKING:
    from kinotamp.world.scene.description import Scene

__all__ = ["OVERLAP_TOL", "SUPPORT_TOL", "check_layout", "overlap_xy", "penetration"]

# Objects may touch (a stack) but not interpenetrate by more than this.
OVERLAP_TOL = 0.002
# An object's bottom must be within this of a support (table or another object).
SUPPORT_TOL = 0.005


def check_layout(scene: Scene) -> None:
    """Upright, on the table, resting on a support, and no two boxes interpenetrating."""
    tx, ty = scene.table.pos[0], scene.table.pos[1]
    hx, hy = scene.table.size[0] / 2, scene.table.size[1] / 2
    top = scene.table_top
    top_z = scene.table_top
    holders: tuple[Container | Shelf | Drawer, ...] = (*scene.containers, *scene.shelves, *scene.drawers)
    owner = {p.name: f.name for f in holders for p in f.parts(top_z)}
    owner |= {p.name: d.name for d in scene.drawers for p in d.drawer_parts(top_z)}
    boxes = [*scene.objects, *scene.fixtures, *scene.fixture_parts(), *scene.moving_parts()]
    _check_overlaps(scene, boxes, owner)
    for i, b in enumerate(boxes):
        n_obj, n_fix = len(scene.objects), len(scene.fixtures)
        kind = "objects" if i < n_obj else "fixtures" if i < n_obj + n_fix else "parts"
        where = scene.where(f"{kind}[{b.name}]")
        if kind == "parts":  # name the container or shelf, which the scene file holds
            group = next(
                g
                for g in ("containers", "shelves", "drawers")
                if any(c.name == owner[b.name] for c in getattr(scene, g))
            )
            where = scene.where(f"{group}[{owner[b.name]}]")
        if not b.upright:
            raise SceneError(
                f"{where}.quat: only upright boxes (a rotation about z) are supported, got {b.quat}"
            )
        fx, fy = b.footprint()
        if abs(b.pos[0] - tx) + fx > hx + 1e-9 or abs(b.pos[1] - ty) + fy > hy + 1e-9:
            raise SceneError(
                f"{where}.pos: ({b.pos[0]:.3f}, {b.pos[1]:.3f}) is outside the table "
                f"(x {tx - hx:.3f}..{tx + hx:.3f}, y {ty - hy:.3f}..{ty + hy:.3f})"
            )
        bottom = b.pos[2] - b.size[2] / 2
        if bottom < top - OVERLAP_TOL:
            raise SceneError(f"{where}.pos: bottom z={bottom:.4f} is below the table top z={top:.4f}")
        supported = (
            kind != "objects"  # a fixture is fixed where it is: built into a cabinet, or hung
            or abs(bottom - top) <= SUPPORT_TOL
            or any(
                o is not b
                and abs(bottom - (o.pos[2] + o.size[2] / 2)) <= SUPPORT_TOL
                and overlap_xy(b, o) > 0
                for o in boxes
            )
            or any(
                abs(bottom - (top + r.height)) <= SUPPORT_TOL and r.contains(b.pos[0], b.pos[1])
                for r in scene.regions
            )
        )  # on a region's slab
        if not supported:
            raise SceneError(
                f"{where}.pos: the object floats (bottom z={bottom:.4f}); it must rest on the table "
                f"top z={top:.4f} or on another object"
            )


def overlap_xy(a: Box, b: Box) -> float:
    """How far the two boxes' footprints overlap (<= 0: apart or touching): the least overlap of
    their projections on the four edge directions of the two footprints (separating axes); for
    two boxes squared with the world, the lesser of the overlaps in x and in y."""
    axes = [(math.cos(t), math.sin(t)) for t in (a.yaw, a.yaw + math.pi / 2, b.yaw, b.yaw + math.pi / 2)]
    dx, dy = b.pos[0] - a.pos[0], b.pos[1] - a.pos[1]
    out = math.inf
    for ux, uy in axes:
        reach = 0.0
        for box in (a, b):
            c, s = math.cos(box.yaw), math.sin(box.yaw)
            reach += abs(ux * c + uy * s) * box.size[0] / 2 + abs(-ux * s + uy * c) * box.size[1] / 2
        out = min(out, reach - abs(ux * dx + uy * dy))
    return out


def penetration(a: Box, b: Box) -> float:
    """Depth of overlap of the two upright boxes (<= 0: apart or touching): the lesser of their
    footprints' (:func:`overlap_xy`) and their heights' overlaps."""
    oz = min(a.pos[2] + a.size[2] / 2, b.pos[2] + b.size[2] / 2) - max(
        a.pos[2] - a.size[2] / 2, b.pos[2] - b.size[2] / 2
    )
    return min(overlap_xy(a, b), oz)


def _check_overlaps(scene: Scene, boxes: list[Box], owner: dict[str, str]) -> None:
    """No two boxes interpenetrating by more than :data:`OVERLAP_TOL`, but for the parts of one
    holder (``owner``: part -> holder) and two fixtures."""
    fixed = {f.name for f in scene.fixtures}
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            if a.name in owner and owner[a.name] == owner.get(b.name):
                continue  # the parts of one container or shelf meet by construction
            if a.name in fixed and b.name in fixed:
                continue  # two fixtures never move: one may be built into another (a cabinet's boxes)
            if penetration(a, b) > OVERLAP_TOL:
                raise SceneError(f"{scene.where('objects')}: '{a.name}' and '{b.name}' overlap")
