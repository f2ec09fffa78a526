"""Kitchen's binding: ``on`` (a food on the table, the sink or the stove), ``holding`` and
``hand-empty`` are geometric; ``cleaned``, ``cooked``, ``must-*`` and ``flow-ok`` are not."""

from __future__ import annotations

from kinotamp.world import abstraction as geo
from kinotamp.world.mujoco_world import World

__all__ = ["GEOMETRIC", "REGIONS", "abstract"]

GEOMETRIC = ("on", "holding", "hand-empty")
REGIONS = {"mysink": "mysink", "mystove": "mystove"}  # PDDL object -> scene region


def abstract(world: World) -> frozenset[str]:
    held = geo.held_objects(world)
    atoms = {f"(holding {h})" for h in held}
    if not held:
        atoms.add("(hand-empty)")
    for food in world.object_names:
        if geo.rests_on_table(world, food, held):
            atoms.add(f"(on {food} mytable)")
        for obj, region in REGIONS.items():
            if geo.rests_in_region(world, food, region, held):
                atoms.add(f"(on {food} {obj})")
    return frozenset(atoms)
