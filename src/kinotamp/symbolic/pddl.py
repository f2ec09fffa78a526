"""PDDL front end: read, parse, type-check and ground a domain and a problem into a :class:`Task`.

The supported fragment is STRIPS with ``:typing`` (type hierarchies), ``:constants``,
``:negative-preconditions`` and ``:equality``. Everything else is refused by name. Every error is a
:class:`~kinotamp.errors.PDDLError` that names the file, line and column.

Atoms are strings such as ``"(on b1 b2)"`` and states are ``frozenset[str]``. Static facts (those no
action changes) stay in the states, so a state is the full set of true atoms.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.errors import PDDLError
from kinotamp.model.atoms import Atom as GroundAtom

__all__ = [
    "SUPPORTED_REQUIREMENTS",
    "Atom",
    "Literal",
    "ActionSchema",
    "Domain",
    "Problem",
    "GroundAction",
    "Task",
    "parse_domain",
    "parse_problem",
    "load_task",
    "ground",
    "atom_str",
    "parse_atom",
]

SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":equality")

# Requirements that exist in PDDL but lie outside the supported fragment.
_KNOWN_UNSUPPORTED = frozenset(
    {
        ":adl",
        ":disjunctive-preconditions",
        ":existential-preconditions",
        ":universal-preconditions",
        ":quantified-preconditions",
        ":conditional-effects",
        ":fluents",
        ":numeric-fluents",
        ":object-fluents",
        ":durative-actions",
        ":duration-inequalities",
        ":continuous-effects",
        ":derived-predicates",
        ":timed-initial-literals",
        ":preferences",
        ":constraints",
        ":action-costs",
    }
)

_UNSUPPORTED_CONNECTIVES = {
    "or": ":disjunctive-preconditions",
    "imply": ":disjunctive-preconditions",
    "exists": ":existential-preconditions",
    "forall": ":universal-preconditions",
    "when": ":conditional-effects",
    "increase": ":action-costs",
    "decrease": ":numeric-fluents",
    "assign": ":numeric-fluents",
    "either": "(either ...) types",
}

ROOT_TYPE = "object"

# Lists nested deeper than this are refused: no PDDL of the supported fragment comes near it, and
# the formula reader (which recurses into 'and') must stay far below Python's recursion limit.
MAX_DEPTH = 100


# --------------------------------------------------------------------------------------------
# Reading and tokenising


@dataclass(frozen=True, slots=True)
class _Sym:
    """A symbol token with its position."""

    text: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class _List:
    """A parenthesised list with the position of its opening parenthesis."""

    items: tuple[_Sym | _List, ...]
    line: int
    col: int


_Expr = _Sym | _List


class _Source:
    """The text of one PDDL file and the helpers that report errors in it."""

    def __init__(self, text: str, name: str) -> None:
        self.text = text
        self.name = name

    def error(self, message: str, at: _Expr | None = None) -> PDDLError:
        if at is None:
            return PDDLError(message, self.name)
        return PDDLError(message, self.name, at.line, at.col)

    @classmethod
    def from_file(cls, path: str | Path) -> _Source:
        path = Path(path)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise PDDLError("file not found", path) from None
        except IsADirectoryError:
            raise PDDLError("is a directory, expected a PDDL file", path) from None
        except OSError as exc:
            raise PDDLError(f"cannot read file: {exc.strerror}", path) from None
        return cls.from_bytes(raw, str(path))

    @classmethod
    def from_bytes(cls, raw: bytes, name: str) -> _Source:
        if b"\x00" in raw:
            raise PDDLError("binary file, expected PDDL text", name)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw[: exc.start].count(b"\n") + 1
            raise PDDLError(
                f"not UTF-8 text (byte 0x{raw[exc.start]:02x}), expected PDDL text", name, line
            ) from None
        return cls(text, name)


def _tokens(src: _Source) -> Iterator[tuple[str, int, int]]:
    text = src.text
    i, n, line, col = 0, len(text), 1, 1
    while i < n:
        ch = text[i]
        if ch == "\n":
            i, line, col = i + 1, line + 1, 1
        elif ch.isspace():
            i, col = i + 1, col + 1
        elif ch == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif ch in "()":
            yield ch, line, col
            i, col = i + 1, col + 1
        else:
            j = i
            while j < n and not text[j].isspace() and text[j] not in "();":
                j += 1
            yield text[i:j], line, col
            col += j - i
            i = j


def _read_sexpr(src: _Source) -> _List:
    """The single top-level list of a file."""
    stack: list[tuple[list[_Expr], int, int]] = []
    top: list[_List] = []
    for tok, line, col in _tokens(src):
        if tok == "(":
            if len(stack) >= MAX_DEPTH:
                raise PDDLError(f"parentheses nested more than {MAX_DEPTH} deep", src.name, line, col)
            stack.append(([], line, col))
        elif tok == ")":
            if not stack:
                raise PDDLError("unbalanced parentheses: ')' without a matching '('", src.name, line, col)
            items, l0, c0 = stack.pop()
            node = _List(tuple(items), l0, c0)
            if stack:
                stack[-1][0].append(node)
            else:
                top.append(node)
        else:
            if not stack:
                raise PDDLError(
                    f"unexpected '{tok}' outside parentheses, expected '(define'", src.name, line, col
                )
            stack[-1][0].append(_Sym(tok.lower(), line, col))
    if stack:
        _, line, col = stack[-1]
        raise PDDLError("unbalanced parentheses: '(' is never closed", src.name, line, col)
    if not top:
        raise PDDLError(
            "empty file, expected '(define (domain ...) ...)' or '(define (problem ...) ...)'", src.name, 1, 1
        )
    if len(top) > 1:
        extra = top[1]
        raise PDDLError(
            "more than one top-level expression, expected a single '(define ...)'",
            src.name,
            extra.line,
            extra.col,
        )
    return top[0]


# --------------------------------------------------------------------------------------------
# The parsed (lifted) structures


@dataclass(frozen=True, slots=True)
class Atom:
    """A predicate applied to arguments (variables start with ``?``)."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return atom_str(self.predicate, self.args)

    def ground(self, binding: Mapping[str, str] | None = None) -> GroundAtom:
        """The ground atom with ``binding``'s objects for its variables (all of them bound)."""
        b = binding or {}
        return GroundAtom(self.predicate, *(b.get(a, a) for a in self.args))


