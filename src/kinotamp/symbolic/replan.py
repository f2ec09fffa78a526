"""Plans from a state the search has reached, avoiding what geometry refused there.

When the tree search has refined every action the state graph offers and each one failed (or led
only to dead ends), it asks for a new plan from one of the discrete states it reached, saying
which actions must not come first there (the ones already tried from that node) and which must
not be used at all (for example a put-down that failed because the table had no free place).

The question goes to the same satisficing search as the rest of the symbolic layer (Fast
Downward's greedy search with FF, :data:`~kinotamp.symbolic.topk.GREEDY_SEARCH`), but on a
*grounded* copy of the task written as propositional PDDL: every fact becomes a 0-ary predicate
``f<i>`` and every ground action a parameterless action ``a<j>``. That makes any reached state a
valid initial state and any set of ground actions easy to forbid, for every domain kinotamp can
ground, without editing the user's lifted domain.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from kinotamp.model.atoms import Atom
from kinotamp.symbolic.pddl import GroundAction, Task, normalise_action
from kinotamp.symbolic.topk import TopKResult, TopKStatus, plan_satisficing

__all__ = ["ReplanQuery", "GroundedPDDL", "grounded_pddl", "place_predicates", "replan"]

_START = "kt-start"  # true in the initial state only: every action deletes it


@dataclass(frozen=True, slots=True)
class ReplanQuery:
    """A plan wanted from ``state`` to the task's goal: none of ``not_first`` as its first action,
    none of ``never`` anywhere."""

    state: frozenset[str]
    not_first: frozenset[str] = frozenset()
    never: frozenset[str] = frozenset()
    # refused where they stand, allowed again once something is taken from a place of their kind
    blocked: frozenset[str] = frozenset()
    # refused because of these objects (a tower in the arm's way): allowed again once one of them,
    # or something on it, has been moved (an action deleting a place atom that names one of them)
    blocked_by: tuple[tuple[str, frozenset[str]], ...] = ()


@dataclass(frozen=True, slots=True)
class GroundedPDDL:
    """A task written as a grounded PDDL domain and problem, with its action labels."""

    domain: str
    problem: str
    actions: tuple[str, ...]  # index j -> the ground action that ``a<j>`` stands for


def _facts(task: Task, state: frozenset[str]) -> dict[str, int]:
    facts: dict[str, int] = {}
    for atom in sorted(state):
        facts.setdefault(atom, len(facts))
    for a in task.actions:
        for atom in sorted(a.pre_pos | a.pre_neg | a.add | a.delete):
            facts.setdefault(atom, len(facts))
    for atom in sorted(task.goal_pos | task.goal_neg):
        facts.setdefault(atom, len(facts))
    return facts


def place_predicates(task: Task, action: str) -> frozenset[str]:
    """The predicates that ``action`` adds and no action of another schema adds: where it puts
    things (Blocksworld: ``putdown`` -> on-table, ``stack`` -> on). Taking something from such a
    place (an action deleting one of those atoms) may make room there again."""
    act = task.action(action)
    others = {p for a in task.actions if a.schema != act.schema for p in (_pred(x) for x in a.add)}
    return frozenset(_pred(x) for x in act.add) - others


def _pred(atom: str) -> str:
    return Atom.parse(atom).pred


def _all_places(task: Task) -> frozenset[str]:
    """Every schema's place predicates (Blocksworld: on, on-table)."""
    firsts = {a.schema: a.name for a in task.actions}
    return frozenset(p for name in firsts.values() for p in place_predicates(task, name))


def _action_text(
    j: int, act: GroundAction, facts: dict[str, int], not_first: bool, blocked: list[int], frees: list[int]
) -> str:
    pre = [f"(f{facts[p]})" for p in sorted(act.pre_pos)]
    pre += [f"(not (f{facts[p]}))" for p in sorted(act.pre_neg)]
    if not_first:
        pre.append(f"(not ({_START}))")
    pre += [f"(not (kt-blocked{b}))" for b in blocked]
    # PDDL applies deletes before adds, as GroundAction.apply does; an atom both deleted and added
    # stays true, so it is only added here.
    eff = [f"(f{facts[p]})" for p in sorted(act.add)]
    eff += [f"(not (f{facts[p]}))" for p in sorted(act.delete - act.add)]
    eff.append(f"(not ({_START}))")
    eff += [f"(not (kt-blocked{b}))" for b in frees]
    return (
        f"  (:action a{j}\n    :parameters ()\n    :precondition (and {' '.join(pre)})\n"
        f"    :effect (and {' '.join(eff)}))\n"
    )


