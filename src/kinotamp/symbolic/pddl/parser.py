"""The PDDL parser: a domain file into a :class:`~kinotamp.symbolic.pddl.lifted.Domain` and a
problem file, against its domain, into a :class:`~kinotamp.symbolic.pddl.lifted.Problem`.

It reads the sections of the lexer's s-expression (:mod:`kinotamp.symbolic.pddl.lexer`) in
order, declares the types, constants, predicates and actions, and has every formula checked by
:mod:`kinotamp.symbolic.pddl.typecheck` as it reads it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.symbolic.pddl.lexer import Expr, SList, Source, Sym, expect_list, expect_sym, read_sexpr
from kinotamp.symbolic.pddl.lifted import ROOT_TYPE, ActionSchema, Atom, Domain, Literal, Problem
from kinotamp.symbolic.pddl.typecheck import check_requirements, formula, typed_list

__all__ = ["parse_domain", "parse_problem"]

# --------------------------------------------------------------------------------------------
# Domain parsing


def _header(src: Source, top: SList, kind: str) -> tuple[str, tuple[Expr, ...]]:
    items = top.items
    if not items or not isinstance(items[0], Sym) or items[0].text != "define":
        raise src.error("expected '(define ...' at the start of the file", items[0] if items else top)
    if len(items) < 2 or not isinstance(items[1], SList) or len(items[1].items) != 2:
        raise src.error(f"expected '({kind} NAME)' after 'define'", items[1] if len(items) > 1 else top)
    head = items[1]
    k, name = head.items
    if not isinstance(k, Sym) or k.text != kind:
        other = "problem" if kind == "domain" else "domain"
        found = k.text if isinstance(k, Sym) else "a list"
        hint = f" (this looks like a {other} file)" if found == other else ""
        raise src.error(f"expected '({kind} NAME)', found '({found} ...)'{hint}", head)
    name_sym = expect_sym(src, name, f"a {kind} name")
    return name_sym.text, items[2:]


class _DomainBuilder:
    def __init__(self, src: Source) -> None:
        self.src = src
        self.requirements: set[str] = {":strips"}
        self.types: dict[str, str | None] = {ROOT_TYPE: None}
        self.constants: dict[str, str] = {}
        self.predicates: dict[str, tuple[str, ...]] = {}
        self.actions: dict[str, ActionSchema] = {}

    @property
    def typing(self) -> bool:
        return ":typing" in self.requirements

    def build(self) -> Domain:
        src = self.src
        name, sections = _header(src, read_sexpr(src), "domain")
        order = {":requirements": 0, ":types": 1, ":constants": 2, ":predicates": 3, ":action": 4}
        last = -1
        for sec in sections:
            sec = expect_list(src, sec, "a domain section such as '(:predicates ...)'")
            if not sec.items or not isinstance(sec.items[0], Sym):
                raise src.error("expected a section keyword such as ':predicates'", sec)
            key = sec.items[0].text
            if key not in order:
                if key in (":functions", ":derived", ":durative-action", ":constraints"):
                    raise src.error(f"section '{key}' is outside the supported STRIPS fragment", sec)
                raise src.error(
                    f"unknown domain section '{key}'; expected one of :requirements, :types, "
                    ":constants, :predicates, :action",
                    sec,
                )
            if order[key] < last and key != ":action":
                raise src.error(f"section '{key}' must come before the sections that precede it here", sec)
            last = max(last, order[key])
            getattr(self, "_" + key[1:])(sec)
        return Domain(
            name=name,
            requirements=frozenset(self.requirements),
            types=dict(self.types),
            constants=dict(self.constants),
            predicates=dict(self.predicates),
            actions=dict(self.actions),
            source=src.name,
        )

    def _requirements(self, sec: SList) -> None:
        self.requirements |= check_requirements(self.src, sec)

    def _types(self, sec: SList) -> None:
        if not self.typing:
            raise self.src.error("section ':types' needs ':typing' in :requirements", sec)
        entries = typed_list(self.src, sec.items[1:], ":types", True)
        declared = {s.text for s, _, _ in entries} | {ROOT_TYPE}
        for sym, parent, ptok in entries:
            if sym.text == ROOT_TYPE:
                if parent != ROOT_TYPE:
                    raise self.src.error("the root type 'object' cannot have a parent type", sym)
                continue
            if parent not in declared and parent not in self.types:
                raise self.src.error(f"unknown parent type '{parent}' of type '{sym.text}'", ptok or sym)
            if sym.text in self.types and self.types[sym.text] != parent:
                raise self.src.error(f"type '{sym.text}' declared twice with different parents", sym)
            self.types[sym.text] = parent
        for sym, _, _ in entries:  # a type hierarchy must be a tree that reaches the root
            seen: set[str] = set()
            t: str | None = sym.text
            while t is not None:
                if t in seen:
                    raise self.src.error(f"type '{sym.text}' is part of a cycle of parent types", sym)
                seen.add(t)
                t = self.types.get(t)

    def _type_of(self, tok: Expr | None, name: str, fallback: Expr) -> str:
        if name not in self.types:
            known = ", ".join(sorted(self.types))
            raise self.src.error(f"unknown type '{name}'; declared types: {known}", tok or fallback)
        return name

    def _constants(self, sec: SList) -> None:
        for sym, t, ttok in typed_list(self.src, sec.items[1:], ":constants", self.typing):
            if sym.text.startswith("?"):
                raise self.src.error(f"constant '{sym.text}' cannot start with '?'", sym)
            if sym.text in self.constants:
                raise self.src.error(f"constant '{sym.text}' declared twice", sym)
            self.constants[sym.text] = self._type_of(ttok, t, sym)

    def _predicates(self, sec: SList) -> None:
        for p in sec.items[1:]:
            p = expect_list(self.src, p, "a predicate declaration such as '(on ?x ?y)'")
            if not p.items:
                raise self.src.error("empty predicate declaration", p)
            name = expect_sym(self.src, p.items[0], "a predicate name").text
            if name in self.predicates:
                raise self.src.error(f"predicate '{name}' declared twice", p)
            if name == "=":
                raise self.src.error("'=' is built in and cannot be declared as a predicate", p)
            args = typed_list(self.src, p.items[1:], f"predicate '{name}'", self.typing)
            for sym, _, _ in args:
                if not sym.text.startswith("?"):
                    raise self.src.error(
                        f"expected a variable such as '?x' in predicate '{name}', found '{sym.text}'", sym
                    )
            self.predicates[name] = tuple(self._type_of(tt, t, s) for s, t, tt in args)

    def _action(self, sec: SList) -> None:
        src = self.src
        items = sec.items
        if len(items) < 2:
            raise src.error("expected an action name after ':action'", sec)
        name = expect_sym(src, items[1], "an action name").text
        if name in self.actions:
            raise src.error(f"action '{name}' declared twice", items[1])
        fields: dict[str, Expr] = {}
        i = 2
        while i < len(items):
            key = expect_sym(src, items[i], "':parameters', ':precondition' or ':effect'")
            if key.text not in (":parameters", ":precondition", ":effect"):
                raise src.error(
                    f"unknown action field '{key.text}' in action '{name}'; expected ':parameters', "
                    "':precondition' or ':effect'",
                    key,
                )
            if i + 1 >= len(items):
                raise src.error(f"'{key.text}' of action '{name}' has no value", key)
            if key.text in fields:
                raise src.error(f"'{key.text}' given twice in action '{name}'", key)
            fields[key.text] = items[i + 1]
            i += 2
        params: list[tuple[str, str]] = []
        if ":parameters" in fields:
            plist = expect_list(src, fields[":parameters"], "a parameter list")
            for sym, t, ttok in typed_list(src, plist.items, f"the parameters of '{name}'", self.typing):
                if not sym.text.startswith("?"):
                    raise src.error(
                        f"expected a variable such as '?x' in the parameters of '{name}', found '{sym.text}'",
                        sym,
                    )
                if any(v == sym.text for v, _ in params):
                    raise src.error(f"parameter '{sym.text}' given twice in action '{name}'", sym)
                params.append((sym.text, self._type_of(ttok, t, sym)))
        scope = dict(params)
        pre: list[Literal] = []
        if ":precondition" in fields:
            pre = self._formula(fields[":precondition"], scope, f"the precondition of '{name}'", effect=False)
        add: list[Atom] = []
        delete: list[Atom] = []
        if ":effect" in fields:
            for lit in self._formula(fields[":effect"], scope, f"the effect of '{name}'", effect=True):
                (add if lit.positive else delete).append(lit.atom)
        self.actions[name] = ActionSchema(name, tuple(params), tuple(pre), tuple(add), tuple(delete))

    def _formula(self, e: Expr, scope: Mapping[str, str], where: str, effect: bool) -> list[Literal]:
        return formula(self.src, self._domain_view(), e, scope, where, effect)

    def _domain_view(self) -> Domain:
        return Domain(
            name="",
            requirements=frozenset(self.requirements),
            types=self.types,
            constants=self.constants,
            predicates=self.predicates,
            actions={},
        )


def _source(path: str | Path | None, text: str | None, name: str) -> Source:
    """The source to parse: ``text`` (named ``name``) when given, else the file at ``path``."""
    if text is not None:
        return Source(text, name)
    if path is None:
        raise TypeError("a path or text is required")
    return Source.from_file(path)


def parse_domain(
    path: str | Path | None = None, *, text: str | None = None, name: str = "<domain>"
) -> Domain:
    """Parse a domain from a file (or from ``text``) and type-check it."""
    src = _source(path, text, name)
    return _DomainBuilder(src).build()


# --------------------------------------------------------------------------------------------
# Problem parsing


@dataclass(slots=True)
class _ProblemSections:
    """A problem's sections as read, before :init and :goal are checked against the domain."""

    domain_name: str | None = None
    requirements: set[str] = field(default_factory=set)
    objects: dict[str, str] = field(default_factory=dict)
    init: SList | None = None
    goal: Expr | None = None