@dataclass(frozen=True, slots=True)
class Literal:
    """An atom or its negation; ``predicate == "="`` is an equality test."""

    atom: Atom
    positive: bool = True


@dataclass(frozen=True, slots=True)
class ActionSchema:
    """A lifted PDDL action: typed parameters, preconditions and effects."""

    name: str
    parameters: tuple[tuple[str, str], ...]  # (variable, type)
    preconditions: tuple[Literal, ...]
    add: tuple[Atom, ...]
    delete: tuple[Atom, ...]


@dataclass(frozen=True, slots=True)
class Domain:
    """A parsed PDDL domain."""

    name: str
    requirements: frozenset[str]
    types: Mapping[str, str | None]  # type -> parent (None for the root)
    constants: Mapping[str, str]  # name -> type
    predicates: Mapping[str, tuple[str, ...]]  # name -> argument types
    actions: Mapping[str, ActionSchema]
    source: str = ""

    def is_subtype(self, sub: str, sup: str) -> bool:
        """True when type ``sub`` is ``sup`` or below it."""
        t: str | None = sub
        while t is not None:
            if t == sup:
                return True
            t = self.types.get(t)
        return False


@dataclass(frozen=True, slots=True)
class Problem:
    """A parsed PDDL problem, checked against its domain."""

    name: str
    domain_name: str
    objects: Mapping[str, str]  # problem objects only, name -> type
    init: frozenset[str]
    goal: tuple[Literal, ...]
    source: str = ""


