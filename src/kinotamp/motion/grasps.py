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

An object of several convex parts (a mesh file with ``o`` groups, :mod:`kinotamp.world.meshes`)
too wide for the hand across its bounding box is grasped from the top by one of its parts: a part
whose top is near the object's top, closed across that part's thinnest horizontal width (a bowl
by its rim: one pad inside the wall, one outside).

Small objects: given the hand's measurements (:class:`HandFit`), a top grasp goes no deeper than
keeps the fingertips ``FLOOR_GAP`` above the object's bottom (the support), and a side grasp no
lower than keeps the hand ``FLOOR_GAP`` above it, gripping the object's upper part instead. A top
grasp that would then hold less than ``MIN_GRIP`` of the object goes as deep as it may, its
fingertips ``FLOOR_GAP_MIN`` above the support (a flat box under 2 cm: a cream cheese, a pat of
butter); an object too small for the pads to hold ``MIN_GRIP`` of it even so gets no grasp of
that family.
Objects tall enough are grasped exactly as without the measurements.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from kinotamp.geometry import Pose, rot_z
from kinotamp.world.meshes import horizontal_width, top_parts

__all__ = [
    "Grasp",
    "HandFit",
    "APPROACHES",
    "GRASP_SHAPES",
    "FLOOR_GAP",
    "FLOOR_GAP_MIN",
    "MIN_GRIP",
    "TOP_DEPTH",
    "top_depth",
    "sample_grasp",
    "pre_opening",
    "half_turn",
]

APPROACHES = ("top", "side")  # the grasp families, by name
GRASP_SHAPES = ("box", "cylinder", "mesh")  # a mesh is grasped through its bounding box
CLEARANCE = 0.015  # each pad stays this far from the object until the hand closes
FLOOR_GAP = 0.008  # the hand stays this far above the bottom of the object it grasps (its support)
FLOOR_GAP_MIN = 0.004  # ... or this far, on an object too flat to be held otherwise (top grasps)
MIN_GRIP = 0.01  # the pads hold at least this much of the object's height
TOP_DEPTH = 0.022  # how far below an object's top face a top grasp puts the tool frame, at most


def top_depth(height: float, pad_reach: float, depth: float = TOP_DEPTH) -> float:
    """How far below the top face of an object ``height`` tall a top grasp puts the tool frame:
    ``depth``, or less where the pads (reaching ``pad_reach`` past it) would come within
    :data:`FLOOR_GAP` of the object's bottom; where the pads would then hold less than
    :data:`MIN_GRIP` of it (they reach ``pad_reach`` below the tool frame), as deep as keeps them
    :data:`FLOOR_GAP_MIN` above it."""
    d = min(depth, height - pad_reach - FLOOR_GAP)
    if d + pad_reach < MIN_GRIP:
        d = min(depth, height - pad_reach - FLOOR_GAP_MIN)
    return d


SIDE_PITCH = np.radians(40.0)  # the most a side grasp's approach dips below the horizontal
_UP = np.array([0.0, 0.0, 1.0])


class _Side(NamedTuple):
    """How a side grasp stands: the tool frame's lift above the object's middle (m) and the dip of
    its approach below the horizontal (rad)."""

    lift: float = 0.0
    pitch: float = 0.0


class HandFit(NamedTuple):
    """The hand's measurements in its tool frame that decide how low it may grasp, m: how far the
    pads reach past the tool frame along the approach (``pad_reach``) and back from it
    (``pad_back``, negative), the pads' half-extent along the tool x axis (``pad_half_x``) and the
    whole hand's (``hand_half_x``: a side grasp has tool x vertical), and how far ahead the palm
    reaches and its half-extent along x (``palm_front``, ``palm_half_x``)."""

    pad_reach: float
    pad_back: float
    pad_half_x: float
    hand_half_x: float
    palm_front: float = -1.0  # how far ahead the palm (the hand less its fingers) reaches; < 0
    palm_half_x: float = 0.0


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


_HALF_TURN = Pose(np.zeros(3), rot_z(np.pi))


