"""A domain's binding, read from its ``binding.toml``: which PDDL objects are scene objects,
regions, tables, containers or fixtures; which predicates are geometric and by which test; which
motion primitive each action schema becomes. The schema is documented in ``docs/domains.md``.

Every error names the file and the field and what would be valid (:class:`DomainError`, exit 3).
A :class:`Binding` is plain data (it pickles into worker processes); the Python functions it names
(``"module:function"``) are imported when first used.
"""

from __future__ import annotations

import importlib
import math
import sys
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

from kinotamp.errors import DomainError, PDDLError
from kinotamp.model.atoms import Atom

if TYPE_CHECKING:
    from kinotamp.motion.refine import Primitive
    from kinotamp.symbolic.pddl import Domain, Task
    from kinotamp.world.mujoco_world import World

__all__ = [
    "TESTS",
    "PRIMITIVES",
    "GRASPS",
    "PredicateBinding",
    "ActionBinding",
    "Binding",
    "read_binding",
    "resolve",
    "BINDING_FILE",
]

BINDING_FILE = "binding.toml"


class _PlaceOptions(TypedDict, total=False):
    """The placement options an action binding sets (the target's defaults otherwise)."""

    clearance: float
    pack: str


# Geometric tests: name -> the roles of its arguments, in the predicate's argument order.
# "object": a scene object; "support": a scene object, region, container or the table;
# "region"; "container"; "place": any of the above or a fixture (for near).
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
}
TEST_OPTIONS = {"near": {"distance": 0.1}}
PRIMITIVES = ("pick", "place", "none")
GRASPS = ("top", "side")
PACKS = ("spread", "corner", "none", "tight")
KINDS = ("tables", "regions", "containers", "fixtures")


def _show(v) -> str:
    t = repr(v)
    return t if len(t) <= 60 else t[:57] + "..."


@cache
def resolve(ref: str, folder: str = "") -> Callable:
    """The Python function ``"module:function"`` names; ``folder`` (a domain's own folder) is
    searched first, so a domain may ship its own module beside its binding."""
    mod_name, _, fn = ref.partition(":")
    if folder and folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as e:
        raise DomainError(f"cannot import module '{mod_name}' of '{ref}': {e}") from None
    f = getattr(mod, fn, None)
    if not callable(f):
        raise DomainError(f"module '{mod_name}' has no function '{fn}' (named by '{ref}')")
    return f


def _is_ref(v: str) -> bool:
    mod, sep, fn = v.partition(":")
    return bool(sep and mod and fn and fn.isidentifier() and all(p.isidentifier() for p in mod.split(".")))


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
    kinds: Mapping[str, str]  # PDDL object -> "tables" | "regions" | "containers" | "fixtures"
    scene_names: Mapping[str, str]  # PDDL object -> scene name (regions, containers, fixtures)
    predicates: Mapping[str, PredicateBinding]
    actions: Mapping[str, ActionBinding]
    constant_types: Mapping[str, str]
    pred_types: Mapping[str, tuple[str, ...]]
    type_parents: Mapping[str, str | None]
    object_types: Mapping[str, str] = field(default_factory=dict)  # the task's, once bound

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
        return replace(self, object_types=dict(task.objects))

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
        by = {k: [o for o, kk in self.kinds.items() if kk == k] for k in KINDS}
        if role == "object":
            return objs
        if role == "region":
            return by["regions"]
        if role == "container":
            return by["containers"]
        if role == "support":
            return objs + by["regions"] + by["containers"] + by["tables"]
        return objs + by["regions"] + by["containers"] + by["tables"] + by["fixtures"]

    def abstract(self, world: World) -> frozenset[str]:
        """The geometric atoms that the world's continuous state makes true."""
        import itertools

        ctx = _TestContext(world, self)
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
            if b is None or b.function or b.obj is None or b.primitive not in ("pick", "place"):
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
        """The motion primitive of a ground action."""
        from kinotamp.motion.placements import object_top, region_top, table_area
        from kinotamp.motion.refine import Primitive, PrimitiveKind

        act = Atom.parse(action)  # a ground action "verb arg ..." read as an atom
        schema, args = act.pred, list(act.args)
        b = self.actions.get(schema)
        if b is None:
            raise ValueError(f"{self.name} has no motion for action '{action}'")
        if b.function:
            return resolve(b.function, self.folder)(args, world)
        obj = args[b.obj] if b.obj is not None else ""
        if b.primitive == "none":
            return Primitive(PrimitiveKind.NONE, obj)
        if b.primitive == "pick":
            support = "table"
            if b.support is not None and b.support != "table":
                assert isinstance(b.support, int)  # read_binding: a parameter index, "table" or None
                support = self._support_name(args[b.support])
            return Primitive(PrimitiveKind.PICK, obj, support=support, approaches=b.grasp)
        on = "table"
        if b.target != "table":
            assert isinstance(b.target, int)  # read_binding: a parameter index or "table" for a place
            on = args[b.target]
        kind = "tables" if on == "table" else self.kinds.get(on, "objects")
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
            target = region_top(world, self.scene_names[on])
            if opts:
                target = replace(target, **opts)
        elif kind == "containers":
            from kinotamp.motion.placements import container_target

            tight = opts.get("pack") == "tight"
            if tight:
                opts["pack"] = "corner"
            target = container_target(world, self.scene_names[on], **opts)
            if tight:
                target = _tight_window(world, target, self.scene_names[on], obj)
        else:
            target = object_top(world, on)
        return Primitive(PrimitiveKind.PLACE, obj, target=target, approaches=b.grasp)

    def _support_name(self, obj: str) -> str:
        kind = self.kinds.get(obj)
        if kind == "tables":
            return "table"
        if kind is None:
            return obj
        return self.scene_names[obj]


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