def atom_str(predicate: str, args: Iterable[str]) -> str:
    """The text ``(predicate arg ...)`` of an atom."""
    args = tuple(args)
    return f"({predicate}{''.join(' ' + a for a in args)})"


def parse_atom(text: str) -> tuple[str, tuple[str, ...]]:
    """``"(on b1 b2)"`` -> ``("on", ("b1", "b2"))``."""
    atom = GroundAtom.parse(text)
    return atom.pred, atom.args


# --------------------------------------------------------------------------------------------
# Domain parsing


def _expect_list(src: _Source, e: _Expr, what: str) -> _List:
    if not isinstance(e, _List):
        raise src.error(f"expected {what} in parentheses, found '{e.text}'", e)
    return e


def _expect_sym(src: _Source, e: _Expr, what: str) -> _Sym:
    if not isinstance(e, _Sym):
        raise src.error(f"expected {what}, found a parenthesised list", e)
    return e


def _header(src: _Source, top: _List, kind: str) -> tuple[str, tuple[_Expr, ...]]:
    items = top.items
    if not items or not isinstance(items[0], _Sym) or items[0].text != "define":
        raise src.error("expected '(define ...' at the start of the file", items[0] if items else top)
    if len(items) < 2 or not isinstance(items[1], _List) or len(items[1].items) != 2:
        raise src.error(f"expected '({kind} NAME)' after 'define'", items[1] if len(items) > 1 else top)
    head = items[1]
    k, name = head.items
    if not isinstance(k, _Sym) or k.text != kind:
        other = "problem" if kind == "domain" else "domain"
        found = k.text if isinstance(k, _Sym) else "a list"
        hint = f" (this looks like a {other} file)" if found == other else ""
        raise src.error(f"expected '({kind} NAME)', found '({found} ...)'{hint}", head)
    name_sym = _expect_sym(src, name, f"a {kind} name")
    return name_sym.text, items[2:]


def _typed_list(
    src: _Source, items: Iterable[_Expr], what: str, typing: bool, default: str = ROOT_TYPE
) -> list[tuple[_Sym, str, _Expr | None]]:
    """``a b - t c`` -> [(a, t), (b, t), (c, object)]; returns the type's token for checks."""
    out: list[tuple[_Sym, str, _Expr | None]] = []
    pending: list[_Sym] = []
    items = list(items)
    i = 0
    while i < len(items):
        e = items[i]
        if isinstance(e, _Sym) and e.text == "-":
            if not typing:
                raise src.error("typed list used but ':typing' is not declared in :requirements", e)
            if i + 1 >= len(items):
                raise src.error(f"expected a type after '-' in {what}", e)
            t = items[i + 1]
            if isinstance(t, _List):
                head = t.items[0].text if t.items and isinstance(t.items[0], _Sym) else ""
                if head == "either":
                    raise src.error("(either ...) types are not supported; use a common supertype", t)
                raise src.error(f"expected a type name after '-' in {what}", t)
            if not pending:
                raise src.error(f"'-' with no names before it in {what}", e)
            out.extend((p, t.text, t) for p in pending)
            pending = []
            i += 2
            continue
        pending.append(_expect_sym(src, e, f"a name in {what}"))
        i += 1
    out.extend((p, default, None) for p in pending)
    return out


def _check_requirements(src: _Source, expr: _List) -> set[str]:
    reqs: set[str] = set()
    for r in expr.items[1:]:
        sym = _expect_sym(src, r, "a requirement such as ':strips'")
        if sym.text in SUPPORTED_REQUIREMENTS:
            reqs.add(sym.text)
        elif sym.text in _KNOWN_UNSUPPORTED:
            raise src.error(
                f"requirement '{sym.text}' is not supported; kinotamp supports "
                + ", ".join(SUPPORTED_REQUIREMENTS),
                sym,
            )
        else:
            raise src.error(
                f"unknown requirement '{sym.text}'; supported: " + ", ".join(SUPPORTED_REQUIREMENTS), sym
            )
    return reqs


