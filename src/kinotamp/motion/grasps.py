"""Grasp poses for an object, from its bounding box and its shape.

The hand approaches along its tool frame's +z axis and closes along the tool frame's y axis (see
:mod:`kinotamp.world.robots`). Two grasp families, selected by name (:data:`APPROACHES`):

- ``top``: the hand comes down along the object's -z axis. For a box (and a mesh, through its
  bounding box) the roll about the approach axis is drawn among the face-aligned ones whose width
  fits between the open fingers (pads lie flat on two opposite faces); for an upright cylinder any
  roll closes across its diameter, so the roll is drawn uniformly.
- ``side``: the hand comes in horizontally at the object's mid-height, its x axis up. For a box
  through one of its side faces (closing across the other horizontal extent); for a cylinder from
  any horizontal direction, closing across its diameter.

A small random offset of the grasp point along the pads is added to both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from kinotamp.geometry import Pose

__all__ = ["Grasp", "APPROACHES", "GRASP_SHAPES", "sample_grasp", "pre_opening"]

APPROACHES = ("top", "side")  # the grasp families, by name
GRASP_SHAPES = ("box", "cylinder", "mesh")  # a mesh is grasped through its bounding box
CLEARANCE = 0.015  # each pad stays this far from the object until the hand closes


@dataclass(frozen=True, slots=True)
class Grasp:
    """A grasp of ``obj``: the tool frame at the grasp and before it, in the world and in the
    object's frame, and the object's width between the pads."""

    obj: str
    approach: str
    tcp: Pose
    pregrasp: Pose
    obj_T_tcp: Pose
    width: float

    def to_dict(self) -> dict:
        """The grasp as JSON-ready data: object, approach, tool frame and pre-grasp, width."""
        return {
            "object": self.obj,
            "approach": self.approach,
            "tcp": self.tcp.to_dict(),
            "pregrasp": self.pregrasp.to_dict(),
            "width": round(self.width, 6),
        }


def pre_opening(width: float, travel: float) -> float:
    """Each finger's opening before closing on an object ``width`` wide (clipped to its travel)."""
    return float(min(travel, width / 2 + CLEARANCE))


def sample_grasp(
    obj: str,
    obj_pose: Pose,
    size: npt.ArrayLike,
    rng: np.random.Generator,
    max_width: float,
    approach: str = "top",
    depth: float = 0.022,
    retreat: float = 0.08,
    jitter: float = 0.005,
    shape: str = "box",
) -> Grasp | None:
    """One random grasp of an object of bounding box ``size`` (3,) at ``obj_pose``; None when no
    face pair of the box (or the cylinder's diameter) fits ``max_width`` for this approach.

    ``depth``: how far below the top face (top grasp) or into the side face (side grasp) the tool
    frame goes; ``retreat``: the pre-grasp stands this far back along the approach axis; ``shape``:
    one of :data:`GRASP_SHAPES`.
    """
    if approach not in APPROACHES:
        raise ValueError(f"unknown approach '{approach}'; valid: {', '.join(APPROACHES)}")
    if shape not in GRASP_SHAPES:
        raise ValueError(f"unknown shape '{shape}'; valid: {', '.join(GRASP_SHAPES)}")
    dims = np.asarray(size, float)
    if shape == "cylinder":
        return _cylinder_grasp(obj, obj_pose, dims, rng, max_width, approach, depth, retreat, jitter)
    sample = _box_top if approach == "top" else _box_side
    frame = sample(dims, rng, max_width, depth, jitter)
    if frame is None:
        return None
    return _grasp(obj, approach, obj_pose, frame, retreat)


class _Frame(NamedTuple):
    """The tool frame in the object's frame, and the object's width between the pads there."""

    pos: np.ndarray
    rot: np.ndarray
    width: float


def _grasp(obj: str, approach: str, obj_pose: Pose, frame: _Frame, retreat: float) -> Grasp:
    """The grasp of ``obj`` at ``frame`` (in the object's frame), its pre-grasp ``retreat`` back."""
    obj_T_tcp = Pose(frame.pos, frame.rot)
    tcp = obj_pose @ obj_T_tcp
    pre = tcp.translated(-tcp.rot[:, 2] * retreat)
    return Grasp(obj, approach, tcp, pre, obj_T_tcp, frame.width)


def _box_top(
    size: np.ndarray, rng: np.random.Generator, max_width: float, depth: float, jitter: float
) -> _Frame | None:
    """A top grasp of a box: tool z = object -z; tool y along +-x or +-y of the object (one whose
    extent fits ``max_width``); None when neither does."""
    options = [k for k in range(4) if size[k % 2] <= max_width]  # k % 2: close along object x or y
    if not options:
        return None
    k = int(rng.choice(options))
    ang = k * np.pi / 2
    y = np.array([np.cos(ang), np.sin(ang), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    rot = np.stack([x, y, z], axis=1)
    pos = np.array([0.0, 0.0, size[2] / 2 - depth]) + x * rng.uniform(-jitter, jitter)
    return _Frame(pos, rot, float(size[k % 2]))


def _box_side(
    size: np.ndarray, rng: np.random.Generator, max_width: float, depth: float, jitter: float
) -> _Frame | None:
    """A side grasp of a box: tool z = inward normal of a side face; tool y along the other
    horizontal axis (whose extent must fit ``max_width``); None when no face allows it."""
    options = [k for k in range(4) if size[1 - (k % 2)] <= max_width]
    if not options:
        return None
    k = int(rng.choice(options))
    ang = k * np.pi / 2
    n = np.array([np.cos(ang), np.sin(ang), 0.0])  # outward normal of the face approached
    z = -n
    x = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    rot = np.stack([x, y, z], axis=1)
    pos = n * (size[k % 2] / 2 - depth) + x * rng.uniform(-jitter, jitter)
    return _Frame(pos, rot, float(size[1 - (k % 2)]))


def _cylinder_grasp(
    obj: str,
    obj_pose: Pose,
    size: np.ndarray,
    rng: np.random.Generator,
    max_width: float,
    approach: str,
    depth: float,
    retreat: float,
    jitter: float,
) -> Grasp | None:
    """A grasp of an upright cylinder (diameter ``size[0]``, height ``size[2]``): any roll (top)
    or any horizontal direction (side) closes across the diameter."""
    width = float(size[0])
    if width > max_width:
        return None
    ang = rng.uniform(0.0, 2 * np.pi)
    if approach == "top":
        y = np.array([np.cos(ang), np.sin(ang), 0.0])
        z = np.array([0.0, 0.0, -1.0])
        x = np.cross(y, z)
        pos = np.array([0.0, 0.0, size[2] / 2 - depth]) + x * rng.uniform(-jitter, jitter)
    else:
        n = np.array([np.cos(ang), np.sin(ang), 0.0])  # outward direction the hand comes from
        z = -n
        x = np.array([0.0, 0.0, 1.0])
        y = np.cross(z, x)
        pos = n * (width / 2 - depth) + x * rng.uniform(-jitter, jitter)
    return _grasp(obj, approach, obj_pose, _Frame(pos, np.stack([x, y, z], axis=1), width), retreat)
