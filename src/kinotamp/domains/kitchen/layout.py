"""Kitchen scenes laid out from a problem: x0 from its initial state, and the picture of the goal
(the foods to cook standing on the stove). Named by ``binding.toml``."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from kinotamp.domains.kitchen.generator import FOODS, KitchenInstance
from kinotamp.domains.kitchen.scene import build_scene
from kinotamp.model.atoms import Atom
from kinotamp.world.scene import Scene

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task

__all__ = ["scene_from_problem", "goal_scene"]


def scene_from_problem(task: Task, seed: int = 0) -> Scene:
    """x0: the foods the problem puts on the table, shuffled over the paper's six positions."""
    foods = tuple(f for f in FOODS if f"(on {f} mytable)" in task.init)
    return build_scene(KitchenInstance(len(foods), seed, foods, ()), seed)


def goal_scene(task: Task, scene: Scene) -> Scene:
    """``scene`` with the foods to cook standing on the stove."""
    cook = [g.args[0] for g in map(Atom.parse, sorted(task.goal_pos)) if g.pred == "cooked"]
    stove = scene.region("mystove")
    top = scene.table_top + stove.height
    spots = [(dx, dy) for dy in (-0.045, 0.045) for dx in (-0.075, 0.0, 0.075)]
    objects = []
    for o in scene.objects:
        if o.name in cook:
            dx, dy = spots[cook.index(o.name) % len(spots)]
            pos = (stove.center[0] + dx, stove.center[1] + dy, top + o.size[2] / 2)
            o = dataclasses.replace(o, pos=pos)
        objects.append(o)
    return dataclasses.replace(scene, objects=tuple(objects))