class _TestContext:
    """The geometric tests for one world state (the held objects found once)."""

    def __init__(self, world, binding: Binding) -> None:
        from kinotamp.world import abstraction as geo

        self.world, self.b, self.geo = world, binding, geo
        self.held = geo.held_objects(world)
        self._on: dict[tuple[str, str], bool] = {}

    def on_object(self, a: str, b: str) -> bool:
        key = (a, b)
        if key not in self._on:
            self._on[key] = self.geo.rests_on_object(self.world, a, b, self.held)
        return self._on[key]

    def test(self, p: PredicateBinding, args: tuple[str, ...]) -> bool:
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
        if t in ("rests-on", "in-region", "inside"):
            kind = self.b.kinds.get(args[1])
            if kind == "tables":
                return self.on_table(args[0])
            if kind == "regions":
                return geo.rests_in_region(w, args[0], self.b.scene_names[args[1]], held)
            if kind == "containers":
                return self.in_container(args[0], self.b.scene_names[args[1]])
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


# -- reading ----------------------------------------------------------------------------------


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def err(self, where: str, msg: str) -> DomainError:
        return DomainError(f"{self.path}: {where}: {msg}")

    def table(self, d: Mapping, key: str, where: str) -> Mapping:
        v = d.get(key, {})
        if not isinstance(v, Mapping):
            raise self.err(f"{where}{key}", f"expected a table, got {_show(v)}")
        return v

    def keys(self, d: Mapping, allowed, where: str) -> None:
        for k in d:
            if k not in allowed:
                raise self.err(f"{where}{k}", f"unknown field; valid: {', '.join(allowed)}")

    def string(self, d: Mapping, key: str, where: str, default: str | None = None) -> str | None:
        v = d.get(key, default)
        if v is not None and not isinstance(v, str):
            raise self.err(f"{where}{key}", f"expected a string, got {_show(v)}")
        return v

    def ref(self, d: Mapping, key: str, where: str) -> str | None:
        v = self.string(d, key, where)
        if v is not None and not _is_ref(v):
            raise self.err(
                f"{where}{key}", f"expected a Python function as 'module:function', got {_show(v)}"
            )
        return v

    def numbers(self, v, n: int, where: str) -> tuple[float, ...]:
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        ):
            raise self.err(where, f"expected a list of {n} numbers, got {_show(v)}")
        return tuple(float(x) for x in v)