class _DomainBuilder:
    def __init__(self, src: _Source) -> None:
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
        name, sections = _header(src, _read_sexpr(src), "domain")
        order = {":requirements": 0, ":types": 1, ":constants": 2, ":predicates": 3, ":action": 4}
        last = -1
        for sec in sections:
            sec = _expect_list(src, sec, "a domain section such as '(:predicates ...)'")
            if not sec.items or not isinstance(sec.items[0], _Sym):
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

    def _requirements(self, sec: _List) -> None:
        self.requirements |= _check_requirements(self.src, sec)

    def _types(self, sec: _List) -> None:
        if not self.typing:
            raise self.src.error("section ':types' needs ':typing' in :requirements", sec)
        entries = _typed_list(self.src, sec.items[1:], ":types", True)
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

    def _type_of(self, tok: _Expr | None, name: str, fallback: _Expr) -> str:
        if name not in self.types:
            known = ", ".join(sorted(self.types))
            raise self.src.error(f"unknown type '{name}'; declared types: {known}", tok or fallback)
        return name

    def _constants(self, sec: _List) -> None:
        for sym, t, ttok in _typed_list(self.src, sec.items[1:], ":constants", self.typing):
            if sym.text.startswith("?"):
                raise self.src.error(f"constant '{sym.text}' cannot start with '?'", sym)
            if sym.text in self.constants:
                raise self.src.error(f"constant '{sym.text}' declared twice", sym)
            self.constants[sym.text] = self._type_of(ttok, t, sym)

    def _predicates(self, sec: _List) -> None:
        for p in sec.items[1:]:
            p = _expect_list(self.src, p, "a predicate declaration such as '(on ?x ?y)'")
            if not p.items:
                raise self.src.error("empty predicate declaration", p)
            name = _expect_sym(self.src, p.items[0], "a predicate name").text
            if name in self.predicates:
                raise self.src.error(f"predicate '{name}' declared twice", p)
            if name == "=":
                raise self.src.error("'=' is built in and cannot be declared as a predicate", p)
            args = _typed_list(self.src, p.items[1:], f"predicate '{name}'", self.typing)
            for sym, _, _ in args:
                if not sym.text.startswith("?"):
                    raise self.src.error(
                        f"expected a variable such as '?x' in predicate '{name}', found '{sym.text}'", sym
                    )
            self.predicates[name] = tuple(self._type_of(tt, t, s) for s, t, tt in args)

    def _action(self, sec: _List) -> None:
        src = self.src
        items = sec.items
        if len(items) < 2:
            raise src.error("expected an action name after ':action'", sec)
        name = _expect_sym(src, items[1], "an action name").text
        if name in self.actions:
            raise src.error(f"action '{name}' declared twice", items[1])
        fields: dict[str, _Expr] = {}
        i = 2
        while i < len(items):
            key = _expect_sym(src, items[i], "':parameters', ':precondition' or ':effect'")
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
            plist = _expect_list(src, fields[":parameters"], "a parameter list")
            for sym, t, ttok in _typed_list(src, plist.items, f"the parameters of '{name}'", self.typing):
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

    def _formula(self, e: _Expr, scope: Mapping[str, str], where: str, effect: bool) -> list[Literal]:
        return _formula(self.src, self._domain_view(), e, scope, where, effect)

    def _domain_view(self) -> Domain:
        return Domain(
            name="",
            requirements=frozenset(self.requirements),
            types=self.types,
            constants=self.constants,
            predicates=self.predicates,
            actions={},
        )


