"""The PDDL type checker: typed lists, requirements, and formulas read against a domain.

Reading a formula is checking it, in one pass: every predicate is declared and gets as many
arguments as it takes, every argument is a parameter, a constant or (in a problem) an object of a
type the predicate accepts, and every construct has the requirement it needs (negative
preconditions, equality); what lies outside the supported STRIPS fragment is refused by name.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from kinotamp.symbolic.pddl.lexer import Expr, SList, Source, Sym, expect_list, expect_sym
from kinotamp.symbolic.pddl.lifted import ROOT_TYPE, SUPPORTED_REQUIREMENTS, Atom, Domain, Literal

__all__ = ["typed_list", "check_requirements", "formula"]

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


def typed_list(
    src: Source, items: Iterable[Expr], what: str, typing: bool, default: str = ROOT_TYPE
) -> list[tuple[Sym, str, Expr | None]]:
    """``a b - t c`` -> [(a, t), (b, t), (c, object)]; returns the type's token for checks."""
    out: list[tuple[Sym, str, Expr | None]] = []
    pending: list[Sym] = []
    items = list(items)
    i = 0
    while i < len(items):
        e = items[i]
        if isinstance(e, Sym) and e.text == "-":
            if not typing:
                raise src.error("typed list used but ':typing' is not declared in :requirements", e)
            if i + 1 >= len(items):
                raise src.error(f"expected a type after '-' in {what}", e)
            t = items[i + 1]
            if isinstance(t, SList):
                head = t.items[0].text if t.items and isinstance(t.items[0], Sym) else ""
                if head == "either":
                    raise src.error("(either ...) types are not supported; use a common supertype", t)
                raise src.error(f"expected a type name after '-' in {what}", t)
            if not pending:
                raise src.error(f"'-' with no names before it in {what}", e)
            out.extend((p, t.text, t) for p in pending)
            pending = []
            i += 2
            continue
        pending.append(expect_sym(src, e, f"a name in {what}"))
        i += 1
    out.extend((p, default, None) for p in pending)
    return out


def check_requirements(src: Source, expr: SList) -> set[str]:
    """The requirements a ``(:requirements ...)`` list declares, each one supported."""
    reqs: set[str] = set()
    for r in expr.items[1:]:
        sym = expect_sym(src, r, "a requirement such as ':strips'")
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


def formula(
    src: Source,
    dom: Domain,
    e: Expr,
    scope: Mapping[str, str],
    where: str,
    effect: bool,
    ground_only: bool = False,
) -> list[Literal]:
    """A conjunction of (possibly negated) literals, type-checked against ``dom``."""
    e = expect_list(src, e, f"a formula in {where}")
    if not e.items:
        return []
    head = e.items[0]
    if isinstance(head, SList):
        raise src.error(f"expected a predicate or 'and' in {where}, found a nested list", head)
    word = head.text
    if word == "and":
        out: list[Literal] = []
        for sub in e.items[1:]:
            if isinstance(sub, SList) and not sub.items:
                raise src.error(
                    f"empty atom '()' inside 'and' in {where}, expected a literal such as '(on a b)'", sub
                )
            out.extend(formula(src, dom, sub, scope, where, effect, ground_only))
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
        sym = expect_sym(src, item, f"an argument of '{word}' in {where}")
        args.append(sym.text)
    if word == "=":
        return [_equality(src, dom, e, args, scope, where, effect, ground_only)]
    return [_predicate_literal(src, dom, e, word, args, scope, where, ground_only)]


def _negation(
    src: Source,
    dom: Domain,
    e: SList,
    scope: Mapping[str, str],
    where: str,
    effect: bool,
    ground_only: bool,
) -> Literal:
    """The negative literal ``(not (p ...))`` (negative preconditions need their requirement)."""
    if len(e.items) != 2:
        raise src.error(f"'not' takes exactly one literal in {where}", e)
    inner = expect_list(src, e.items[1], f"a literal after 'not' in {where}")
    if not inner.items:
        raise src.error(
            f"'not' of an empty list in {where}, expected a literal such as '(not (p ?x))'", inner
        )
    if inner.items and isinstance(inner.items[0], Sym) and inner.items[0].text in ("and", "not"):
        raise src.error(f"'not' of '{inner.items[0].text}' is not STRIPS in {where}", inner)
    if not effect and ":negative-preconditions" not in dom.requirements:
        is_eq = inner.items and isinstance(inner.items[0], Sym) and inner.items[0].text == "="
        if not is_eq:
            raise src.error(
                f"negative literal in {where} needs ':negative-preconditions' in :requirements", e
            )
    (lit,) = formula(src, dom, inner, scope, where, effect, ground_only)
    return Literal(lit.atom, False)


def _equality(
    src: Source,
    dom: Domain,
    e: SList,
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
    src: Source,
    dom: Domain,
    e: SList,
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
    src: Source,
    dom: Domain,
    a: str,
    tok: Expr,
    scope: Mapping[str, str],
    where: str,
    ground_only: bool,
) -> str:
    """The type of argument ``a``: a parameter's, a constant's, or (``ground_only``) an object's."""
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
