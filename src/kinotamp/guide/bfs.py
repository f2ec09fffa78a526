"""The paper's ablation without a model: breadth-first over discrete states.

Successor: the first child whose discrete state the tree has not reached before. Backtrack: the
earliest-made node whose discrete state still has an outgoing action to a state the tree has not
reached (the first unvisited discrete node); failing that, the earliest-made node.
"""

from __future__ import annotations

from kinotamp.model.guide import Choice, GuideContext, GuideStats
from kinotamp.model.tree import HybridNode
from kinotamp.model.violations import Violation

__all__ = ["BFSGuide"]


class BFSGuide:
    """Breadth-first guide: prefers discrete states not reached before, then the earliest node."""

    name = "bfs"

    def __init__(self) -> None:
        self.stats = GuideStats()

    def choose_successor(self, ctx: GuideContext, node: HybridNode, children: list[HybridNode]) -> Choice:
        """The first child in a discrete state the tree had not reached before (else the first child)."""
        self.stats.calls += 1
        first_at: dict[int, int] = {}
        for n in ctx.tree.nodes:
            first_at.setdefault(n.state, n.id)
        for c in children:
            if first_at[c.state] == c.id:
                return Choice(c.id, f"{c.name}: the first child in a discrete state not reached before")
        return Choice(children[0].id, f"{children[0].name}: every child's discrete state was reached before")

    def choose_backtrack(
        self, ctx: GuideContext, stuck: HybridNode, candidates: list[HybridNode], feedback: list[Violation]
    ) -> Choice:
        """The earliest candidate with an unvisited discrete successor (else the earliest candidate)."""
        self.stats.calls += 1
        reached = {n.state for n in ctx.tree.nodes}
        for n in sorted(candidates, key=lambda n: n.id):
            if any(e.target not in reached for e in ctx.graph.out_edges(n.state)):
                return Choice(n.id, f"{n.name}: the earliest node with an unvisited discrete successor")
        first = min(candidates, key=lambda n: n.id)
        return Choice(first.id, f"{first.name}: the earliest node that can still be resumed")