def _formula(
    src: _Source,
    dom: Domain,
    e: _Expr,
    scope: Mapping[str, str],
    where: str,
    effect: bool,
    ground_only: bool = False,
) -> list[Literal]:
    """A conjunction of (possibly negated) literals, type-checked against ``dom``."""
    e = _expect_list(src, e, f"a formula in {where}")
    if not e.items:
        return []
    head = e.items[0]
    if isinstance(head, _List):
        raise src.error(f"expected a predicate or 'and' in {where}, found a nested list", head)
    word = head.text
    if word == "and":
        out: list[Literal] = []
        for sub in e.items[1:]:
            if isinstance(sub, _List) and not sub.items:
                raise src.error(
                    f"empty atom '()' inside 'and' in {where}, expected a literal such as '(on a b)'", sub
                )
            out.extend(_formula(src, dom, sub, scope, where, effect, ground_only))
        return out
    if word == "not":
        return [_negation(src, dom, e, scope, where, effect, ground_only)]
    if word in _UNSUPPORTED_CONNECTIVES:
        raise src.error(
            f"'{word}' in {where} is not supported (it needs {_UNSUPPORTED_CONNECTIVES[word]}); "
            "only conjunctions of literals are",
            head,
        )
    args: list[str] = []
    for item in e.items[1:]:
        sym = _expect_sym(src, item, f"an argument of '{word}' in {where}")
        args.append(sym.text)
    if word == "=":
        return [_equality(src, dom, e, args, scope, where, effect, ground_only)]
    return [_predicate_literal(src, dom, e, word, args, scope, where, ground_only)]


def _negation(
    src: _Source,
    dom: Domain,
    e: _List,
    scope: Mapping[str, str],
    where: str,
    effect: bool,
    ground_only: bool,
) -> Literal:
    """The negative literal ``(not (p ...))`` (negative preconditions need their requirement)."""
    if len(e.items) != 2:
        raise src.error(f"'not' takes exactly one literal in {where}", e)
    inner = _expect_list(src, e.items[1], f"a literal after 'not' in {where}")
    if not inner.items:
        raise src.error(
            f"'not' of an empty list in {where}, expected a literal such as '(not (p ?x))'", inner
        )
    if inner.items and isinstance(inner.items[0], _Sym) and inner.items[0].text in ("and", "not"):
        raise src.error(f"'not' of '{inner.items[0].text}' is not STRIPS in {where}", inner)
    if not effect and ":negative-preconditions" not in dom.requirements:
        is_eq = inner.items and isinstance(inner.items[0], _Sym) and inner.items[0].text == "="
        if not is_eq:
            raise src.error(
                f"negative literal in {where} needs ':negative-preconditions' in :requirements", e
            )
    (lit,) = _formula(src, dom, inner, scope, where, effect, ground_only)
    return Literal(lit.atom, False)


def _equality(
    src: _Source,
    dom: Domain,
    e: _List,
    args: list[str],
    scope: Mapping[str, str],
    where: str,
    effect: bool,
    ground_only: bool,
) -> Literal:
    """The literal ``(= a b)``: only in preconditions, with ``:equality``."""
    head = e.items[0]
    if effect:
        raise src.error(f"'=' cannot appear in {where}", head)
    if ":equality" not in dom.requirements:
        raise src.error(f"'=' in {where} needs ':equality' in :requirements", head)
    if len(args) != 2:
        raise src.error(f"'=' takes 2 arguments in {where}, found {len(args)}", e)
    for a, tok in zip(args, e.items[1:]):
        _arg_type(src, dom, a, tok, scope, where, ground_only)
    return Literal(Atom("=", tuple(args)), True)


def _predicate_literal(
    src: _Source,
    dom: Domain,
    e: _List,
    word: str,
    args: list[str],
    scope: Mapping[str, str],
    where: str,
    ground_only: bool,
) -> Literal:
    """The positive literal of a declared predicate ``word``, its arguments type-checked."""
    head = e.items[0]
    if word not in dom.predicates:
        known = ", ".join(sorted(dom.predicates)) or "none"
        raise src.error(f"unknown predicate '{word}' in {where}; declared predicates: {known}", head)
    sig = dom.predicates[word]
    if len(args) != len(sig):
        raise src.error(
            f"predicate '{word}' takes {len(sig)} argument{'s' if len(sig) != 1 else ''}, "
            f"found {len(args)} in {where}",
            e,
        )
    for a, tok, want in zip(args, e.items[1:], sig):
        have = _arg_type(src, dom, a, tok, scope, where, ground_only)
        if not (dom.is_subtype(have, want) or (not ground_only and dom.is_subtype(want, have))):
            raise src.error(
                f"argument '{a}' of '{word}' has type '{have}', expected '{want}' in {where}", tok
            )
    return Literal(Atom(word, tuple(args)), True)