DOMAIN_KEYS = (
    "name",
    "pddl",
    "pddl_names",
    "robot",
    "summary",
    "default_n",
    "n_range",
    "generator",
    "scene_builder",
    "scene_from_problem",
    "goal_scene",
    "clutter",
)
HOOKS = ("generator", "scene_builder", "scene_from_problem", "goal_scene", "clutter")
ACTION_KEYS = (
    "primitive",
    "object",
    "support",
    "on",
    "grasp",
    "area",
    "reach",
    "clearance",
    "pack",
    "function",
)


def read_binding(folder: str | Path) -> Binding:
    """Read and check ``folder/binding.toml`` against ``folder``'s PDDL domain."""
    folder = Path(folder)
    path = folder / BINDING_FILE
    r = _Reader(path)
    data = _load_binding_toml(folder, path)
    r.keys(data, ("domain", "objects", "predicates", "actions"), "")
    head = _read_domain_table(r, data, folder, path)
    dom = head.dom
    kinds, scene_names = _read_objects(r, data)
    preds = {
        pname: _read_predicate(r, dom, pname, spec) for pname, spec in r.table(data, "predicates", "").items()
    }
    acts = {aname: _read_action(r, dom, aname, spec) for aname, spec in r.table(data, "actions", "").items()}
    unbound = [a for a in dom.actions if a not in acts]
    if unbound:
        need = f"every action needs a primitive ({', '.join(PRIMITIVES)})"
        raise r.err(f"actions.{unbound[0]}", f"missing: {need}; unbound: {', '.join(unbound)}")
    return Binding(
        str(path),
        head.name,
        str(folder.resolve()),
        str(head.pddl_file),
        tuple(n.lower() for n in head.names),
        head.robot,
        head.summary,
        head.hooks,
        head.default_n,
        head.n_range,
        kinds,
        scene_names,
        preds,
        acts,
        dict(dom.constants),
        {k: tuple(v) for k, v in dom.predicates.items()},
        dict(dom.types),
    )


