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


# Where putdown_table places a food: the free table between the sink and the stove.
TABLE_AREA = ((0.45, 0.0), (0.1, 0.085))


def primitive(action: str, world: World):
    """The motion primitive of a ground Kitchen action."""
    from kinotamp.motion.placements import region_top, table_area
    from kinotamp.motion.refine import Primitive, PrimitiveKind

    schema, *args = action.split()
    if schema == "pickup":
        return Primitive(PrimitiveKind.PICK, args[0], support=REGIONS.get(args[1], "table"))
    if schema == "putdown_table":
        return Primitive(PrimitiveKind.PLACE, args[0], target=table_area(world, *TABLE_AREA))
    if schema in ("putdown_sink", "putdown_stove"):
        return Primitive(PrimitiveKind.PLACE, args[0], target=region_top(world, REGIONS[args[1]]))
    if schema in ("clean", "cook"):
        return Primitive(PrimitiveKind.NONE, args[0])
    raise ValueError(f"kitchen has no motion for action '{action}'")