def _arg_type(
    src: _Source,
    dom: Domain,
    a: str,
    tok: _Expr,
    scope: Mapping[str, str],
    where: str,
    ground_only: bool,
) -> str:
    if a.startswith("?"):
        if ground_only:
            raise src.error(f"variable '{a}' in {where}, expected an object name", tok)
        if a not in scope:
            raise src.error(
                f"unknown variable '{a}' in {where}; parameters: {', '.join(scope) or 'none'}", tok
            )
        return scope[a]
    objs = scope if ground_only else dom.constants
    if a in objs:
        return objs[a]
    what = "object" if ground_only else "constant"
    raise src.error(f"unknown {what} '{a}' in {where}", tok)


def _source(path: str | Path | None, text: str | None, name: str) -> _Source:
    """The source to parse: ``text`` (named ``name``) when given, else the file at ``path``."""
    if text is not None:
        return _Source(text, name)
    if path is None:
        raise TypeError("a path or text is required")
    return _Source.from_file(path)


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
    init: _List | None = None
    goal: _Expr | None = None


def _problem_objects(src: _Source, sec: _List, domain: Domain, typing: bool, objects: dict[str, str]) -> None:
    """Add the objects of an ``(:objects ...)`` section to ``objects``, each with a declared type."""
    for sym, t, ttok in _typed_list(src, sec.items[1:], ":objects", typing):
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


def _problem_sections(src: _Source, sections: tuple[_Expr, ...], domain: Domain) -> _ProblemSections:
    """Read each section once, in any order; :domain and :goal must be there."""
    out = _ProblemSections(requirements=set(domain.requirements))
    seen: set[str] = set()
    for sec in sections:
        sec = _expect_list(src, sec, "a problem section such as '(:init ...)'")
        if not sec.items or not isinstance(sec.items[0], _Sym):
            raise src.error("expected a section keyword such as ':init'", sec)
        key = sec.items[0].text
        if key in seen:
            raise src.error(f"section '{key}' given twice", sec)
        seen.add(key)
        if key == ":domain":
            if len(sec.items) != 2:
                raise src.error("expected '(:domain NAME)'", sec)
            d = _expect_sym(src, sec.items[1], "a domain name")
            if d.text != domain.name:
                raise src.error(
                    f"problem is for domain '{d.text}', but the domain file declares '{domain.name}'", d
                )
            out.domain_name = d.text
        elif key == ":requirements":
            out.requirements |= _check_requirements(src, sec)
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


def _ground_init(src: _Source, view: Domain, init: _List, universe: dict[str, str]) -> set[str]:
    """The true atoms of an ``(:init ...)`` section, each a ground atom of a declared predicate."""
    atoms: set[str] = set()
    for fact in init.items[1:]:
        fact = _expect_list(src, fact, "a ground atom in :init")
        if not fact.items:
            raise src.error("empty atom '()' in :init, expected a ground atom such as '(on a b)'", fact)
        if fact.items and isinstance(fact.items[0], _Sym) and fact.items[0].text in ("not", "and", "="):
            raise src.error(f"'{fact.items[0].text}' is not allowed in :init; list the true atoms", fact)
        (lit,) = _formula(src, view, fact, universe, ":init", effect=True, ground_only=True)
        atoms.add(lit.atom.ground())
    return atoms


