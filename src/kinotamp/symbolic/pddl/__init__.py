"""PDDL front end: read, parse, type-check and ground a domain and a problem into a :class:`Task`.

The supported fragment is STRIPS with ``:typing`` (type hierarchies), ``:constants``,
``:negative-preconditions`` and ``:equality``. Everything else is refused by name. Every error is a
:class:`~kinotamp.errors.PDDLError` that names the file, line and column.

Atoms are strings such as ``"(on b1 b2)"`` and states are ``frozenset[str]``. Static facts (those no
action changes) stay in the states, so a state is the full set of true atoms.

The stages, one module each: :mod:`~kinotamp.symbolic.pddl.lexer` (text -> tokens -> one nested
list with positions), :mod:`~kinotamp.symbolic.pddl.parser` (the sections -> :class:`Domain`,
:class:`Problem`), :mod:`~kinotamp.symbolic.pddl.typecheck` (typed lists, requirements, formulas
against the domain's types and predicates), :mod:`~kinotamp.symbolic.pddl.grounding` (-> :class:`Task`);
the lifted structures in :mod:`~kinotamp.symbolic.pddl.lifted`.
"""

from kinotamp.symbolic.pddl.grounding import GroundAction, Task, ground, load_task
from kinotamp.symbolic.pddl.grounding import normalise_action as normalise_action
from kinotamp.symbolic.pddl.lifted import (
    SUPPORTED_REQUIREMENTS,
    ActionSchema,
    Atom,
    Domain,
    Literal,
    Problem,
    atom_str,
    parse_atom,
)
from kinotamp.symbolic.pddl.parser import parse_domain, parse_problem

# __all__ is the one the single module this package was had; normalise_action, which other modules
# import from here, is re-exported too (the ``as`` above).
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
