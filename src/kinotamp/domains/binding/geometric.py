"""The geometric tests a binding's predicates are read off the world with: :data:`TESTS` (each
test's argument roles), :data:`TEST_OPTIONS` (their options' defaults) and :class:`TestContext`,
which runs them on one world state (:meth:`Binding.abstract
<kinotamp.domains.binding.values.Binding.abstract>`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from kinotamp.domains.binding.functions import resolve

if TYPE_CHECKING:
    from kinotamp.domains.binding.values import Binding, PredicateBinding

__all__ = ["TESTS", "TEST_OPTIONS", "TestContext"]

# Geometric tests: name -> the roles of its arguments, in the predicate's argument order.
# "object": a scene object; "support": a scene object, region, container or the table;
# "region"; "container" (a walled container or a drawer); "drawer"; "place": any of the above or a
# fixture (for near).
TESTS: dict[str, tuple[str, ...]] = {
    "rests-on": ("object", "support"),  # on an object's top, a region, in a container, or the table
    "on-object": ("object", "object"),
    "in-region": ("object", "region"),
    "inside": ("object", "container"),
    "on-table": ("object",),
    "held": ("object",),
    "hand-empty": (),
    "clear": ("object",),
    "upright": ("object",),
    "near": ("object", "place"),
    "open": ("drawer",),  # its slide joint at least its open_at
    "closed": ("drawer",),  # at most its closed_at
}
TEST_OPTIONS = {"near": {"distance": 0.1}}


class TestContext:
    """The geometric tests for one world state (the held objects found once)."""

    def __init__(self, world, binding: Binding) -> None:
        from kinotamp.world import abstraction as geo

        self.world, self.b, self.geo = world, binding, geo
        self.held = geo.held_objects(world)
        self._on: dict[tuple[str, str], bool] = {}

    def on_object(self, a: str, b: str) -> bool:
        """``a`` rests on the object ``b`` (each pair tested once)."""
        key = (a, b)
        if key not in self._on:
            self._on[key] = self.geo.rests_on_object(self.world, a, b, self.held)
        return self._on[key]

    def test(self, p: PredicateBinding, args: tuple[str, ...]) -> bool:
        """Whether the bound predicate ``p`` holds of ``args`` (PDDL objects) in this world state."""
        geo, w, held, t = self.geo, self.world, self.held, p.test
        if t == "held":
            return args[0] in held
        if t == "hand-empty":
            return not held
        if t == "on-table":
            return self.on_table(args[0])
        if t == "on-object":
            return self.on_object(args[0], args[1])
        if t == "clear":
            return args[0] not in held and not any(self.on_object(x, args[0]) for x in w.object_names)
        if t == "upright":
            return w.tilt(args[0]) <= geo.TILT_TOL
        if t in ("open", "closed"):
            if self.b.kinds.get(args[0]) != "drawers":
                return False
            name = self.b.scene_names[args[0]]
            return geo.drawer_open(w, name) if t == "open" else geo.drawer_closed(w, name)
        if t in ("rests-on", "in-region", "inside"):
            kind = self.b.kinds.get(args[1])
            if kind == "tables":
                return self.on_table(args[0])
            if kind == "regions":
                return geo.rests_in_region(w, args[0], self.b.scene_names[args[1]], held)
            if kind == "containers":
                return self.in_container(args[0], self.b.scene_names[args[1]])
            if kind == "drawers":
                return geo.rests_in_drawer(w, args[0], self.b.scene_names[args[1]], self.held)
            if kind is None:
                return self.on_object(args[0], args[1])
            return False
        if t == "near":
            if args[0] == args[1]:
                return False
            dist = dict(p.options).get("distance", 0.1)
            return self._xy_distance(args[0], args[1]) <= dist
        return bool(resolve(t, self.b.folder)(w, held, *args))

    def on_table(self, a: str) -> bool:
        """``a`` stands on the bare table top: not on a region, an object, or in a container."""
        w = self.world
        if not self.geo.rests_on_table(w, a, self.held):
            return False
        if not w.scene.containers:
            return True
        pos, _ = w.object_pose(a)
        x, y = float(pos[0]), float(pos[1])
        return not any(
            abs(x - c.center[0]) <= c.size[0] / 2 and abs(y - c.center[1]) <= c.size[1] / 2
            for c in w.scene.containers
        )

    def in_container(self, a: str, name: str) -> bool:
        """``a`` stands upright on the container's floor, its centre inside the walls."""
        geo, w = self.geo, self.world
        if a in self.held or w.tilt(a) > geo.TILT_TOL:
            return False
        c = w.scene.container(name)
        if abs(geo.bottom_z(w, a) - (w.scene.table_top + c.floor)) > geo.Z_TOL:
            return False
        pos, _ = w.object_pose(a)
        return c.contains(float(pos[0]), float(pos[1]))

    def _xy_distance(self, a: str, b: str) -> float:
        w = self.world
        pa = w.object_pose(a)[0]
        kind = self.b.kinds.get(b)
        if kind is None:
            pb = w.object_pose(b)[0][:2]
        elif kind == "regions":
            pb = w.scene.region(self.b.scene_names[b]).center
        elif kind == "tables":
            pb = w.scene.table.pos[:2]
        else:
            name = self.b.scene_names[b]
            box = next((f for f in w.scene.fixtures if f.name == name), None)
            if box is None:
                return math.inf
            pb = box.pos[:2]
        return math.dist((float(pa[0]), float(pa[1])), (float(pb[0]), float(pb[1])))