def _problem_objects(src: Source, sec: SList, domain: Domain, typing: bool, objects: dict[str, str]) -> None:
    """Add the objects of an ``(:objects ...)`` section to ``objects``, each with a declared type."""
    for sym, t, ttok in typed_list(src, sec.items[1:], ":objects", typing):
        if sym.text.startswith("?"):
            raise src.error(f"object '{sym.text}' cannot start with '?'", sym)
        if sym.text in objects or sym.text in domain.constants:
            raise src.error(f"object '{sym.text}' declared twice (or already a domain constant)", sym)
        if t not in domain.types:
            known = ", ".join(sorted(domain.types))
            raise src.error(
                f"unknown type '{t}' of object '{sym.text}'; declared types: {known}", ttok or sym
            )
        objects[sym.text] = t


def _problem_sections(src: Source, sections: tuple[Expr, ...], domain: Domain) -> _ProblemSections:
    """Read each section once, in any order; :domain and :goal must be there."""
    out = _ProblemSections(requirements=set(domain.requirements))
    seen: set[str] = set()
    for sec in sections:
        sec = expect_list(src, sec, "a problem section such as '(:init ...)'")
        if not sec.items or not isinstance(sec.items[0], Sym):
            raise src.error("expected a section keyword such as ':init'", sec)
        key = sec.items[0].text
        if key in seen:
            raise src.error(f"section '{key}' given twice", sec)
        seen.add(key)
        if key == ":domain":
            if len(sec.items) != 2:
                raise src.error("expected '(:domain NAME)'", sec)
            d = expect_sym(src, sec.items[1], "a domain name")
            if d.text != domain.name:
                raise src.error(
                    f"problem is for domain '{d.text}', but the domain file declares '{domain.name}'", d
                )
            out.domain_name = d.text
        elif key == ":requirements":
            out.requirements |= check_requirements(src, sec)
        elif key == ":objects":
            _problem_objects(src, sec, domain, ":typing" in out.requirements, out.objects)
        elif key == ":init":
            out.init = sec
        elif key == ":goal":
            if len(sec.items) != 2:
                raise src.error("expected '(:goal FORMULA)' with exactly one formula", sec)
            out.goal = sec.items[1]
        elif key in (":metric", ":constraints", ":length"):
            raise src.error(f"section '{key}' is outside the supported STRIPS fragment", sec)
        else:
            raise src.error(
                f"unknown problem section '{key}'; expected one of :domain, :requirements, :objects, :init, "
                f":goal",
                sec,
            )
    if out.domain_name is None:
        raise src.error("missing '(:domain NAME)' section")
    if out.goal is None:
        raise src.error("missing '(:goal ...)' section")
    return out


