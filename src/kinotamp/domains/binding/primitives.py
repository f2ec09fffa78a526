"""The motion primitive a binding makes of a ground action: a pick off its support, a place on the
table, a region, a container (packed tight where the binding asks) or an object, or none."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, TypedDict

from kinotamp.domains.binding.functions import resolve
from kinotamp.model.atoms import Atom

if TYPE_CHECKING:
    from kinotamp.domains.binding.values import Binding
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
    from kinotamp.motion.placements import object_top, region_top, table_area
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
    if b.primitive == "pick":
        support = "table"
        if b.support is not None and b.support != "table":
            assert isinstance(b.support, int)  # read_binding: a parameter index, "table" or None
            support = _support_name(binding, args[b.support])
        return Primitive(PrimitiveKind.PICK, obj, support=support, approaches=b.grasp)
    on = "table"
    if b.target != "table":
        assert isinstance(b.target, int)  # read_binding: a parameter index or "table" for a place
        on = args[b.target]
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
        target = table_area(world, *area, reach=b.reach, **opts)
    elif kind == "regions":
        target = region_top(world, binding.scene_names[on])
        target = replace(target, **opts, incoming=binding.incoming(on))
    elif kind == "containers":
        from kinotamp.motion.placements import container_target

        tight = opts.get("pack") == "tight"
        if tight:
            opts["pack"] = "corner"
        target = container_target(world, binding.scene_names[on], **opts)
        if tight:
            target = _tight_window(world, target, binding.scene_names[on], obj)
        else:
            target = replace(target, incoming=binding.incoming(on))
    else:
        target = object_top(world, on)
    return Primitive(PrimitiveKind.PLACE, obj, target=target, approaches=b.grasp)


def _support_name(binding: Binding, obj: str) -> str:
    kind = binding.kinds.get(obj)
    if kind == "tables":
        return "table"
    if kind is None:
        return obj
    return binding.scene_names[obj]


def _tight_window(world, target, container: str, obj: str):
    """The packing sampler: the part of a container's floor, along its long axis, where ``obj``
    goes pressed against the wall or the objects already in it, in the first gap from the low end
    that it fits (bottom-left packing); the whole floor when no gap fits (the placement then
    fails and the search backtracks)."""
    c = world.scene.container(container)
    axis = 0 if target.half[0] >= target.half[1] else 1
    lo, hi = target.center[axis] - target.half[axis], target.center[axis] + target.half[axis]
    spans = []
    for o in world.object_names:
        if o == obj:
            continue
        pos, _ = world.object_pose(o)
        if not c.contains(float(pos[0]), float(pos[1])):
            continue
        sx, sy = (float(v) for v in world.object_size(o)[:2])
        yaw = _yaw(world, o)
        ext = (
            (abs(math.cos(yaw)) * sx + abs(math.sin(yaw)) * sy) / 2
            if axis == 0
            else (abs(math.sin(yaw)) * sx + abs(math.cos(yaw)) * sy) / 2
        )
        spans.append((float(pos[axis]) - ext, float(pos[axis]) + ext))
    size = world.object_size(obj)
    need = float(max(size[0], size[1])) + 2 * target.clearance + 0.003
    start = lo
    for a, b in [*sorted(spans), (hi, hi)]:
        if a - start >= need:
            center = list(target.center)
            center[axis] = start + need / 2
            half = list(target.half)
            half[axis] = need / 2
            return replace(target, center=tuple(center), half=tuple(half))
        start = max(start, b)
    return target


def _yaw(world, name: str) -> float:
    w, x, y, z = world.object_pose(name)[1]
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
