"""Mesh files of scene objects (OBJ or STL): their vertices, parts and bounds, read without MuJoCo.

MuJoCo collides a mesh geom through its convex hull, so a mesh object's contact shape is the
convex hull of its vertices; its bounding box (centred on the object's position) is what
placements are sampled from. An OBJ file whose vertices are grouped by ``o`` (or ``g``) lines,
as convex decompositions (V-HACD, CoACD) write them, is an object of several convex parts: it
collides as the union of their hulls, and its parts are what a hand too small for the whole
object grasps (a bowl by its rim, :func:`thinnest_top_part`).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from kinotamp.errors import SceneError

__all__ = [
    "MESH_SUFFIXES",
    "TOP_BAND",
    "mesh_vertices",
    "mesh_parts",
    "mesh_bounds",
    "horizontal_width",
    "top_parts",
    "thinnest_top_part",
]

MESH_SUFFIXES = (".obj", ".stl")
# m: a part whose top is within this of its object's top is one a hand coming from above can hold
TOP_BAND = 0.01


def _obj_parts(data: bytes) -> list[np.ndarray]:
    """The vertices of an OBJ file, one array per ``o``/``g`` group (the vertices before the
    first group are a part of their own; empty groups are dropped)."""
    parts: list[list[list[float]]] = [[]]
    for line in data.decode("utf-8", errors="replace").splitlines():
        if line.startswith("v "):
            parts[-1].append([float(x) for x in line.split()[1:4]])
        elif line.startswith(("o ", "g ")) and parts[-1]:
            parts.append([])
    return [np.array(p, float).reshape(-1, 3) for p in parts if p]


def _stl(data: bytes) -> np.ndarray:
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * n == len(data):  # binary STL
            tri = np.frombuffer(
                data,
                dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                count=n,
                offset=84,
            )
            return tri["v"].reshape(-1, 3).astype(float)
    rows = []
    for line in data.decode("ascii", errors="replace").splitlines():
        parts = line.split()
        if parts[:1] == ["vertex"]:
            rows.append([float(x) for x in parts[1:4]])
    return np.array(rows, float).reshape(-1, 3)


def _read(path: Path, where: str) -> bytes:
    """The bytes of mesh file ``path``; :class:`SceneError` naming ``where`` when it is of another
    format, missing or unreadable."""
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(f"{where}: '{path}' is not a mesh file; use an OBJ (.obj) or STL (.stl) file")
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{where}: mesh file '{path}' not found") from None
    except OSError as exc:
        raise SceneError(f"{where}: cannot read mesh file '{path}': {exc.strerror or exc}") from None


def _parsed(path: Path, data: bytes, where: str) -> list[np.ndarray]:
    """The vertices of mesh file ``path`` (its bytes ``data``), one array per ``o``/``g`` group of
    an OBJ file, one in all for an STL; :class:`SceneError` naming ``where`` when it does not
    parse or has fewer than 4 vertices (no volume)."""
    try:
        parts = _obj_parts(data) if path.suffix.lower() == ".obj" else [_stl(data)]
    except (ValueError, struct.error) as exc:
        raise SceneError(
            f"{where}: mesh file '{path}' is not a valid {path.suffix[1:].upper()} file: {exc}"
        ) from None
    verts = np.concatenate(parts or [np.zeros((0, 3))])
    if len(verts) < 4 or not np.all(np.isfinite(verts)) or np.any(np.ptp(verts, axis=0) <= 0):
        raise SceneError(
            f"{where}: mesh file '{path}' has no volume ({len(verts)} vertices); give a closed 3-D mesh"
        )
    return parts


def mesh_vertices(path: str | Path, where: str = "mesh") -> np.ndarray:
    """The (N, 3) vertices of an OBJ or STL file; raises :class:`SceneError` naming ``where`` when
    the file is missing, unreadable, of another format or has fewer than 4 vertices (no volume)."""
    path = Path(path)
    return np.concatenate(_parsed(path, _read(path, where), where))


def mesh_parts(path: str | Path, where: str = "mesh") -> list[np.ndarray]:
    """The convex parts of a mesh file, each as its (N, 3) vertices: one per ``o``/``g`` group of
    an OBJ file, the whole file for an STL or an OBJ without groups. Raises :class:`SceneError`
    as :func:`mesh_vertices` does, and when a part has no volume."""
    path = Path(path)
    parts = _parsed(path, _read(path, where), where)
    if len(parts) == 1:
        return parts
    for i, p in enumerate(parts):
        if len(p) < 4 or np.any(np.ptp(p, axis=0) <= 0):
            raise SceneError(
                f"{where}: part {i} of mesh file '{path}' has no volume ({len(p)} vertices); "
                "give each 'o' group of the file a closed 3-D hull"
            )
    return parts


def top_parts(parts: list[np.ndarray]) -> list[np.ndarray]:
    """The parts whose top is within :data:`TOP_BAND` of the highest part's: those a hand coming
    from above may hold the object by."""
    if not parts:
        return []
    top = max(float(p[:, 2].max()) for p in parts)
    return [p for p in parts if float(p[:, 2].max()) >= top - TOP_BAND]


def horizontal_width(points: np.ndarray, steps: int = 36) -> tuple[float, float]:
    """The least horizontal width of a set of points, over ``steps`` directions in a half turn:
    (the width, the direction's angle about z, rad)."""
    xy = np.asarray(points, float)[:, :2]
    ang = np.arange(steps) * (np.pi / steps)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    proj = xy @ dirs.T
    widths = proj.max(axis=0) - proj.min(axis=0)
    k = int(np.argmin(widths))
    return float(widths[k]), float(ang[k])


def thinnest_top_part(parts: list[np.ndarray]) -> float:
    """The least horizontal width (:func:`horizontal_width`) of the parts whose top is within
    :data:`TOP_BAND` of the highest part's: how narrow a hand coming from above may be to hold the
    object by one of them (a bowl's rim, a wall of a crate). inf without parts."""
    return min((horizontal_width(p)[0] for p in top_parts(parts)), default=float("inf"))


def mesh_bounds(path: str | Path, scale: float = 1.0, where: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners (3,) of the scaled mesh's axis-aligned bounding box, in its file's frame."""
    v = mesh_vertices(path, where) * scale
    return v.min(axis=0), v.max(axis=0)
