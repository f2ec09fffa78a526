"""Pantry scenes for the UR5 (its base on the table top at the origin): a cabinet with one drawer
beyond the robot, its front towards it; a tray to the robot's right; groceries in the drawer's front
row and on the table to the robot's left."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from kinotamp.domains.pantry.generator import DRAWER_SLOTS, TABLE_SLOTS, PantryInstance
from kinotamp.errors import SceneError
from kinotamp.model.atoms import Atom
from kinotamp.world.scene import Box, Drawer, Region, Scene, default_cameras, yaw_quat

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task

__all__ = ["build_scene", "scene_from_problem", "ITEM", "DRAWER", "TRAY"]

TABLE = Box("table", size=(1.3, 1.3, 0.05), pos=(0.35, 0.0, -0.025))
ITEM = (0.05, 0.05, 0.07)
DRAWER = Drawer("drawer", center=(0.75, 0.0), size=(0.30, 0.40, 0.16), front="-x", travel=0.22, handle=0.9)
TRAY = Region("tray", center=(0.4, -0.38), size=(0.26, 0.2), rgba=(0.3, 0.55, 0.8, 1))
RGBA = {
    "rice": (0.95, 0.95, 0.9, 1),
    "tea": (0.3, 0.6, 0.3, 1),
    "soup": (0.85, 0.25, 0.2, 1),
    "beans": (0.55, 0.35, 0.2, 1),
    "oats": (0.85, 0.7, 0.4, 1),
    "salt": (0.3, 0.4, 0.85, 1),
}
# the drawer's front row: along its slide from the cabinet's centre (out of the cabinet once the
# drawer is open), and across it
ROW_ALONG, ACROSS = 0.04, (-0.1, 0.0, 0.1)
TABLE_SPOTS = ((0.3, 0.3), (0.42, 0.4), (0.3, 0.5))
JITTER = 0.008


def build_scene(inst: PantryInstance, seed: int | None = None) -> Scene:
    """x0: the drawer closed with its groceries at random spots of its front row, the others at
    random spots left of the robot, each turned a little."""
    rng = np.random.default_rng([inst.seed if seed is None else seed, inst.n, 0xCAB])
    top = TABLE.pos[2] + TABLE.size[2] / 2
    floor = DRAWER.area(top, 0.0).top
    if len(inst.in_drawer) > DRAWER_SLOTS or len(inst.on_table) > TABLE_SLOTS:
        raise SceneError(
            f"pantry lays out at most {DRAWER_SLOTS} groceries in the drawer and {TABLE_SLOTS} on the table"
        )
    objects = []
    for name, k in zip(inst.in_drawer, rng.permutation(DRAWER_SLOTS)):
        x, y = DRAWER.at(
            ROW_ALONG + float(rng.uniform(-JITTER, JITTER)),
            ACROSS[int(k)] + float(rng.uniform(-JITTER, JITTER)),
        )
        objects.append(_item(name, x, y, floor, float(rng.uniform(-0.3, 0.3))))
    for name, k in zip(inst.on_table, rng.permutation(TABLE_SLOTS)):
        sx, sy = TABLE_SPOTS[int(k)]
        x, y = sx + float(rng.uniform(-JITTER, JITTER)), sy + float(rng.uniform(-JITTER, JITTER))
        objects.append(_item(name, x, y, top, float(rng.uniform(-0.5, 0.5))))
    return Scene(
        robot="ur5",
        table=TABLE,
        objects=tuple(objects),
        regions=(TRAY,),
        drawers=(DRAWER,),
        cameras=default_cameras(TABLE),
        domain="pantry",
    )


def _item(name: str, x: float, y: float, z: float, yaw: float) -> Box:
    return Box(
        name, ITEM, (x, y, z + ITEM[2] / 2), yaw_quat(yaw), RGBA.get(name, (0.7, 0.7, 0.7, 1)), mass=0.1
    )


def scene_from_problem(task: Task, seed: int = 0) -> Scene:
    """x0 for a grounded pantry problem: its items in the drawer (closed) or on the table."""
    items = [o for o, t in task.objects.items() if t == "item"]
    where = {a.args[0]: a.pred for a in map(Atom.parse, task.init) if a.pred in ("in", "on-table")}
    in_drawer = tuple(i for i in items if where.get(i) == "in")
    on_table = tuple(i for i in items if where.get(i) == "on-table")
    ok = (
        len(in_drawer) + len(on_table) == len(items)
        and "(closed drawer)" in task.init
        and len(in_drawer) <= DRAWER_SLOTS
        and len(on_table) <= TABLE_SLOTS
    )
    if not ok:
        raise SceneError(
            f"{task.problem_file or 'problem'}: pantry lays out a closed drawer with up to {DRAWER_SLOTS} "
            f"items in it and up to {TABLE_SLOTS} on the table; give a scene file (--scene)"
        )
    return build_scene(PantryInstance(len(items), seed, in_drawer, on_table), seed)
