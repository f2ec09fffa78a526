"""Blocksworld's binding: which PDDL predicates are geometric and how each is tested."""

from __future__ import annotations

from kinotamp.world import abstraction as geo
from kinotamp.world.mujoco_world import World

__all__ = ["GEOMETRIC", "abstract"]

GEOMETRIC = ("on", "on-table", "clear", "holding", "arm-empty")


def abstract(world: World) -> frozenset[str]:
    """The Blocksworld atoms that the world's continuous state makes true."""
    names = world.object_names
    held = geo.held_objects(world)
    atoms = {f"(holding {h})" for h in held}
    if not held:
        atoms.add("(arm-empty)")
    covered = set()
    for a in names:
        if geo.rests_on_table(world, a, held):
            atoms.add(f"(on-table {a})")
        for b in names:
            if geo.rests_on_object(world, a, b, held):
                atoms.add(f"(on {a} {b})")
                covered.add(b)
    atoms |= {f"(clear {a})" for a in names if a not in covered and a not in held}
    return frozenset(atoms)
