"""Reading a domain's ``binding.toml``: :func:`read_binding` checks each table (``[domain]``,
``[objects]``, ``[predicates]``, ``[actions]``) against the folder's PDDL domain; every error is a
:class:`~kinotamp.errors.DomainError` naming the file and the field and what would be valid."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from kinotamp.domains.binding.functions import is_ref
from kinotamp.domains.binding.geometric import TEST_OPTIONS, TESTS
from kinotamp.domains.binding.values import (
    BINDING_FILE,
    GRASPS,
    KINDS,
    PACKS,
    PRIMITIVES,
    ActionBinding,
    Binding,
    PredicateBinding,
)
from kinotamp.errors import DomainError, PDDLError

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Domain

__all__ = ["read_binding", "DOMAIN_KEYS", "HOOKS", "ACTION_KEYS"]


def _show(v) -> str:
    t = repr(v)
    return t if len(t) <= 60 else t[:57] + "..."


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
        if v is not None and not is_ref(v):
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
    "fixture",
    "to",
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
    if not isinstance(test, str) or (test not in TESTS and not is_ref(test)):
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
    if prim in ("pick", "place", "push") and obj is None:
        raise r.err(
            f"{where}.object", f"missing: which parameter is the object moved; valid: {', '.join(params)}"
        )
    if prim in ("place", "push") and target is None:
        raise r.err(f"{where}.on", f"missing: where the object goes; valid: {', '.join(params)} or 'table'")
    fixture, to = _articulation(r, spec, prim, where, params, aname)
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
        fixture,
        to,
    )


def _articulation(
    r: _Reader, spec: Mapping, prim: str, where: str, params: list[str], aname: str
) -> tuple[int | None, float | None]:
    """An open's or a close's ``fixture`` (the drawer's parameter index) and ``to`` (m, or None)."""
    fixture = _action_param(r, spec, "fixture", False, where, params, aname)
    assert not isinstance(fixture, str)  # without table_ok: a parameter index or None
    if prim in ("open", "close") and fixture is None:
        raise r.err(
            f"{where}.fixture", f"missing: which parameter is the drawer it moves; valid: {', '.join(params)}"
        )
    to = spec.get("to")
    if to is not None and (not isinstance(to, (int, float)) or isinstance(to, bool) or to < 0):
        raise r.err(
            f"{where}.to", f"expected the joint value to move the drawer to, m (0 or more), got {_show(to)}"
        )
    return fixture, None if to is None else float(to)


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