def grounded_pddl(task: Task, query: ReplanQuery) -> GroundedPDDL:
    """The task, grounded, from ``query.state``, with the query's actions forbidden."""
    facts = _facts(task, query.state)
    not_first = {normalise_action(a) for a in query.not_first}
    never = {normalise_action(a) for a in query.never}
    kept = [a for a in task.actions if a.name not in never]
    # each blocked action: a fact true at the start, required false by it, made false by any
    # action that takes away something that was in one of its places at the start (not one that
    # the plan itself put there, which would unblock it by putting a block down and up again)
    blocked = sorted(normalise_action(a) for a in query.blocked if normalise_action(a) not in never)
    # (blocked action, what frees it): a deleted start atom's predicate, or a place atom naming an object
    freed_by: list[tuple[str, frozenset[str], frozenset[str]]] = [
        (b, place_predicates(task, b), frozenset()) for b in blocked
    ]
    if query.blocked_by:
        places = _all_places(task)
        freed_by += [
            (normalise_action(a), places, frozenset(objs))
            for a, objs in query.blocked_by
            if normalise_action(a) not in never
        ]
    blocks_of: dict[str, list[int]] = {}
    for i, (b, _, _) in enumerate(freed_by):
        blocks_of.setdefault(b, []).append(i)

    def frees(a: GroundAction) -> list[int]:
        gone = a.delete & query.state
        return [
            i
            for i, (_, ps, objs) in enumerate(freed_by)
            if any(_pred(x) in ps and (not objs or objs & set(Atom.parse(x).args)) for x in gone)
        ]

    preds = " ".join(
        [f"(f{i})" for i in range(len(facts))] + [f"(kt-blocked{i})" for i in range(len(freed_by))]
    )
    actions = "".join(
        _action_text(j, a, facts, a.name in not_first, blocks_of.get(a.name, []), frees(a))
        for j, a in enumerate(kept)
    )
    domain = (
        "(define (domain kt-grounded)\n  (:requirements :strips :negative-preconditions)\n"
        f"  (:predicates ({_START}) {preds})\n{actions})\n"
    )
    init = " ".join(
        [
            f"({_START})",
            *(f"(f{facts[p]})" for p in sorted(query.state)),
            *(f"(kt-blocked{i})" for i in range(len(freed_by))),
        ]
    )
    goal = [f"(f{facts[p]})" for p in sorted(task.goal_pos)]
    goal += [f"(not (f{facts[p]}))" for p in sorted(task.goal_neg)]
    problem = (
        "(define (problem kt-replan)\n  (:domain kt-grounded)\n"
        f"  (:init {init})\n  (:goal (and {' '.join(goal)})))\n"
    )
    return GroundedPDDL(domain, problem, tuple(a.name for a in kept))


def replan(task: Task, query: ReplanQuery, timeout: float) -> TopKResult:
    """One plan for ``query`` within ``timeout`` seconds, as ground action names of ``task``.

    SOLVED with one plan; UNSOLVABLE when the greedy search proved that no plan avoids the
    forbidden actions (from that state); TIMEOUT or CRASHED otherwise (see
    :func:`~kinotamp.symbolic.topk.plan_satisficing`)."""
    if task.is_goal(query.state):
        return TopKResult(TopKStatus.SOLVED, ((),), (0.0,), 0.0, "the state already satisfies the goal")
    g = grounded_pddl(task, query)
    with tempfile.TemporaryDirectory(prefix="kinotamp-replan-") as tmp:
        dom, prob = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
        dom.write_text(g.domain, encoding="utf-8")
        prob.write_text(g.problem, encoding="utf-8")
        # Invariant synthesis (mutex groups) over thousands of 0-ary predicates takes the
        # translator ~10 s at Blocksworld n=16 and finds nothing a propositional task needs.
        result = plan_satisficing(dom, prob, timeout, ("--invariant-generation-max-candidates", "0"))
    if not result.plans:
        return result
    plan = tuple(_name(g.actions, a) for a in result.plans[0])
    return TopKResult(result.status, (plan,), (float(len(plan)),), result.seconds, "one plan by replanning")


def _name(actions: tuple[str, ...], step: str) -> str:
    label = step.split()[0]
    if not (label.startswith("a") and label[1:].isdigit() and int(label[1:]) < len(actions)):
        raise ValueError(f"the replanner returned an action '{step}' that the grounded task lacks")
    return actions[int(label[1:])]
