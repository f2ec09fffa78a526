"""Packing scenes for the Franka Panda (its base on the table top at the origin): the boxes in a
row on the table in front of it, the walled tray beyond them, its length across the robot."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from kinotamp.domains.packing.generator import TRAY_WIDTH, PackingInstance
from kinotamp.errors import SceneError
from kinotamp.world.scene import Box, Container, Scene, default_cameras, yaw_quat

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task

__all__ = ["build_scene", "scene_from_problem", "TRAY_X", "WALL", "WALL_HEIGHT"]

TABLE = Box("table", size=(1.0, 1.3, 0.05), pos=(0.3, 0.0, -0.025))
TRAY_X = 0.52  # the tray's centre (y = 0)
WALL, FLOOR, WALL_HEIGHT = 0.01, 0.01, 0.03
ROW_X = 0.3  # the boxes' start row
PALETTE = (
    (0.85, 0.3, 0.1, 1),
    (0.1, 0.5, 0.85, 1),
    (0.2, 0.7, 0.3, 1),
    (0.9, 0.75, 0.1, 1),
    (0.6, 0.3, 0.7, 1),
    (0.1, 0.7, 0.7, 1),
)


def build_scene(inst: PackingInstance, seed: int | None = None) -> Scene:
    """x0: the boxes in a row across the table (shuffled, with small random yaws), the tray empty."""
    rng = np.random.default_rng([inst.seed if seed is None else seed, inst.n, 0x9AC])
    order = rng.permutation(inst.n)
    span = 0.13 * (inst.n - 1)
    objects = []
    for k, i in enumerate(order):
        across, along, h = inst.sizes[i]
        y = -span / 2 + 0.13 * k
        yaw = float(rng.uniform(-0.3, 0.3))
        # each box lies with its length along y, as in the tray (the Panda grasps it across)
        objects.append(
            Box(
                inst.boxes[i],
                (across, along, h),
                (ROW_X - 0.04 * (k % 2), y, h / 2),
                yaw_quat(yaw),
                PALETTE[i % len(PALETTE)],
                mass=0.1,
                friction=1.0,
            )
        )
    objects.sort(key=lambda b: b.name)
    tray = Container(
        "tray",
        (TRAY_X, 0.0),
        (TRAY_WIDTH + 2 * WALL, inst.tray_length + 2 * WALL, WALL_HEIGHT),
        WALL,
        FLOOR,
        rgba=(0.55, 0.45, 0.35, 1),
    )
    return Scene(
        robot="panda",
        table=TABLE,
        objects=tuple(objects),
        containers=(tray,),
        cameras=default_cameras(TABLE),
        domain="packing",
    )


def scene_from_problem(task: Task, seed: int = 0) -> Scene:
    """A scene for a packing problem whose boxes are named as the generator names them: the sizes
    come from the generator with the problem's box count and ``seed``."""
    from kinotamp.domains.packing.generator import generate

    boxes = sorted(o for o, t in task.objects.items() if t == "box")
    inst = generate(len(boxes), seed)
    if list(inst.boxes) != boxes:
        raise SceneError(
            f"{task.problem_file or 'problem'}: boxes {', '.join(boxes)}: packing lays out box0..boxN-1 "
            "only; give a scene file (--scene)"
        )
    return build_scene(inst, seed)
