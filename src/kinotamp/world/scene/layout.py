"""The layout checks of a scene: every box upright, on the table, resting on a support (the table,
a region's slab or another box), and no two interpenetrating; footprints compared along the edges
of both boxes, heights as they are."""

from __future__ import annotations

import functools
import math
import os
from typing import TYPE_CHECKING

import numpy as np

from kinotamp.errors import SceneError
from kinotamp.world.meshes import mesh_vertices
from kinotamp.world.scene.parts import Box, Container, Drawer, Shelf

if TYPE_CHECKING:
    from kinotamp.world.scene.description import Scene

__all__ = ["OVERLAP_TOL", "SUPPORT_TOL", "check_layout", "overlap_xy", "penetration", "shape_penetration"]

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


def _overlap_z(a: Box, b: Box) -> float:
    """How far the two boxes' heights overlap (<= 0: apart or touching)."""
    return min(a.pos[2] + a.size[2] / 2, b.pos[2] + b.size[2] / 2) - max(
        a.pos[2] - a.size[2] / 2, b.pos[2] - b.size[2] / 2
    )


def penetration(a: Box, b: Box) -> float:
    """Depth of overlap of the two upright boxes (<= 0: apart or touching): the lesser of their
    footprints' (:func:`overlap_xy`) and their heights' overlaps."""
    return min(overlap_xy(a, b), _overlap_z(a, b))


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
            if penetration(a, b) > OVERLAP_TOL and shape_penetration(a, b) > OVERLAP_TOL:
                raise SceneError(f"{scene.where('objects')}: '{a.name}' and '{b.name}' overlap")


def shape_penetration(a: Box, b: Box) -> float:
    """Depth of overlap of the two upright things by their own footprints (<= 0: apart or
    touching): a box's rectangle, a cylinder's circle (a 32-gon around it), a mesh's convex hull
    seen from above, compared on the edge directions of both (separating axes); heights as
    :func:`penetration` has them. Two round things whose boxes overlap at the corners (a bowl
    beside a ramekin) do not."""
    pa, pb = _outline(a), _outline(b)
    depth = math.inf
    for poly in (pa, pb):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        lengths = np.linalg.norm(normals, axis=1)
        normals = normals[lengths > 1e-12] / lengths[lengths > 1e-12, None]
        ra, rb = pa @ normals.T, pb @ normals.T
        overlap = np.minimum(ra.max(0), rb.max(0)) - np.maximum(ra.min(0), rb.min(0))
        depth = min(depth, float(overlap.min()))
    return min(depth, _overlap_z(a, b))


def _outline(b: Box) -> np.ndarray:
    """The footprint of ``b`` as a convex polygon (counter-clockwise corners, world x and y)."""
    if b.shape == "cylinder":
        t = np.linspace(0, 2 * np.pi, 32, endpoint=False)
        r = b.size[0] / 2 / math.cos(math.pi / 32)  # around the circle
        local = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    elif b.shape == "mesh":
        try:
            stamp = os.stat(b.mesh).st_mtime_ns
        except OSError:
            raise SceneError(f"object '{b.name}': mesh file '{b.mesh}' not found") from None
        local = _mesh_outline(b.mesh, b.scale, stamp)
    else:
        hx, hy = b.size[0] / 2, b.size[1] / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(b.yaw), math.sin(b.yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.array(b.pos[:2])


@functools.lru_cache(maxsize=256)
def _mesh_outline(path: str, scale: float, stamp: int) -> np.ndarray:
    """A mesh file's convex hull seen from above, centred on its bounding box (its object's
    position), counter-clockwise (Andrew's monotone chain); ``stamp``, the file's modification
    time, keys the cache."""
    v = mesh_vertices(path) * scale
    xy = v[:, :2] - (v[:, :2].min(0) + v[:, :2].max(0)) / 2
    pts = sorted(set(map(tuple, np.round(xy, 9))))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    hull: list = []
    for seq in (pts, pts[::-1]):
        start = len(hull)
        for p in seq:
            while len(hull) >= start + 2 and cross(hull[-2], hull[-1], p) <= 0:
                hull.pop()
            hull.append(p)
        hull.pop()
    return np.array(hull, float)
