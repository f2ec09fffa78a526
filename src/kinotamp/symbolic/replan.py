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

__all__ = [
    "ReplanQuery",
    "GroundedPDDL",
    "capacity_after",
    "grounded_pddl",
    "matches",
    "place_pattern",
    "place_predicates",
    "replan",
]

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
    # refused because of these objects (a tower in the arm's way): allowed while one of them, or
    # something on it, is away from where it stood (an action deleting a place atom of the start
    # that names one of them), refused again once it is back (an action adding that atom again)
    blocked_by: tuple[tuple[str, frozenset[str]], ...] = ()
    # (place pattern, most atoms matching it at once): a support that geometry found full. A
    # pattern is an atom with "?" for the object put there (Blocksworld: the part of the table the
    # arm reaches holds so many blocks, ("(on-table ?)", 8); Kitchen: ("(on ? sink)", 3))
    capacity: tuple[tuple[str, int], ...] = ()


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
    act: GroundAction,
    facts: dict[str, int],
    not_first: bool,
    blocked: list[int],
    frees: list[int],
    rearms: list[int],
    copies: list[tuple[str, list[str], list[str]]],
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
    eff += [f"(not (kt-blocked{b}))" for b in frees if b not in rearms]
    eff += [f"(kt-blocked{b})" for b in rearms]
    return "".join(
        f"  (:action {name}\n    :parameters ()\n    :precondition (and {' '.join(pre + more_pre)})\n"
        f"    :effect (and {' '.join(eff + more_eff)}))\n"
        for name, more_pre, more_eff in copies
    )


def matches(atom: str, pattern: str) -> bool:
    """Whether ``atom`` fits ``pattern``, an atom with "?" for any argument."""
    a, p = Atom.parse(atom), Atom.parse(pattern)
    return (
        a.pred == p.pred and len(a.args) == len(p.args) and all(q in ("?", x) for x, q in zip(a.args, p.args))
    )


def place_pattern(atom: str, obj: str) -> str:
    """The place atom ``atom`` with the object put there, ``obj``, as "?": (on-table b) -> (on-table ?)."""
    a = Atom.parse(atom)
    return f"({' '.join((a.pred, *('?' if x == obj else x for x in a.args)))})"


def capacity_after(
    task: Task, state: frozenset[str], action: str, objects: frozenset[str]
) -> list[tuple[str, int]]:
    """What a put-down that found no free pose in ``state`` says: the fixed support it puts its
    object on (a place atom naming no free object of ``objects`` besides it: the table, a region)
    holds no more than it does now, nor fewer than the goal puts there. (pattern, cap) pairs."""
    args = Atom.parse(f"({action})").args
    obj = args[0] if args else ""
    places = place_predicates(task, action)
    out = []
    for atom in sorted(task.action(action).add):
        pattern = place_pattern(atom, obj)
        parsed = Atom.parse(pattern)
        if parsed.pred not in places or "?" not in parsed.args or set(parsed.args) & objects:
            continue
        here = sum(1 for x in state if matches(x, pattern))
        goal = sum(1 for x in task.goal_pos if matches(x, pattern))
        out.append((pattern, max(goal, here)))
    return out


def _capacity_levels(task: Task, query: ReplanQuery) -> list[tuple[str, int, int, int]]:
    """Per capped place pattern: (pattern, its count in the state, the cap, the top level a
    counter needs: the larger of the two, since a state may already hold more than a cap learned
    elsewhere; the plan may then only lower it)."""
    out = []
    for pattern, cap in query.capacity:
        count = sum(1 for x in query.state if matches(x, pattern))
        if any(matches(x, pattern) for a in task.actions for x in a.add):
            out.append((pattern, count, cap, max(cap, count)))
    return out


def _delta(act: GroundAction, pattern: str) -> int:
    """How many atoms fitting ``pattern`` ``act`` adds less those it deletes (where it applies, an
    atom it adds is false before and one it deletes true; one it both deletes and adds stays)."""
    add = {x for x in act.add - act.delete if matches(x, pattern)}
    gone = {x for x in act.delete - act.add if matches(x, pattern)}
    return len(add) - len(gone)