def half_turn(g: Grasp) -> Grasp:
    """The same grasp with the hand turned half a turn about its approach axis: the fingers swap
    sides and hold the object across the same faces, but the wrist stands half a turn apart."""
    return Grasp(
        g.obj, g.approach, g.tcp @ _HALF_TURN, g.pregrasp @ _HALF_TURN, g.obj_T_tcp @ _HALF_TURN, g.width
    )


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
    depth: float = TOP_DEPTH,
    retreat: float = 0.08,
    jitter: float = 0.005,
    shape: str = "box",
    hand: HandFit | None = None,
    parts: list[np.ndarray] | None = None,
    toward: float | None = None,
) -> Grasp | None:
    """One random grasp of an object of bounding box ``size`` (3,) at ``obj_pose``; None when no
    face pair of the box (or the cylinder's diameter) fits ``max_width`` for this approach, or
    when the object is too short for ``hand`` to grasp it this way (see the module docstring).

    ``depth``: how far below the top face (top grasp) or into the side face (side grasp) the tool
    frame goes; ``retreat``: the pre-grasp stands this far back along the approach axis; ``shape``:
    one of :data:`GRASP_SHAPES`; ``hand``: the hand's measurements (None: grasp as if the object
    were tall enough); ``parts``: the convex parts of an object of several, their vertices in its
    frame (a top grasp then holds one of them where the whole does not fit, :func:`_part_top`,
    turning the hand little from ``toward``, the heading of its x axis now in the object's frame).
    """
    if approach not in APPROACHES:
        raise ValueError(f"unknown approach '{approach}'; valid: {', '.join(APPROACHES)}")
    if shape not in GRASP_SHAPES:
        raise ValueError(f"unknown shape '{shape}'; valid: {', '.join(GRASP_SHAPES)}")
    dims = np.asarray(size, float)
    pitch = _side_pitch(dims[2], depth, hand, rng) if approach == "side" else 0.0
    fit = _fit(dims[2], approach, depth, hand, pitch)
    if fit is None:
        return None
    if approach == "top":
        depth, side = fit, _Side()
    else:
        side = _Side(lift=fit, pitch=pitch)
    if shape == "cylinder":
        return _cylinder_grasp(obj, obj_pose, dims, rng, max_width, approach, depth, retreat, jitter, side)
    frame = (
        _box_top(dims, rng, max_width, depth, jitter)
        if approach == "top"
        else _box_side(dims, rng, max_width, depth, jitter, side)
    )
    if frame is None and approach == "top" and parts:
        rim = depth if hand is None else min(depth, PAD_BELOW_PART - hand.pad_back)
        frame = _part_top(parts, rng, max_width, rim, jitter, toward)
    if frame is None:
        return None
    return _grasp(obj, approach, obj_pose, frame, retreat)


def _fit(height: float, approach: str, depth: float, hand: HandFit | None, pitch: float) -> float | None:
    """The depth below the top face of a top grasp, or the lift of the tool frame above the middle
    of the object of a side grasp whose approach dips ``pitch`` rad below the horizontal, for an
    object ``height`` tall: the hand stays :data:`FLOOR_GAP` above the object's bottom. None when
    the pads would then hold less than :data:`MIN_GRIP` of its height."""
    if hand is None:
        return depth if approach == "top" else 0.0
    if approach == "top":
        d = top_depth(height, hand.pad_reach, depth)
        held = min(hand.pad_reach, height - d) - max(hand.pad_back, -d)
        return d if held >= MIN_GRIP else None
    # a point (x, z) of the tool frame stands x cos(pitch) - z sin(pitch) above the tool frame: the
    # palm and the fingers behind the pads (z <= pad_back), then the pads (pad_back <= z <= reach)
    c, s = np.cos(pitch), np.sin(pitch)
    palm_low = -hand.hand_half_x * c - hand.pad_back * s
    pad_low, pad_high = -hand.pad_half_x * c - hand.pad_reach * s, hand.pad_half_x * c - hand.pad_back * s
    z = max(height / 2, FLOOR_GAP - min(palm_low, pad_low))  # the tool frame above the bottom
    held = min(height, z + pad_high) - max(0.0, z + pad_low)
    return float(z - height / 2) if held >= MIN_GRIP else None


