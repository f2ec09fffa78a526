"""Blocksworld scenes for the PR2's left arm: 8 cm cubes in stacks on a 0.71 m table."""

from __future__ import annotations

import math
import zlib

import numpy as np

from kinotamp.domains.blocksworld.generator import LARGE_N, BlocksworldInstance
from kinotamp.errors import SceneError
from kinotamp.world.scene import Box, Camera, Scene, yaw_quat

__all__ = ["CUBE", "TABLE_TOP", "REACH", "REACH_DISK", "COLOUR_RGBA", "build_scene", "reachable"]

CUBE = 0.08  # the paper's blocks
TABLE_TOP = 0.71
# Its near edge at x = 0.30 so that the paper's layouts (blocks from x = 0.35) stand on it.
TABLE = Box("table", size=(0.75, 1.1, 0.05), pos=(0.675, 0.25, TABLE_TOP - 0.025))
# Where the generator puts the stacks of instances up to generator.LARGE_N blocks: where the left
# arm reached the top of a six-block tower from above (x forward, y to the robot's left) with the
# right arm tucked (benchmarks/reach_map.py): a rectangle, and in it a disk about a point behind
# the left shoulder. (With the right arm now down at the robot's side the arm reaches further;
# these instances keep the layouts they had.)
REACH = ((0.40, 0.66), (0.10, 0.60))
REACH_DISK = (-0.05, 0.34, 0.70)
# Past generator.LARGE_N blocks no tower is taller than four, and the stacks stand further apart
# in a larger area: with the PR2's right arm down at its side (robot file pr2.toml) the left arm
# reaches the top of a four-block tower at any yaw from y = -0.22 to 0.58
# (benchmarks/reach_map.py --height 4 --yaw 45 --step 0.04 --x 0.36 0.78 --y -0.22 0.74: out to
# x = 0.60 at y = -0.22, 0.68 at y = -0.12 and 0.64 at y = 0.58). This area keeps inside that, and
# off its edges, where benchmarks/initial_picks.py found more bottom blocks the arm could not pick
# past neighbouring towers (9 against 7 at n=14-20, tuning seeds 500-509, with y to -0.12 and 0.60).
REACH_LARGE = ((0.38, 0.62), (-0.08, 0.56))
REACH_DISK_LARGE = (-0.05, 0.24, 0.74)
MIN_GAP = 0.16  # centre to centre between stacks
# past generator.LARGE_N: towers 0.12 m apart face to face leave the arm room to pass between them
# (at 0.16, a neighbouring tower against the upper arm or forearm refused most of the bottom-block
# picks that failed, benchmarks/results/initial-picks/)
MIN_GAP_LARGE = 0.20

COLOUR_RGBA = {
    "red": (0.85, 0.1, 0.1, 1),
    "green": (0.1, 0.7, 0.2, 1),
    "blue": (0.1, 0.25, 0.9, 1),
    "yellow": (0.95, 0.85, 0.1, 1),
    "cyan": (0.1, 0.8, 0.85, 1),
    "magenta": (0.85, 0.1, 0.8, 1),
    "grey": (0.5, 0.5, 0.5, 1),
    "brown": (0.5, 0.3, 0.12, 1),
    "white": (0.95, 0.95, 0.95, 1),
    "orange": (1.0, 0.5, 0.0, 1),
    "purple": (0.45, 0.15, 0.65, 1),
    "pink": (1.0, 0.6, 0.75, 1),
    "black": (0.08, 0.08, 0.08, 1),
    "olive": (0.5, 0.5, 0.1, 1),
    "navy": (0.05, 0.1, 0.45, 1),
    "teal": (0.0, 0.5, 0.5, 1),
    "lime": (0.6, 0.95, 0.2, 1),
    "maroon": (0.45, 0.05, 0.1, 1),
    "coral": (1.0, 0.45, 0.35, 1),
    "gold": (0.85, 0.65, 0.1, 1),
    "silver": (0.75, 0.75, 0.8, 1),
    "indigo": (0.25, 0.1, 0.55, 1),
    "beige": (0.9, 0.85, 0.65, 1),
    "violet": (0.7, 0.45, 0.95, 1),
}

CAMERAS = (
    Camera("front", pos=(1.75, 0.25, 1.45), lookat=(0.6, 0.25, 0.75)),
    Camera("top", pos=(0.62, 0.25, 2.2), lookat=(0.62, 0.25, 0.71), fovy=45),
    Camera("left", pos=(0.6, 1.45, 1.35), lookat=(0.6, 0.25, 0.75)),
    Camera("right", pos=(0.6, -0.95, 1.35), lookat=(0.6, 0.25, 0.75)),
)


def reachable(x: float, y: float, large: bool = False) -> bool:
    """Whether a stack at (x, y) stays within the arm's reach however tall it grows (six blocks;
    ``large``: four blocks, in the larger area of instances past generator.LARGE_N blocks)."""
    (x0, x1), (y0, y1) = REACH_LARGE if large else REACH
    cx, cy, r = REACH_DISK_LARGE if large else REACH_DISK
    return x0 <= x <= x1 and y0 <= y <= y1 and math.dist((x, y), (cx, cy)) <= r


def _spot(rng: np.random.Generator, large: bool) -> tuple[float, float]:
    (x0, x1), (y0, y1) = REACH_LARGE if large else REACH
    while True:
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        if reachable(*p, large):
            return p


def _spots(rng: np.random.Generator, k: int, large: bool = False) -> list[tuple[float, float]]:
    gap = MIN_GAP_LARGE if large else MIN_GAP
    for _ in range(2000):
        if large:  # one spot at a time, each at the gap from those before
            pts: list[tuple[float, float]] = []
            for _ in range(200 * k):
                p = _spot(rng, large)
                if all(math.dist(p, q) >= gap for q in pts):
                    pts.append(p)
                    if len(pts) == k:
                        return pts
            continue
        pts = [_spot(rng, large) for _ in range(k)]
        if all(math.dist(p, q) >= gap for i, p in enumerate(pts) for q in pts[i + 1 :]):
            return pts
    reach = (REACH_LARGE, REACH_DISK_LARGE) if large else (REACH, REACH_DISK)
    raise SceneError(f"cannot place {k} stacks {gap} m apart within reach {reach[0]}, {reach[1]}")


def _rgba(name: str) -> tuple[float, float, float, float]:
    """A block's colour: its name's when it is one, else a fixed colour picked by its name."""
    if name in COLOUR_RGBA:
        return COLOUR_RGBA[name]
    palette = list(COLOUR_RGBA.values())
    return palette[zlib.crc32(name.encode()) % len(palette)]


def build_scene(inst: BlocksworldInstance, seed: int | None = None) -> Scene:
    """x0 for the instance's initial stacks: each stack at a random spot with a random yaw."""
    rng = np.random.default_rng([inst.seed if seed is None else seed, inst.n, 0x5CE])
    objects = []
    for (x, y), stack in zip(_spots(rng, len(inst.init), inst.n > LARGE_N), inst.init):
        yaw = float(rng.uniform(-math.pi / 4, math.pi / 4))
        for level, name in enumerate(stack):
            z = TABLE_TOP + CUBE / 2 + level * CUBE
            objects.append(
                Box(name, (CUBE, CUBE, CUBE), (x, y, z), yaw_quat(yaw), _rgba(name), mass=0.2, friction=1.0)
            )
    return Scene(robot="pr2", table=TABLE, objects=tuple(objects), cameras=CAMERAS, domain="blocksworld")