def parse_problem(
    domain: Domain, path: str | Path | None = None, *, text: str | None = None, name: str = "<problem>"
) -> Problem:
    """Parse a problem against ``domain`` and type-check it."""
    src = _source(path, text, name)
    pname, sections = _header(src, _read_sexpr(src), "problem")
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
    goal = _formula(src, view, secs.goal, universe, ":goal", effect=False, ground_only=True)
    if not goal:
        raise src.error(
            "the :goal is empty, expected at least one literal such as '(:goal (on a b))'", secs.goal
        )
    if any(lit.atom.predicate == "=" for lit in goal):
        raise src.error("'=' in :goal compares two fixed objects; remove it", secs.goal)
    return Problem(pname, secs.domain_name, secs.objects, frozenset(init), tuple(goal), src.name)


# --------------------------------------------------------------------------------------------
# Grounding


@dataclass(frozen=True, slots=True)
class GroundAction:
    """A ground STRIPS action; ``name`` reads like ``"unstack b4 b2"``."""

    name: str
    pre_pos: frozenset[str]
    pre_neg: frozenset[str]
    add: frozenset[str]
    delete: frozenset[str]

    def applicable(self, state: frozenset[str]) -> bool:
        """True when the action's preconditions hold in ``state``."""
        return self.pre_pos <= state and not (self.pre_neg & state)

    def apply(self, state: frozenset[str]) -> frozenset[str]:
        """The successor state (delete first, then add, as PDDL prescribes)."""
        return (state - self.delete) | self.add

    @property
    def schema(self) -> str:
        """The action schema's name (the first word of the action)."""
        return self.name.split(" ", 1)[0]

    @property
    def args(self) -> tuple[str, ...]:
        """The action's objects (the words after the schema)."""
        return tuple(self.name.split(" ")[1:])


@dataclass(frozen=True, slots=True)
class Task:
    """A grounded symbolic planning problem."""

    name: str
    domain_name: str
    objects: Mapping[str, str]  # every object and constant -> its type
    init: frozenset[str]
    goal_pos: frozenset[str]
    goal_neg: frozenset[str]
    actions: tuple[GroundAction, ...]
    static: frozenset[str] = frozenset()
    domain_file: str = ""
    problem_file: str = ""
    _by_name: dict[str, GroundAction] = field(default_factory=dict, repr=False, compare=False)
    # ground actions taken out before planning because they cannot be carried out (name -> why)
    refused: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self._by_name:
            self._by_name.update({a.name: a for a in self.actions})

    def without(self, refused: Mapping[str, str]) -> Task:
        """This task less the ground actions ``refused`` names (name -> why), which it remembers in
        :attr:`refused`; plans that use one are left out of the state graph."""
        if not refused:
            return self
        kept = tuple(a for a in self.actions if a.name not in refused)
        return dataclasses.replace(self, actions=kept, _by_name={}, refused={**self.refused, **refused})

    def action(self, name: str) -> GroundAction:
        """The ground action called ``name`` (e.g. ``"stack b1 b2"``); ``KeyError`` if none."""
        return self._by_name[normalise_action(name)]

    def has_action(self, name: str) -> bool:
        """True when ``name`` (in any case and spacing) is one of the task's ground actions."""
        return normalise_action(name) in self._by_name

    def is_goal(self, state: frozenset[str]) -> bool:
        """True when ``state`` satisfies the goal."""
        return self.goal_pos <= state and not (self.goal_neg & state)

    def applicable(self, state: frozenset[str]) -> list[GroundAction]:
        """The ground actions applicable in ``state``."""
        return [a for a in self.actions if a.applicable(state)]


def normalise_action(name: str) -> str:
    """``"(Stack  B1 b2)"`` -> ``"stack b1 b2"``."""
    return " ".join(name.strip().strip("()").lower().split())