def _side_pitch(height: float, depth: float, hand: HandFit | None, rng: np.random.Generator) -> float:
    """How far a side grasp's approach dips below the horizontal: 0 for an object tall enough to be
    grasped at its middle (or without the hand's measurements); for a shorter one, which the hand
    grasps near its top, a random dip that lifts the wrist and forearm behind the hand off the
    support, up to :data:`SIDE_PITCH`, among the dips that let the pads hold it with the palm kept
    out of it."""
    if hand is None:
        return 0.0
    level = _fit(height, "side", depth, hand, 0.0)
    if level is not None and level <= 0.0:
        return 0.0
    ok = []
    for pitch in np.linspace(0.0, SIDE_PITCH, 9):
        lift = _fit(height, "side", depth, hand, float(pitch))
        if lift is not None and _palm_clear(height, depth, hand, float(pitch), height / 2 + lift):
            ok.append(float(pitch))
    return float(rng.uniform(min(ok), max(ok))) if ok else 0.0


def _palm_clear(height: float, depth: float, hand: HandFit, pitch: float, z: float) -> bool:
    """Whether the front of the palm stays out of an object ``height`` tall whose near face is
    ``depth`` in front of the tool frame, the tool frame standing ``z`` above the object's bottom
    and the approach dipping ``pitch`` rad (2 mm to spare)."""
    c, s = np.cos(pitch), np.sin(pitch)
    for x in np.linspace(-hand.palm_half_x, hand.palm_half_x, 9):
        ahead = x * s + hand.palm_front * c  # along the approach's horizontal part
        above = z + x * c - hand.palm_front * s
        if ahead > -depth - 0.002 and above < height + 0.002:
            return False
    return True


def _side_rot(n: np.ndarray, pitch: float) -> np.ndarray:
    """The tool frame of a side grasp coming in along -n (horizontal, outward from the object),
    dipping ``pitch`` rad below the horizontal: z the approach, x up (tilted back by the pitch),
    y = z x x horizontal, the closing direction."""
    up = np.array([0.0, 0.0, 1.0])
    c, s = np.cos(pitch), np.sin(pitch)
    z = -c * n - s * up
    x = c * up - s * n
    return np.stack([x, np.cross(z, x), z], axis=1)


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


PART_TILT = np.radians(45.0)  # the most a part grasp's closing axis may tilt from the horizontal
# The share of part grasps drawn among all the parts near the top rather than among the quarter the
# wrist turns least to: where those are all blocked (a bowl in a drawer, whose walls leave room for
# the hand across the bowl one way only), the others are still tried.
ANY_PART = 0.5
# A part grasp puts the pads' top edge this far below the part's top, no deeper: the pads hold as
# much of a bowl's wall as they can while the hand stands as high as it can over what is around.
PAD_BELOW_PART = 0.002
# The share of part grasps whose closing axis tilts by a random fraction of the part's slope rather
# than all of it: the pads then meet a sloping wall at its edges and the object turns in the hand
# (a bowl by up to the wall's slope, which the placement levels, motion/placements.level_hand), but
# the hand's outer end stands higher, clear of a drawer's walls where the full tilt is not.
PART_LESS_TILT = 0.3


def _wrap(angle: float, period: float) -> float:
    """``angle`` wrapped into [-period / 2, period / 2)."""
    return float((angle + period / 2) % period - period / 2)


