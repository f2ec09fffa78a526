"""The motion primitive a binding makes of a ground action: a pick off its support, a place on the
table, a region, a container, a drawer or an object, a push along the table, a drawer opened or
closed, or none."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, TypedDict

from kinotamp.domains.binding.functions import resolve
from kinotamp.model.atoms import Atom

if TYPE_CHECKING:
    from kinotamp.domains.binding.values import ActionBinding, Binding
    from kinotamp.motion.placements import PlaceTarget
    from kinotamp.motion.refine import Primitive
    from kinotamp.world.mujoco_world import World

__all__ = ["primitive_of"]


class _PlaceOptions(TypedDict, total=False):
    """The placement options an action binding sets (the target's defaults otherwise)."""

    clearance: float
    pack: str


def primitive_of(binding: Binding, action: str, world: World) -> Primitive:
    """The motion primitive of a ground action under ``binding`` (:meth:`Binding.primitive
    <kinotamp.domains.binding.values.Binding.primitive>`)."""
    from kinotamp.motion.refine import Primitive, PrimitiveKind

    act = Atom.parse(action)  # a ground action "verb arg ..." read as an atom
    schema, args = act.pred, list(act.args)
    b = binding.actions.get(schema)
    if b is None:
        raise ValueError(f"{binding.name} has no motion for action '{action}'")
    if b.function:
        return resolve(b.function, binding.folder)(args, world)
    obj = args[b.obj] if b.obj is not None else ""
    if b.primitive == "none":
        return Primitive(PrimitiveKind.NONE, obj)
    if b.primitive in ("open", "close"):
        return _articulation(binding, b, args, world)
    if b.primitive == "pick":
        support = "table"
        if b.support is not None and b.support != "table":
            assert isinstance(b.support, int)  # read_binding: a parameter index, "table" or None
            support = _support_name(binding, args[b.support], world)
        return Primitive(PrimitiveKind.PICK, obj, support=support, approaches=b.grasp)
    on = "table"
    if b.target != "table":
        assert isinstance(b.target, int)  # read_binding: a parameter index or "table" for a place
        on = args[b.target]
    target = _target(binding, b, on, world)
    if b.primitive == "push":  # along the table (registry.check_scene_against: to a table or a marking)
        return Primitive(PrimitiveKind.PUSH, obj, support="table", target=target)
    return Primitive(PrimitiveKind.PLACE, obj, target=target, approaches=b.grasp)


def _articulation(binding: Binding, b: ActionBinding, args: list[str], world: World) -> Primitive:
    """The open or close of the drawer that the action's ``fixture`` parameter names."""
    from kinotamp.motion.refine import Primitive, PrimitiveKind
    from kinotamp.motion.refine.articulate import default_target

    assert b.fixture is not None  # read_binding: open and close name their drawer
    name = binding.scene_names.get(args[b.fixture], args[b.fixture])
    d = world.scene.drawer(name)  # registry.check_scene_against: every one is a drawer of the scene
    opening = b.primitive == "open"
    to = default_target(d.travel, d.open_at, opening) if b.to is None else b.to
    return Primitive(PrimitiveKind.OPEN if opening else PrimitiveKind.CLOSE, name, joint_target=to)


def _target(binding: Binding, b: ActionBinding, on: str, world: World) -> PlaceTarget:
    """Where a place or a push puts its object: ``on`` (a PDDL object, or ``"table"``) by its kind."""
    from kinotamp.motion.placements import (
        container_target,
        drawer_target,
        object_top,
        region_top,
        table_area,
    )

    kind = "tables" if on == "table" else binding.kinds.get(on, "objects")
    opts: _PlaceOptions = {}
    if b.clearance is not None:
        opts["clearance"] = b.clearance
    if b.pack is not None:
        opts["pack"] = b.pack
    if kind == "tables":
        if b.area is None:
            t = world.scene.table
            area = ((t.pos[0], t.pos[1]), (t.size[0] / 2 - 0.05, t.size[1] / 2 - 0.05))
        else:
            area = b.area
        return replace(table_area(world, *area, reach=b.reach, **opts), incoming=binding.incoming(on))
    if kind == "regions":
        return replace(region_top(world, binding.scene_names[on]), **opts, incoming=binding.incoming(on))
    if kind == "drawers":
        return replace(drawer_target(world, binding.scene_names[on], **opts), incoming=binding.incoming(on))
    if kind == "containers":
        if opts.get("pack") == "tight":  # the arrangement packs it (kinotamp.motion.layout)
            opts["pack"] = "corner"
        target = container_target(world, binding.scene_names[on], **opts)
        return replace(target, incoming=binding.incoming(on))
    return object_top(world, on)


def _support_name(binding: Binding, obj: str, world: World) -> str:
    kind = binding.kinds.get(obj)
    if kind == "tables":
        return "table"
    if kind == "regions" and world.scene.region(binding.scene_names[obj]).height <= 0:
        return "table"  # a region marked on the table: what stands in it stands on the table
    if kind is None:
        return obj
    return binding.scene_names[obj]
