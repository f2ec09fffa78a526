"""Sorting scenes for the UR5 (its base on the table top at the origin): the items in stacks at
spots in front of it, three walled bins (red, green, blue) beyond them."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from kinotamp.domains.sorting.generator import COLOURS, SortingInstance
from kinotamp.errors import SceneError
from kinotamp.model.atoms import Atom
from kinotamp.world.scene import Box, Container, Scene, default_cameras, yaw_quat

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task

__all__ = ["build_scene", "scene_from_problem", "ITEM", "BIN_X", "BIN_YS"]

TABLE = Box("table", size=(1.1, 1.3, 0.05), pos=(0.3, 0.0, -0.025))
ITEM = (0.05, 0.05, 0.06)  # a box; a cylinder is 5 cm across, 6 cm tall
BIN_X, BIN_YS, BIN_SIZE = 0.52, (0.22, 0.0, -0.22), (0.2, 0.2, 0.04)
RGBA = {"red": (0.85, 0.15, 0.15, 1), "green": (0.15, 0.7, 0.25, 1), "blue": (0.15, 0.3, 0.9, 1)}
# the stacks' spots: random cells of a 2 x 7 grid in front of the bins, jittered by up to 1.5 cm
GRID_X, GRID_Y, JITTER = (0.22, 0.35), tuple(-0.36 + 0.12 * k for k in range(7)), 0.015


def _spots(rng: np.random.Generator, k: int) -> list[tuple[float, float]]:
    cells = [(x, y) for x in GRID_X for y in GRID_Y]
    if k > len(cells):
        raise SceneError(f"cannot place {k} stacks: the table has {len(cells)} spots for them")
    pick = rng.choice(len(cells), size=k, replace=False)
    return [
        (cells[i][0] + float(rng.uniform(-JITTER, JITTER)), cells[i][1] + float(rng.uniform(-JITTER, JITTER)))
        for i in pick
    ]


def build_scene(inst: SortingInstance, seed: int | None = None) -> Scene:
    """x0: each stack at a random spot with a random yaw; the bins empty."""
    rng = np.random.default_rng([inst.seed if seed is None else seed, inst.n, 0xB1E])
    shape = dict(zip(inst.items, inst.shapes))
    objects = []
    for (x, y), stack in zip(_spots(rng, len(inst.stacks)), inst.stacks):
        yaw = float(rng.uniform(-math.pi / 4, math.pi / 4))
        for level, name in enumerate(stack):
            z = ITEM[2] / 2 + level * ITEM[2]
            objects.append(
                Box(
                    name,
                    ITEM,
                    (x, y, z),
                    yaw_quat(yaw),
                    RGBA[inst.colour(name)],
                    mass=0.1,
                    friction=1.0,
                    shape=shape[name],
                )
            )
    bins = tuple(
        Container(f"{c}bin", (BIN_X, y), BIN_SIZE, 0.01, 0.01, rgba=RGBA[c]) for c, y in zip(COLOURS, BIN_YS)
    )
    return Scene(
        robot="ur5",
        table=TABLE,
        objects=tuple(objects),
        containers=bins,
        cameras=default_cameras(TABLE),
        domain="sorting",
    )


def scene_from_problem(task: Task, seed: int = 0) -> Scene:
    """x0 for a grounded sorting problem: its initial stacks (items named colour-box|cyl-index)."""
    from kinotamp.domains.sorting.generator import SortingInstance

    items = tuple(o for o, t in task.objects.items() if t == "item")
    above = {}
    for a in map(Atom.parse, task.init):
        if a.pred == "on" and len(a.args) == 2:
            above[a.args[1]] = a.args[0]
    stacks = []
    for i in items:
        if f"(on-table {i})" in task.init:
            st = [i]
            while st[-1] in above:
                st.append(above[st[-1]])
            stacks.append(tuple(st))
    bad = [i for i in items if i.split("-")[0] not in COLOURS or "-" not in i]
    if bad or sum(len(s) for s in stacks) != len(items):
        raise SceneError(
            f"{task.problem_file or 'problem'}: sorting lays out items named COLOUR-SHAPEk standing in "
            "stacks on the table only; give a scene file (--scene)"
        )
    shapes = tuple("cylinder" if i.split("-")[1].startswith("cyl") else "box" for i in items)
    return build_scene(SortingInstance(len(items), seed, items, shapes, tuple(sorted(stacks))), seed)