def ground(domain: Domain, problem: Problem) -> Task:
    """Ground every action schema over the objects, keeping only relaxed-reachable actions."""
    objects: dict[str, str] = {**domain.constants, **problem.objects}
    by_type: dict[str, list[str]] = {}
    for t in domain.types:
        by_type[t] = sorted(o for o, ot in objects.items() if domain.is_subtype(ot, t))
    fluent = {a.predicate for s in domain.actions.values() for a in (*s.add, *s.delete)}
    static = frozenset(a for a in problem.init if GroundAtom.parse(a).pred not in fluent)

    candidates: list[GroundAction] = []
    for schema in domain.actions.values():
        candidates.extend(_ground_schema(schema, by_type, fluent, static))

    # Relaxed reachability (deletes and negative preconditions ignored): a cheap, sound filter.
    reached = set(problem.init)
    remaining = candidates
    kept: list[GroundAction] = []
    changed = True
    while changed:
        changed = False
        rest = []
        for a in remaining:
            if a.pre_pos <= reached:
                kept.append(a)
                if not a.add <= reached:
                    reached |= a.add
                    changed = True
            else:
                rest.append(a)
        remaining = rest
    order = {id(a): i for i, a in enumerate(candidates)}
    kept.sort(key=lambda a: order[id(a)])

    goal_pos = frozenset(lit.atom.ground() for lit in problem.goal if lit.positive)
    goal_neg = frozenset(lit.atom.ground() for lit in problem.goal if not lit.positive)
    return Task(
        name=problem.name,
        domain_name=domain.name,
        objects=objects,
        init=problem.init,
        goal_pos=goal_pos,
        goal_neg=goal_neg,
        actions=tuple(kept),
        static=static,
        domain_file=domain.source,
        problem_file=problem.source,
    )


def _ground_schema(
    schema: ActionSchema,
    by_type: Mapping[str, list[str]],
    fluent: set[str],
    static: frozenset[str],
) -> Iterator[GroundAction]:
    params = [v for v, _ in schema.parameters]
    domains = [by_type.get(t, []) for _, t in schema.parameters]
    # Each static or equality literal is checked as soon as its last variable is bound.
    checks: list[list[Literal]] = [[] for _ in params]
    dynamic: list[Literal] = []
    index = {v: i for i, v in enumerate(params)}
    for lit in schema.preconditions:
        is_static = lit.atom.predicate == "=" or lit.atom.predicate not in fluent
        if not is_static:
            dynamic.append(lit)
            continue
        last = max((index[a] for a in lit.atom.args if a in index), default=-1)
        if last < 0:  # no variables: decide once
            if not _holds(lit, {}, static):
                return
        else:
            checks[last].append(lit)

    binding: dict[str, str] = {}

    def rec(i: int) -> Iterator[dict[str, str]]:
        if i == len(params):
            yield binding
            return
        for obj in domains[i]:
            binding[params[i]] = obj
            if all(_holds(lit, binding, static) for lit in checks[i]):
                yield from rec(i + 1)
        binding.pop(params[i], None)

    def sub(atom: Atom, b: Mapping[str, str]) -> GroundAtom:
        return atom.ground(b)

    for b in rec(0):
        pre_pos = frozenset(
            sub(lit.atom, b) for lit in schema.preconditions if lit.positive and lit.atom.predicate != "="
        )
        pre_neg = frozenset(sub(lit.atom, b) for lit in dynamic if not lit.positive)
        add = frozenset(sub(a, b) for a in schema.add)
        delete = frozenset(sub(a, b) for a in schema.delete)
        name = " ".join([schema.name, *(b[p] for p in params)])
        yield GroundAction(name, pre_pos, pre_neg, add, delete)


def _holds(lit: Literal, b: Mapping[str, str], static: frozenset[str]) -> bool:
    args = tuple(b.get(a, a) for a in lit.atom.args)
    if lit.atom.predicate == "=":
        truth = args[0] == args[1]
    else:
        truth = atom_str(lit.atom.predicate, args) in static
    return truth == lit.positive


def load_task(domain_file: str | Path, problem_file: str | Path) -> Task:
    """Parse, type-check and ground a domain file and a problem file."""
    domain = parse_domain(domain_file)
    problem = parse_problem(domain, problem_file)
    return ground(domain, problem)
