"""Replanning from failure: where the tree's actions at a node failed in every retry, or the whole
tree is exhausted, ask the symbolic layer (:mod:`kinotamp.symbolic.replan`) for a plan from a
reached discrete state that avoids what geometry refused, and merge it into the state graph; and
merge K*'s plans once it finishes in the background.

:class:`Replanning` is a base of :class:`~kinotamp.search.planner.Planner` (whose set-up gives it
its attributes); the search loop decides when to call it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from kinotamp.model import Atom, HybridNode, ViolationKind
from kinotamp.search.bookkeeping import Bookkeeping
from kinotamp.symbolic.graph import merge_plans

if TYPE_CHECKING:
    from kinotamp.symbolic.replan import ReplanQuery
    from kinotamp.symbolic.topk import TopKJob, TopKResult

__all__ = ["Replanning"]


class Replanning(Bookkeeping):
    """Asking the symbolic layer for new plans from the tree's reached states, and merging them
    (and K*'s background plans) into the state graph."""

    _topk_job: TopKJob | None  # K* still running in the background (see start_state_graph)
    _asked: set  # (graph node, ReplanQuery) pairs already put to the replanner
    _capacity: dict[str, int]  # place pattern -> the most objects geometry found room for there

    def _replan_from(self, node: HybridNode, why: str) -> bool:
        """Ask the symbolic layer for a plan from ``node``'s discrete state whose first action is
        none of those tried from there; merge it into the graph. True when it added an edge at
        ``node`` (the node is then resumable); at most ``config.replans`` times per node."""
        cfg = self.config
        left = self.time_left()
        if len(node.replans) >= cfg.replans or self.graph.is_goal(node.state) or left < 1.0:
            return False
        tried = frozenset(a.action for a in node.attempts)
        queries = self._replan_queries(node, tried)
        node.replans.append({"why": why})  # counts towards the limit even where nothing is asked
        asked = self._ask_replanner(node, queries)
        if asked is None:
            return False
        q, result = asked
        record = node.replans[-1]
        record.update(
            {
                "forbidden_first": sorted(q.not_first),
                "forbidden": sorted(q.never),
                "blocked": sorted(q.blocked),
                "blocked_by": {a: sorted(o) for a, o in q.blocked_by},
                "capacity": dict(q.capacity),
                "status": result.status.value,
                "seconds": round(result.seconds, 3),
                "plan_length": len(result.plans[0]) if result.plans else 0,
            }
        )
        if not result.plans or not result.plans[0]:
            node.notes.append(
                f"replanning from here found no plan avoiding {len(tried)} tried actions "
                f"({result.status.value}: {result.detail})"
            )
            return False
        return self._extend_graph_at(node, why, result.plans[0], result.seconds, record)

    def _replan_queries(self, node: HybridNode, tried: frozenset[str]) -> list[ReplanQuery]:
        """The replanning queries from ``node``, strictest first."""
        from kinotamp.symbolic.replan import ReplanQuery

        # What geometry refused here (tried, never refined): first asked to be avoided everywhere in
        # the new plan, since forbidding it only as the first step invites a detour that comes
        # straight back to it (stack b c, unstack b c, the same put-down); where that leaves no plan
        # (the goal needs the action), only as the first step.
        refused = frozenset(a for a in tried if not any(b.feasible for b in node.attempts if b.action == a))
        here = self.graph.states[node.state]
        tried = tried | self._loops_back(node)
        self._learn_capacity(node, here, refused)
        caps = tuple(sorted(self._capacity.items()))
        queries = [ReplanQuery(here, not_first=tried, never=refused, capacity=caps)]
        if refused:
            # refused while the objects they ran into stand where they stood (where the failures
            # name any), or until something is taken from where they put things; then first only
            blockers = self._blockers(node, refused)
            if blockers:
                queries.append(ReplanQuery(here, not_first=tried, blocked_by=blockers, capacity=caps))
            queries += [
                ReplanQuery(here, not_first=tried, blocked=refused, capacity=caps),
                ReplanQuery(here, not_first=tried, capacity=caps),
            ]
        if caps:  # a cap learned on another branch may be too tight here: last, the plain question
            queries.append(ReplanQuery(here, not_first=tried))
        return queries

    def _loops_back(self, node: HybridNode) -> frozenset[str]:
        """The actions from ``node``'s discrete state into one the tree does not enter from there
        (:meth:`_closed_states`; they are not refined, see :meth:`_candidates`): not wanted as a new
        plan's first step either."""
        here = self.graph.states[node.state]
        closed = {self.graph.states[s] for s in self._closed_states(node)}
        return frozenset(a.name for a in self.task.actions if a.applicable(here) and a.apply(here) in closed)

    def _ask_replanner(
        self, node: HybridNode, queries: list[ReplanQuery]
    ) -> tuple[ReplanQuery, TopKResult] | None:
        """Put the queries not yet asked at ``node`` to the replanner until one gives a plan; the
        last query looked at and the last result, or None when none was asked."""
        from kinotamp.symbolic.replan import replan

        result = None
        q = queries[-1]
        for q in queries:
            if (node.state, q) in self._asked or self.time_left() < 1.0:
                continue
            self._asked.add((node.state, q))
            self.clock.lap("bookkeeping")
            result = replan(self.task, q, min(self.config.replan_timeout, self.time_left() / 4))
            self.clock.lap("symbolic")
            self.stats.replans += 1
            if node.replans:  # every question put, in order: its kind, the answer and its time
                node.replans[-1].setdefault("asked", []).append(
                    {
                        "query": _query_kind(q),
                        "status": result.status.value,
                        "seconds": round(result.seconds, 3),
                    }
                )
            if result.plans and result.plans[0]:
                break
        return None if result is None else (q, result)

    def _extend_graph_at(
        self, node: HybridNode, why: str, plan: Sequence[str], seconds: float, record: dict
    ) -> bool:
        """Merge a replanned ``plan`` from ``node`` into the graph; True (``node`` made resumable)
        when that gave ``node`` a new out-edge."""
        before = len(self.graph.out_edges(node.state))
        ext = self.graph.extend(node.state, plan, f"{why} at {node.name}", seconds)
        self.stats.graph_extensions.append({"node": node.id, **ext.to_dict()})
        record.update(new_edges=ext.new_edges, new_states=ext.new_states, first=plan[0])
        self._graph_grew()
        if len(self.graph.out_edges(node.state)) == before:
            return False
        node.notes.append(
            f"graph extended here ({why}): a {len(plan)}-action plan starting "
            f"'{plan[0]}', {ext.new_states} new states, {ext.new_edges} new edges"
        )
        node.exhausted, node.rounds = False, 0
        node.backtracked_to = min(node.backtracked_to, self.config.max_backtracks - 1)
        self._notify(node, f"replanned from {node.name}: {len(plan)} actions, first '{plan[0]}'")
        return True

    def _learn_capacity(self, node: HybridNode, state: frozenset[str], refused: frozenset[str]) -> None:
        """Remember, per place pattern, the fewest objects a fixed support held where putting one
        more there found no free pose in most tries (:func:`~kinotamp.symbolic.replan.capacity_after`)."""
        from kinotamp.symbolic.replan import capacity_after

        names = frozenset(self.world.object_names)
        for a in sorted(refused):
            fails = [t.violation.kind for t in node.attempts if t.action == a and t.violation is not None]
            if not fails or 2 * fails.count(ViolationKind.NO_GOAL_SAMPLE) < len(fails):
                continue
            for pattern, cap in capacity_after(self.task, state, a, names):
                self._capacity[pattern] = min(cap, self._capacity.get(pattern, cap))

    def _blockers(self, node: HybridNode, refused: frozenset[str]) -> tuple[tuple[str, frozenset[str]], ...]:
        """For each refused action, the scene objects its failures at ``node`` ran into (not the
        object it handles)."""
        names = set(self.world.object_names)
        out = []
        for a in sorted(refused):
            handled = set(Atom.parse(a).args[:1])
            hit = {
                o
                for t in node.attempts
                if t.action == a and t.violation is not None
                for o in t.violation.objects
                if o in names and o not in handled
            }
            if hit:
                out.append((a, frozenset(hit)))
        return tuple(out)

    def _poll_topk(self) -> None:
        """Merge K*'s plans into the graph once it finishes in the background."""
        job = self._topk_job
        if job is None:
            return
        result = job.poll()
        if result is None:
            return
        self._topk_job = None
        if result.plans:
            self.clock.lap("bookkeeping")
            merge_plans(self.graph, result.plans, "K* finished in the background", result.seconds)
            self.clock.lap("symbolic")
            self.stats.plans = len(self.graph.plans)
            self.stats.graph_extensions.append({"node": 0, **self.graph.extensions[-1].to_dict()})
            self._graph_grew()
            self._notify(self.tree.root, f"K* finished: {len(result.plans)} plans join the graph")

    def _graph_grew(self) -> None:
        self.stats.graph_nodes, self.stats.graph_edges = len(self.graph), len(self.graph.edges)
        for n in self.tree.nodes:  # new plans may bring nodes closer to the goal
            n.distance = self.graph.distance[n.state]

    def _replan_anywhere(self) -> HybridNode | None:
        """With the whole tree exhausted: replan from the reached nodes nearest the goal (deepest
        first among equals) until one gains an edge; that node, or None."""
        order = sorted(
            (
                n
                for n in self.tree.nodes
                if len(n.replans) < self.config.replans and not self.graph.is_goal(n.state)
            ),
            key=lambda n: (10**6 if n.distance is None else n.distance, -n.depth, n.id),
        )
        for n in order:
            if self.time_left() < 1.0:
                return None
            if self._replan_from(n, "the whole tree was exhausted"):
                return n
        return None


def _query_kind(q: ReplanQuery) -> str:
    """What a replanning question forbids: never, blocked_by, blocked, first (with or without capacity)."""
    if q.never:
        return "never"
    if q.blocked_by:
        return "blocked_by"
    if q.blocked:
        return "blocked"
    return "first" if q.capacity else "first, no capacity"
