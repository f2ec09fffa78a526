"""The parsed (lifted) PDDL structures: atoms and literals over variables, action schemas, a
domain and a problem, as the parser (:mod:`kinotamp.symbolic.pddl.parser`) makes them and the
grounder (:mod:`kinotamp.symbolic.pddl.grounding`) reads them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from kinotamp.model.atoms import Atom as GroundAtom

__all__ = [
    "SUPPORTED_REQUIREMENTS",
    "ROOT_TYPE",
    "Atom",
    "Literal",
    "ActionSchema",
    "Domain",
    "Problem",
    "atom_str",
    "parse_atom",
]

SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":equality")

ROOT_TYPE = "object"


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
