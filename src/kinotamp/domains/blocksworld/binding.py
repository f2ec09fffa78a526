"""Blocksworld's binding: which PDDL predicates are geometric and how each is tested."""

from __future__ import annotations

from kinotamp.domains.blocksworld.scene import REACH_DISK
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


# Where put-down places a block: the part of the table in front of the PR2's left arm where it
# reaches the top of a six-block tower from above (block centres x 0.36-0.65, y 0.11-0.59, and
# within 0.70 m of a point behind the shoulder: scene.REACH_DISK), so that whatever is stacked
# there later stays in reach.
TABLE_AREA = ((0.505, 0.35), (0.185, 0.28))
TABLE_REACH = REACH_DISK


def primitive(action: str, world: World):
    """The motion primitive of a ground Blocksworld action."""
    from kinotamp.motion.placements import object_top, table_area
    from kinotamp.motion.refine import Primitive, PrimitiveKind

    schema, *args = action.split()
    if schema == "pickup":
        return Primitive(PrimitiveKind.PICK, args[0], support="table")
    if schema == "unstack":
        return Primitive(PrimitiveKind.PICK, args[0], support=args[1])
    if schema == "putdown":
        return Primitive(PrimitiveKind.PLACE, args[0], target=table_area(world, *TABLE_AREA, reach=TABLE_REACH))
    if schema == "stack":
        return Primitive(PrimitiveKind.PLACE, args[0], target=object_top(world, args[1]))
    raise ValueError(f"blocksworld has no motion for action '{action}'")