def _part_top(
    parts: list[np.ndarray],
    rng: np.random.Generator,
    max_width: float,
    depth: float,
    jitter: float,
    toward: float | None = None,
) -> _Frame | None:
    """A top grasp of one part of an object of several: a part drawn among those whose top is
    within :data:`~kinotamp.world.meshes.TOP_BAND` of the object's top
    (:func:`~kinotamp.world.meshes.top_parts`), closed across its thinnest width (which must fit
    ``max_width``): the horizontal direction across which it is thinnest, tilted up or down by up
    to :data:`PART_TILT` to where it is thinnest still, so that the pads lie flat on a sloping wall
    (a bowl's, which would otherwise turn in the hand until it stood straight between them). The
    hand comes down
    square to that axis, the pads centred on the part across and along them, the tool frame
    ``depth`` below the part's top; with ``toward`` (the heading of the tool's x axis now, in the
    object's frame), among the quarter of those parts that turn the hand least from it, the pads
    the way round that turns it least (the wrist is the arm's slowest turn), but for a share
    :data:`ANY_PART` of the draws, made among them all. None when no such part fits."""
    options = top_parts(parts)
    if not options:
        return None
    angles = [horizontal_width(p)[1] for p in options]  # of the closing axis, modulo a half turn
    if toward is None or rng.random() < ANY_PART:
        k = int(rng.integers(len(options)))
        ang = angles[k] + (np.pi if rng.random() < 0.5 else 0.0)  # either pad may be the inner one
    else:  # among the quarter of the parts the wrist turns least to, from ``toward``
        turn = [abs(_wrap(a + np.pi / 2 - toward, np.pi)) for a in angles]
        best = sorted(range(len(options)), key=turn.__getitem__)[: max(1, len(options) // 4)]
        k = best[int(rng.integers(len(best)))]
        behind = abs(_wrap(angles[k] + np.pi / 2 - toward, 2 * np.pi)) > np.pi / 2
        ang = angles[k] + (np.pi if behind else 0.0)
    part = options[k]
    u = np.array([np.cos(ang), np.sin(ang), 0.0])
    tilts = np.linspace(-PART_TILT, PART_TILT, 37)
    dirs = np.cos(tilts)[:, None] * u + np.sin(tilts)[:, None] * _UP
    proj = part @ dirs.T
    widths = proj.max(axis=0) - proj.min(axis=0)
    k = int(np.argmin(widths))
    if rng.random() < PART_LESS_TILT:  # tilted less than the wall: the hand's outer end higher
        k = len(tilts) // 2 + int(round((k - len(tilts) // 2) * rng.uniform(0.0, 1.0)))
    if widths[k] > max_width:
        return None
    y = dirs[k]
    x = np.cross(u, np.array([0.0, 0.0, -1.0]))  # along the part, level
    z = np.cross(x, y)  # the approach: down, square to the closing axis
    across, along, ahead = part @ y, part @ x, part @ z
    pos = (
        y * (across.max() + across.min()) / 2
        + x * ((along.max() + along.min()) / 2 + rng.uniform(-jitter, jitter))
        + z * (ahead.min() + depth)
    )
    return _Frame(pos, np.stack([x, y, z], axis=1), float(widths[k]))


def _box_side(
    size: np.ndarray,
    rng: np.random.Generator,
    max_width: float,
    depth: float,
    jitter: float,
    side: _Side = _Side(),
) -> _Frame | None:
    """A side grasp of a box: tool z = inward normal of a side face (dipping ``side.pitch``); tool y
    along the other horizontal axis (whose extent must fit ``max_width``); None when no face allows
    it."""
    options = [k for k in range(4) if size[1 - (k % 2)] <= max_width]
    if not options:
        return None
    k = int(rng.choice(options))
    ang = k * np.pi / 2
    n = np.array([np.cos(ang), np.sin(ang), 0.0])  # outward normal of the face approached
    rot = _side_rot(n, side.pitch)
    pos = n * (size[k % 2] / 2 - depth) + _UP * (side.lift + rng.uniform(-jitter, jitter))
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
    side: _Side = _Side(),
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
        rot = _side_rot(n, side.pitch)
        pos = n * (width / 2 - depth) + _UP * (side.lift + rng.uniform(-jitter, jitter))
        return _grasp(obj, approach, obj_pose, _Frame(pos, rot, width), retreat)
    return _grasp(obj, approach, obj_pose, _Frame(pos, np.stack([x, y, z], axis=1), width), retreat)
