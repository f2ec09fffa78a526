"""The PDDL grounder: a parsed domain and problem into a :class:`Task`, every action schema
instantiated over the objects of its parameters' types, static preconditions decided while
binding, and only the actions a relaxed reachability analysis can reach kept.

Atoms are strings such as ``"(on b1 b2)"`` and states are ``frozenset[str]``. Static facts (those no
action changes) stay in the states, so a state is the full set of true atoms.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.model.atoms import Atom as GroundAtom
from kinotamp.symbolic.pddl.lifted import ActionSchema, Atom, Domain, Literal, Problem, atom_str
from kinotamp.symbolic.pddl.parser import parse_domain, parse_problem

__all__ = ["GroundAction", "Task", "normalise_action", "ground", "load_task"]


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
