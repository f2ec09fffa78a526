"""A domain's binding as values: a :class:`Binding` (which PDDL objects are scene objects, regions,
tables, containers or fixtures; its :class:`PredicateBinding` and :class:`ActionBinding` per
predicate and action) and what the planner asks of it: the geometric atoms of a world state, the
primitive of an action, the actions no motion can carry out."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from kinotamp.domains.binding.functions import resolve
from kinotamp.domains.binding.geometric import TestContext
from kinotamp.domains.binding.primitives import primitive_of
from kinotamp.model.atoms import Atom

if TYPE_CHECKING:
    from kinotamp.motion.refine import Primitive
    from kinotamp.symbolic.pddl import Task
    from kinotamp.world.mujoco_world import World

__all__ = [
    "BINDING_FILE",
    "PRIMITIVES",
    "GRASPS",
    "PACKS",
    "KINDS",
    "PredicateBinding",
    "ActionBinding",
    "Binding",
]

BINDING_FILE = "binding.toml"

PRIMITIVES = ("pick", "place", "push", "open", "close", "none")
GRASPS = ("top", "side")
PACKS = ("spread", "corner", "none", "tight")
KINDS = ("tables", "regions", "containers", "drawers", "fixtures")


_PLACE_TESTS = ("rests-on", "inside", "in-region")  # tests saying an object stands somewhere


@dataclass(frozen=True, slots=True)
class PredicateBinding:
    """How one PDDL predicate is read off the simulated world: a geometric test and its roles."""

    name: str
    test: str  # a name of TESTS, or "module:function" (world, held, *args) -> bool
    roles: tuple[str, ...]
    options: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True, slots=True)
class ActionBinding:
    """How one PDDL action is refined: its motion primitive and which parameters it moves and where."""

    name: str
    primitive: str
    obj: int | None = None  # parameter index of the object moved / acted on
    support: int | str | None = None  # pick: parameter index or "table"
    target: int | str | None = None  # place: parameter index or "table"
    grasp: tuple[str, ...] = ("top",)
    area: tuple[tuple[float, float], tuple[float, float]] | None = None  # ((cx, cy), (hx, hy))
    reach: tuple[float, float, float] | None = None
    clearance: float | None = None
    pack: str | None = None
    function: str = ""  # a custom primitive "module:function" (action args, world) -> Primitive
    fixture: int | None = None  # open, close: parameter index of the drawer
    to: float | None = None  # open, close: the joint value to move it to, m out (None: the default)


@dataclass(frozen=True, slots=True)
class Binding:
    """One domain's binding (see the module docstring)."""

    file: str
    name: str
    folder: str
    pddl_file: str
    pddl_names: tuple[str, ...]
    robot: str
    summary: str
    hooks: Mapping[str, str]  # generator, scene_builder, scene_from_problem, goal_scene, clutter
    default_n: int | None
    n_range: tuple[int, int] | None
    kinds: Mapping[str, str]  # PDDL object -> "tables" | "regions" | "containers" | "drawers" | "fixtures"
    scene_names: Mapping[str, str]  # PDDL object -> scene name (regions, containers, drawers, fixtures)
    predicates: Mapping[str, PredicateBinding]
    actions: Mapping[str, ActionBinding]
    constant_types: Mapping[str, str]
    pred_types: Mapping[str, tuple[str, ...]]
    type_parents: Mapping[str, str | None]
    object_types: Mapping[str, str] = field(default_factory=dict)  # the task's, once bound
    goal: frozenset[str] = frozenset()  # the task's goal atoms, once bound

    # -- what the planner asks ----------------------------------------------------------------

    @property
    def GEOMETRIC(self) -> tuple[str, ...]:  # noqa: N802 (the binding protocol's name)
        """The predicates read off the simulated world (the others are only symbolic)."""
        return tuple(self.predicates)

    @property
    def TABLE_AREA(self) -> tuple[tuple[float, float], tuple[float, float]] | None:  # noqa: N802
        """The first table area a place action puts objects on (for prompts), or None."""
        return next((a.area for a in self.actions.values() if a.area is not None), None)

    def for_task(self, task: Task) -> Binding:
        """This binding with the task's object types (to enumerate only well-typed atoms)."""
        return replace(self, object_types=dict(task.objects), goal=frozenset(task.goal_pos))

    def incoming(self, place: str) -> tuple[str, ...]:
        """The objects the goal puts on, in or into the region, container or table ``place`` (PDDL
        name, or ``"table"``): the first argument of each goal atom whose predicate is bound to
        ``rests-on``, ``inside`` or ``in-region`` with ``place`` as its second; for the table, also
        those of ``on-table`` atoms and of atoms naming any of the binding's tables."""
        table = place == "table" or self.kinds.get(place) == "tables"
        out = []
        for text in sorted(self.goal):
            atom = Atom.parse(text)
            p = self.predicates.get(atom.pred)
            if p is None:
                continue
            if table and p.test == "on-table" and len(atom.args) == 1:
                out.append(atom.args[0])
            elif p.test in _PLACE_TESTS and len(atom.args) == 2:
                if atom.args[1] == place or (table and self.kinds.get(atom.args[1]) == "tables"):
                    out.append(atom.args[0])
        return tuple(out)

    def hook(self, name: str) -> Callable | None:
        """The binding's hook ``name`` (generator, scene builder, ...) resolved to a function; None if
        unset."""
        ref = self.hooks.get(name)
        return resolve(ref, self.folder) if ref else None

    def movable(self, objects: Iterable[str]) -> list[str]:
        """The PDDL objects that stand for free scene objects: every one not declared otherwise."""
        return [o for o in objects if o not in self.kinds]

    def _is_a(self, obj: str, typ: str) -> bool:
        t: str | None = self.object_types.get(obj) or self.constant_types.get(obj)
        if t is None:
            return True  # a problem object whose type is not known here
        while t is not None:
            if t == typ:
                return True
            t = self.type_parents.get(t)
        return False

    def _candidates(self, role: str, world) -> list[str]:
        objs = list(world.object_names)
        known = {**self.constant_types, **self.object_types} if self.object_types else None
        # the task's own regions, containers, tables and fixtures (a binding may name more)
        by = {
            k: [o for o, kk in self.kinds.items() if kk == k and (known is None or o in known)] for k in KINDS
        }
        if role == "object":
            return objs
        if role == "region":
            return by["regions"]
        if role == "container":
            return by["containers"] + by["drawers"]
        if role == "drawer":
            return by["drawers"]
        if role == "support":
            return objs + by["regions"] + by["containers"] + by["drawers"] + by["tables"]
        return objs + by["regions"] + by["containers"] + by["drawers"] + by["tables"] + by["fixtures"]

    def abstract(self, world: World) -> frozenset[str]:
        """The geometric atoms that the world's continuous state makes true."""
        import itertools

        ctx = TestContext(world, self)
        atoms = set()
        for p in self.predicates.values():
            types = self.pred_types.get(p.name, ())
            cands = []
            for i, role in enumerate(p.roles):
                typ = types[i] if i < len(types) else "object"
                cands.append([o for o in self._candidates(role, world) if self._is_a(o, typ)])
            for args in itertools.product(*cands):
                if ctx.test(p, args):
                    atoms.add(Atom(p.name, *args))
        return frozenset(atoms)

    def impossible_actions(self, task: Task) -> dict[str, str]:
        """The ground actions of ``task`` that no motion can carry out, with why: a pick or a place
        whose object is also its support or its target (``drop-on-item can can``, possible in a
        domain without ``(not (= ?x ?y))``)."""
        out: dict[str, str] = {}
        for a in task.actions:
            act = Atom.parse(a.name)
            b = self.actions.get(act.pred)
            if b is None or b.function or b.obj is None or b.primitive not in ("pick", "place", "push"):
                continue
            other = b.support if b.primitive == "pick" else b.target
            if isinstance(other, int) and act.args[other] == act.args[b.obj]:
                role = "support" if b.primitive == "pick" else "target"
                out[a.name] = (
                    f"its object {act.args[b.obj]} is also its {role}: a body cannot be "
                    f"{'picked off' if role == 'support' else 'placed on'} itself"
                )
        return out

    def primitive(self, action: str, world: World) -> Primitive:
        """The motion primitive of a ground action
        (:func:`~kinotamp.domains.binding.primitives.primitive_of`)."""
        return primitive_of(self, action, world)