def _ground_init(src: Source, view: Domain, init: SList, universe: dict[str, str]) -> set[str]:
    """The true atoms of an ``(:init ...)`` section, each a ground atom of a declared predicate."""
    atoms: set[str] = set()
    for fact in init.items[1:]:
        fact = expect_list(src, fact, "a ground atom in :init")
        if not fact.items:
            raise src.error("empty atom '()' in :init, expected a ground atom such as '(on a b)'", fact)
        if fact.items and isinstance(fact.items[0], Sym) and fact.items[0].text in ("not", "and", "="):
            raise src.error(f"'{fact.items[0].text}' is not allowed in :init; list the true atoms", fact)
        (lit,) = formula(src, view, fact, universe, ":init", effect=True, ground_only=True)
        atoms.add(lit.atom.ground())
    return atoms


def parse_problem(
    domain: Domain, path: str | Path | None = None, *, text: str | None = None, name: str = "<problem>"
) -> Problem:
    """Parse a problem against ``domain`` and type-check it."""
    src = _source(path, text, name)
    pname, sections = _header(src, read_sexpr(src), "problem")
    secs = _problem_sections(src, sections, domain)
    assert secs.domain_name is not None and secs.goal is not None  # _problem_sections checked them
    view = Domain(
        name=domain.name,
        requirements=frozenset(secs.requirements),
        types=domain.types,
        constants=domain.constants,
        predicates=domain.predicates,
        actions={},
    )
    universe = {**domain.constants, **secs.objects}
    init = _ground_init(src, view, secs.init, universe) if secs.init is not None else set()
    goal = formula(src, view, secs.goal, universe, ":goal", effect=False, ground_only=True)
    if not goal:
        raise src.error(
            "the :goal is empty, expected at least one literal such as '(:goal (on a b))'", secs.goal
        )
    if any(lit.atom.predicate == "=" for lit in goal):
        raise src.error("'=' in :goal compares two fixed objects; remove it", secs.goal)
    return Problem(pname, secs.domain_name, secs.objects, frozenset(init), tuple(goal), src.name)