def _counted(
    j: int, act: GroundAction, levels: list[tuple[str, int, int, int]]
) -> list[tuple[str, list[str], list[str]]]:
    """The copies of ground action ``j`` that keep count of the capped predicates: (name, extra
    preconditions, extra effects), one copy per counter level it may start from."""
    copies: list[tuple[str, list[str], list[str]]] = [(f"a{j}", [], [])]
    for c, (pattern, _, cap, top) in enumerate(levels):
        d = _delta(act, pattern)
        if d == 0:
            continue
        nxt = []
        for k in range(top + 1):
            if not 0 <= k + d <= top or (d > 0 and k + d > cap):
                continue
            for name, pre, eff in copies:
                nxt.append(
                    (
                        f"{name}c{c}l{k}",
                        [*pre, f"(kt-count{c}-{k})"],
                        [*eff, f"(not (kt-count{c}-{k}))", f"(kt-count{c}-{k + d})"],
                    )
                )
        copies = nxt
    return copies


_Block = tuple[str, frozenset[str], frozenset[str]]  # (blocked action, freeing predicates, blockers)


def _blocks(task: Task, query: ReplanQuery, never: set[str]) -> list[_Block]:
    """Each blocked action with what frees it: a fact true at the start, required false by it,
    made false by any action that takes away something that was in one of its places at the
    start (not one that the plan itself put there, which would unblock it by putting a block down
    and up again), or for ``blocked_by``, a place atom of the start naming one of its blockers."""
    blocked = sorted(normalise_action(a) for a in query.blocked if normalise_action(a) not in never)
    out: list[_Block] = [(b, place_predicates(task, b), frozenset()) for b in blocked]
    if query.blocked_by:
        places = _all_places(task)
        out += [
            (normalise_action(a), places, frozenset(objs))
            for a, objs in query.blocked_by
            if normalise_action(a) not in never
        ]
    return out


def _named(blocks: list[_Block], atoms: frozenset[str], blockers_only: bool) -> list[int]:
    """The blocks whose kind of place one of ``atoms`` is and, for a ``blocked_by`` block, that
    name one of its blockers (a plain block matches by kind alone unless ``blockers_only``)."""
    return [
        i
        for i, (_, ps, objs) in enumerate(blocks)
        if (objs or not blockers_only)
        and any(_pred(x) in ps and (not objs or objs & set(Atom.parse(x).args)) for x in atoms)
    ]


def _frees(blocks: list[_Block], state: frozenset[str], a: GroundAction) -> list[int]:
    """The blocks ``a`` lifts: it takes away a start atom of their kind (naming a blocker)."""
    return _named(blocks, a.delete & state, blockers_only=False)


def _rearms(blocks: list[_Block], state: frozenset[str], a: GroundAction) -> list[int]:
    """The blocks ``a`` sets again: it puts a blocker back where it stood at the start."""
    return _named(blocks, (a.add - a.delete) & state, blockers_only=True)


def grounded_pddl(task: Task, query: ReplanQuery) -> GroundedPDDL:
    """The task, grounded, from ``query.state``, with the query's actions forbidden."""
    facts = _facts(task, query.state)
    not_first = {normalise_action(a) for a in query.not_first}
    never = {normalise_action(a) for a in query.never}
    kept = [a for a in task.actions if a.name not in never]
    freed_by = _blocks(task, query, never)
    blocks_of: dict[str, list[int]] = {}
    for i, (b, _, _) in enumerate(freed_by):
        blocks_of.setdefault(b, []).append(i)
    levels = _capacity_levels(task, query)
    preds = " ".join(
        [f"(f{i})" for i in range(len(facts))]
        + [f"(kt-blocked{i})" for i in range(len(freed_by))]
        + [f"(kt-count{c}-{k})" for c, (_, _, _, top) in enumerate(levels) for k in range(top + 1)]
    )
    actions = "".join(
        _action_text(
            a,
            facts,
            a.name in not_first,
            blocks_of.get(a.name, []),
            _frees(freed_by, query.state, a),
            _rearms(freed_by, query.state, a),
            _counted(j, a, levels),
        )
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
            *(f"(kt-count{c}-{count})" for c, (_, count, _, _) in enumerate(levels)),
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
    label = step.split()[0].split("c")[0]  # a<j>, or a<j>c<counter>l<level> for a counted copy
    if not (label.startswith("a") and label[1:].isdigit() and int(label[1:]) < len(actions)):
        raise ValueError(f"the replanner returned an action '{step}' that the grounded task lacks")
    return actions[int(label[1:])]