def _load_binding_toml(folder: Path, path: Path) -> dict:
    """The TOML data of ``path`` (``folder``'s binding file); a missing or unreadable file or bad
    TOML is a :class:`DomainError` naming it."""
    if not folder.is_dir():
        raise DomainError(f"{folder}: not a folder (a domain folder holds domain.pddl and {BINDING_FILE})")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DomainError(f"{path}: missing (a domain folder holds domain.pddl and {BINDING_FILE})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DomainError(f"{path}: cannot read it: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise DomainError(f"{path}: not valid TOML: {e}") from None


@dataclass(frozen=True)
class _DomainTable:
    """What a binding's ``[domain]`` table says, with the PDDL domain it names parsed."""

    dom: Domain
    pddl_file: Path
    name: str
    names: list[str]
    robot: str
    summary: str
    hooks: dict[str, str]
    default_n: int | None
    n_range: tuple[int, int] | None


def _read_domain_table(r: _Reader, data: dict, folder: Path, path: Path) -> _DomainTable:
    """The ``[domain]`` table checked, and its PDDL file parsed."""
    from kinotamp.symbolic.pddl import parse_domain

    d = r.table(data, "domain", "")
    r.keys(d, DOMAIN_KEYS, "domain.")
    pddl_file = folder / (r.string(d, "pddl", "domain.", "domain.pddl") or "domain.pddl")
    try:
        dom = parse_domain(pddl_file)
    except PDDLError as e:
        raise DomainError(f"{path}: domain.pddl: {e}") from None
    except OSError as e:
        raise DomainError(f"{path}: domain.pddl: cannot read {pddl_file}: {e}") from None
    name = r.string(d, "name", "domain.", folder.name) or folder.name
    if not name.replace("-", "").replace("_", "").isalnum():
        raise r.err("domain.name", f"use letters, digits, '-' and '_', got {_show(name)}")
    names = d.get("pddl_names", [dom.name])
    if not isinstance(names, list) or not all(isinstance(x, str) for x in names) or not names:
        raise r.err("domain.pddl_names", f"expected a list of PDDL domain names, got {_show(names)}")
    robot = r.string(d, "robot", "domain.")
    if not robot:
        raise r.err("domain.robot", "missing: the robot this domain's scenes use (see 'kinotamp robots')")
    summary = r.string(d, "summary", "domain.", "") or ""
    hooks = {h: v for h in HOOKS if (v := r.ref(d, h, "domain.")) is not None}
    default_n = d.get("default_n")
    if default_n is not None and (
        not isinstance(default_n, int) or isinstance(default_n, bool) or default_n < 1
    ):
        raise r.err("domain.default_n", f"expected a positive whole number, got {_show(default_n)}")
    n_range = None
    if "n_range" in d:
        lo, hi = r.numbers(d["n_range"], 2, "domain.n_range")
        n_range = (int(lo), int(hi))
    return _DomainTable(dom, pddl_file, name, names, robot, summary, hooks, default_n, n_range)


def _read_objects(r: _Reader, data: dict) -> tuple[dict[str, str], dict[str, str]]:
    """The ``[objects]`` table: each declared PDDL object's kind, and its scene name."""
    objs = r.table(data, "objects", "")
    r.keys(objs, KINDS, "objects.")
    kinds: dict[str, str] = {}
    scene_names: dict[str, str] = {}
    for kind in KINDS:
        listed: object = objs.get(kind, [])
        if isinstance(listed, list) and all(isinstance(x, str) for x in listed):
            listed = {x: x for x in listed}
        if not isinstance(listed, Mapping) or not all(isinstance(x, str) for x in listed.values()):
            want = "a list of PDDL objects or a table PDDL object = scene name"
            raise r.err(f"objects.{kind}", f"expected {want}, got {_show(listed)}")
        for o, scene_name in listed.items():
            if o in kinds:
                raise r.err(f"objects.{kind}", f"'{o}' is already one of objects.{kinds[o]}")
            kinds[o], scene_names[o] = kind, scene_name
    return kinds, scene_names


def _read_predicate(r: _Reader, dom: Domain, pname: str, spec: object) -> PredicateBinding:
    """One entry of ``[predicates]``: a test name (or a table with its options) for a predicate of
    the domain, its arity checked against the test's."""
    where = f"predicates.{pname}"
    if pname not in dom.predicates:
        raise r.err(
            where,
            f"the domain has no predicate '{pname}'; its predicates: {', '.join(sorted(dom.predicates))}",
        )
    opts: dict = {}
    if isinstance(spec, Mapping):
        allowed = ("test", *TEST_OPTIONS.get(str(spec.get("test")), {}))
        r.keys(spec, allowed, where + ".")
        test = spec.get("test")
        for k in allowed[1:]:
            if k in spec:
                v = spec[k]
                if not isinstance(v, (int, float)) or isinstance(v, bool) or v <= 0:
                    raise r.err(f"{where}.{k}", f"expected a positive number, got {_show(v)}")
                opts[k] = float(v)
        where += ".test"
    else:
        test = spec
    valid_tests = ", ".join(TESTS) + " or a Python function 'module:function'"
    if not isinstance(test, str) or (test not in TESTS and not _is_ref(test)):
        raise r.err(where, f"unknown geometric test {_show(test)}; valid: {valid_tests}")
    arity = len(dom.predicates[pname])
    if test in TESTS:
        roles = TESTS[test]
        if len(roles) != arity:
            same = ", ".join(t for t, rr in TESTS.items() if len(rr) == arity) or "none"
            msg = f"test '{test}' takes {len(roles)} argument(s) but '{pname}' has {arity}"
            raise r.err(where, f"{msg}; tests with {arity}: {same}")
        full = {**TEST_OPTIONS.get(test, {}), **opts}
    else:
        roles, full = ("place",) * arity, opts
    return PredicateBinding(pname, test, roles, tuple(sorted(full.items())))


def _read_action(r: _Reader, dom: Domain, aname: str, spec: object) -> ActionBinding:
    """One entry of ``[actions]``: the primitive (or function) of an action of the domain, which
    parameters it moves and where, and the primitive's options."""
    where = f"actions.{aname}"
    if aname not in dom.actions:
        raise r.err(
            where, f"the domain has no action '{aname}'; its actions: {', '.join(sorted(dom.actions))}"
        )
    if not isinstance(spec, Mapping):
        raise r.err(where, f"expected a table with 'primitive' ({', '.join(PRIMITIVES)}), got {_show(spec)}")
    r.keys(spec, ACTION_KEYS, where + ".")
    params = [v for v, _ in dom.actions[aname].parameters]
    fn = r.ref(spec, "function", where + ".") or ""
    prim = spec.get("primitive", "custom" if fn else None)
    if not fn and prim not in PRIMITIVES:
        valid = f"{', '.join(PRIMITIVES)} (or 'function' = 'module:function')"
        raise r.err(f"{where}.primitive", f"unknown primitive {_show(prim)}; valid: {valid}")
    obj = _action_param(r, spec, "object", False, where, params, aname)
    assert not isinstance(obj, str)  # without table_ok: a parameter index or None
    support = _action_param(r, spec, "support", True, where, params, aname)
    target = _action_param(r, spec, "on", True, where, params, aname)
    if prim in ("pick", "place") and obj is None:
        raise r.err(
            f"{where}.object", f"missing: which parameter is the object moved; valid: {', '.join(params)}"
        )
    if prim == "place" and target is None:
        raise r.err(f"{where}.on", f"missing: where the object goes; valid: {', '.join(params)} or 'table'")
    grasp = spec.get("grasp", ["top"])
    if isinstance(grasp, str):
        grasp = [grasp]
    if not isinstance(grasp, list) or not grasp or any(g not in GRASPS for g in grasp):
        raise r.err(f"{where}.grasp", f"expected grasp families from {', '.join(GRASPS)}, got {_show(grasp)}")
    area, reach = _area_and_reach(r, spec, where)
    clearance = spec.get("clearance")
    if clearance is not None and (not isinstance(clearance, (int, float)) or clearance < 0):
        raise r.err(f"{where}.clearance", f"expected a distance in m of 0 or more, got {_show(clearance)}")
    pack = r.string(spec, "pack", where + ".")
    if pack is not None and pack not in PACKS:
        raise r.err(f"{where}.pack", f"unknown packing {_show(pack)}; valid: {', '.join(PACKS)}")
    return ActionBinding(
        aname,
        prim,
        obj,
        support,
        target,
        tuple(grasp),
        area,
        reach,
        None if clearance is None else float(clearance),
        pack,
        fn,
    )


def _action_param(
    r: _Reader, spec: Mapping, key: str, table_ok: bool, where: str, params: list[str], aname: str
) -> int | str | None:
    """The parameter ``spec[key]`` names, as its index (or ``"table"`` where ``table_ok``); None
    when unset."""
    v = spec.get(key)
    if v is None:
        return None
    if table_ok and v == "table":
        return "table"
    if isinstance(v, str) and v.lower() in params:
        return params.index(v.lower())
    valid = ", ".join(params) + (" or 'table'" if table_ok else "")
    raise r.err(f"{where}.{key}", f"{_show(v)} is not a parameter of '{aname}'; valid: {valid or 'none'}")


def _area_and_reach(
    r: _Reader, spec: Mapping, where: str
) -> tuple[tuple[tuple[float, float], tuple[float, float]] | None, tuple[float, float, float] | None]:
    """An action's put-down ``area`` (centre and half-extents) and ``reach``, where it sets them."""
    area: tuple[tuple[float, float], tuple[float, float]] | None = None
    if "area" in spec:
        a = r.table(spec, "area", where + ".")
        r.keys(a, ("center", "half"), f"{where}.area.")
        if "center" not in a or "half" not in a:
            raise r.err(f"{where}.area", "expected center = [x, y] and half = [hx, hy]")
        cx, cy = r.numbers(a["center"], 2, f"{where}.area.center")
        hx, hy = r.numbers(a["half"], 2, f"{where}.area.half")
        area = ((cx, cy), (hx, hy))
    reach: tuple[float, float, float] | None = None
    if "reach" in spec:
        rx, ry, rr = r.numbers(spec["reach"], 3, f"{where}.reach")
        reach = (rx, ry, rr)
    return area, reach
