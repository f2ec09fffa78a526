"""The default, offline guide: no network, no images.

Successor: the child nearest to a goal in the state graph (an action deferred at the node by a
backtrack comes last), then the cheapest motion, then the first made.

Backtrack: use the violation feedback. The blockers the failed refinements name (the block that
occupies a placement, the tower the forearm hits) are in conflict, and where each of them stands
is decided by the bottom of its stack (its *root*). The search backs up to just before the most
recent action on the current branch that moved a blocker's root, so that placement is sampled
afresh (the block put down too close to where the tower now stands goes elsewhere, and what
stands on it follows; the food that took the stove's last good spot moves over). When that bottom
has not moved on this branch (a stack of the initial scene), it backs up to just before the
latest action that built the stack up under the blocker, and has that action tried last there
(``Choice.avoid``), so the block goes elsewhere. With no blocker named, the same for the object
that was being moved. Failing that: a node whose discrete state can act on a blocker (an
outgoing action names it), so that object can be moved first; then the deepest node (the most
recent decision, so little work is thrown away), then the nearest to a goal, then the least often
resumed.
"""

from __future__ import annotations

from collections.abc import Iterable

from kinotamp.model.atoms import Atom
from kinotamp.model.guide import Choice, GuideContext, GuideStats
from kinotamp.model.tree import HybridNode
from kinotamp.model.violations import Violation

__all__ = ["HeuristicGuide", "blockers", "moved_object", "root", "stack_below"]


def blockers(feedback: list[Violation], movable: frozenset[str]) -> set[str]:
    """Movable objects that violations name besides the one each refinement was moving."""
    out: set[str] = set()
    for v in feedback:
        out |= {o for o in v.objects[1:] if o in movable and o != v.objects[0]}
    return out


def stack_below(atoms: Iterable[str], obj: str, movable: frozenset[str]) -> list[str]:
    """``obj`` and what it stands on, down to the bottom of its stack (``(on a b)`` atoms,
    movable supports only)."""
    below = {}
    for a in map(Atom.parse, atoms):
        if a.pred == "on" and len(a.args) == 2 and a.args[1] in movable:
            below[a.args[0]] = a.args[1]
    out = [obj]
    while obj in below and below[obj] not in out:
        obj = below[obj]
        out.append(obj)
    return out


def root(atoms: Iterable[str], obj: str, movable: frozenset[str]) -> str:
    """The bottom of the stack ``obj`` stands in."""
    return stack_below(atoms, obj, movable)[-1]


class HeuristicGuide:
    """The default guide: nearest to the goal first; backtracks to where the blockers a failure names can be
    moved."""

    name = "heuristic"

    def __init__(self) -> None:
        self.stats = GuideStats()

    def choose_successor(self, ctx: GuideContext, node: HybridNode, children: list[HybridNode]) -> Choice:
        """The child nearest the goal (deferred actions last, then the cheaper motion, then the oldest)."""
        self.stats.calls += 1
        best = min(children, key=lambda c: (c.action in node.deferred, _dist(c), _cost(node, c), c.id))
        return Choice(
            best.id,
            f"{best.name}: {_dist(best)} actions from a goal, motion cost {_cost(node, best):.2f} rad",
        )

    def choose_backtrack(
        self, ctx: GuideContext, stuck: HybridNode, candidates: list[HybridNode], feedback: list[Violation]
    ) -> Choice:
        """Where to resume after ``stuck`` failed: a node from which the objects in the way can be moved
        first."""
        self.stats.calls += 1
        block = blockers(feedback, ctx.movable)
        moving = {v.objects[0] for v in feedback if v.objects and v.objects[0] in ctx.movable}
        allowed = {n.id for n in candidates}
        path = ctx.tree.path_to(stuck.id)[1:]

        def latest_move(objs: set[str]) -> HybridNode | None:
            for n in reversed(path):
                if moved_object(n) in objs and n.parent in allowed:
                    return n
            return None

        # first where the stacks in the way stand, then what made them tall, then what was being moved
        for conflict in (block, moving):
            roots = {root(stuck.atoms, o, ctx.movable) for o in conflict}
            n = latest_move(roots)
            if n is not None and n.parent is not None:
                p = ctx.tree[n.parent]
                return Choice(
                    p.id,
                    f"{p.name}: undo '{n.action}', the latest move of {moved_object(n)}, "
                    f"under {', '.join(sorted(conflict))} (in conflict)",
                )
            if conflict is block:
                stacked = set().union(*(stack_below(stuck.atoms, o, ctx.movable) for o in block))
                n = latest_move(stacked)
                if n is not None and n.parent is not None and n.action is not None:
                    p = ctx.tree[n.parent]
                    return Choice(
                        p.id,
                        f"{p.name}: undo '{n.action}' and try it last: it built up the stack of "
                        f"{', '.join(sorted(block))} (in conflict), whose bottom has not moved",
                        avoid=(n.action,),
                    )

        def can_move_blocker(n: HybridNode) -> bool:
            return bool(block) and any(
                set(Atom.parse(e.action).args) & block for e in ctx.graph.out_edges(n.state)
            )

        best = min(
            candidates, key=lambda n: (not can_move_blocker(n), -n.depth, _dist(n), n.backtracked_to, n.id)
        )
        why = f"{best.name} (depth {best.depth})"
        if can_move_blocker(best):
            why += f": from here {', '.join(sorted(block))} can be moved first"
        return Choice(best.id, why)


def moved_object(n: HybridNode) -> str | None:
    """The object that the action leading to ``n`` moved: the one its refinement picked or placed
    (None for a symbolic-only action such as clean or cook); for a node without its refinement
    (read back from JSON), the action's first argument, as in both shipped domains. An object
    that is only a support (``stack teal blue`` does not move ``blue``) does not count."""
    if not n.action:
        return None
    ref = getattr(n, "refinement", None)
    if ref is not None:
        return ref.obj if ref.primitive != "none" else None
    args = Atom.parse(n.action).args
    return args[0] if args else None


def _dist(n: HybridNode) -> int:
    return 10**6 if n.distance is None else n.distance


def _cost(parent: HybridNode, child: HybridNode) -> float:
    for a in parent.attempts:
        if a.child == child.id:
            return a.motion_cost
    return 0.0
