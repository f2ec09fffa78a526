"""Mesh files of scene objects (OBJ or STL): their vertices and bounds, read without MuJoCo.

MuJoCo collides a mesh geom through its convex hull, so a mesh object's contact shape is the
convex hull of its vertices; its bounding box (centred on the object's position) is what grasps
and placements are sampled from.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from kinotamp.errors import SceneError

__all__ = ["MESH_SUFFIXES", "mesh_vertices", "mesh_bounds"]

MESH_SUFFIXES = (".obj", ".stl")


def _obj(data: bytes) -> np.ndarray:
    rows = []
    for line in data.decode("utf-8", errors="replace").splitlines():
        if line.startswith("v "):
            rows.append([float(x) for x in line.split()[1:4]])
    return np.array(rows, float).reshape(-1, 3)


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


def mesh_vertices(path: str | Path, where: str = "mesh") -> np.ndarray:
    """The (N, 3) vertices of an OBJ or STL file; raises :class:`SceneError` naming ``where`` when
    the file is missing, unreadable, of another format or has fewer than 4 vertices (no volume)."""
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(f"{where}: '{path}' is not a mesh file; use an OBJ (.obj) or STL (.stl) file")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{where}: mesh file '{path}' not found") from None
    except OSError as exc:
        raise SceneError(f"{where}: cannot read mesh file '{path}': {exc.strerror or exc}") from None
    try:
        verts = _obj(data) if path.suffix.lower() == ".obj" else _stl(data)
    except (ValueError, struct.error) as exc:
        raise SceneError(
            f"{where}: mesh file '{path}' is not a valid {path.suffix[1:].upper()} file: {exc}"
        ) from None
    if len(verts) < 4 or not np.all(np.isfinite(verts)) or np.any(np.ptp(verts, axis=0) <= 0):
        raise SceneError(
            f"{where}: mesh file '{path}' has no volume ({len(verts)} vertices); give a closed 3-D mesh"
        )
    return verts


def mesh_bounds(path: str | Path, scale: float = 1.0, where: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners (3,) of the scaled mesh's axis-aligned bounding box, in its file's frame."""
    v = mesh_vertices(path, where) * scale
    return v.min(axis=0), v.max(axis=0)
