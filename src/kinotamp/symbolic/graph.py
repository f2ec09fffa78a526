"""The discrete state graph G: top-k plans replayed and merged into states and actions.

Nodes are states (``frozenset[str]``), edges are ground actions. Every plan is replayed with the
project's own successor function, so a plan that does not apply (or does not reach the goal) is an
error, never silently skipped. Loops in plans are harmless: a revisited state is the same node.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import deque
from collections.abc import Iterable, Sequence

from kinotamp.errors import PlanError
from kinotamp.symbolic.pddl import Task, normalise_action
from kinotamp.symbolic.topk import TopKJob, TopKResult, plan_topk

__all__ = [
    "GraphEdge",
    "GraphExtension",
    "GraphResult",
    "StateGraph",
    "build_state_graph",
    "plan_state_graph",
    "start_state_graph",
    "merge_plans",
]


@dataclasses.dataclass(frozen=True, slots=True)
class GraphEdge:
    """An edge of the state graph: a ground action from one discrete state to another."""

    source: int
    target: int
    action: str


@dataclasses.dataclass(frozen=True, slots=True)
class GraphExtension:
    """A plan merged into the graph from a state the search reached, and why it was asked for."""

    source: int
    plan: tuple[str, ...]
    reason: str
    new_edges: int
    new_states: int
    seconds: float = 0.0

    def to_dict(self) -> dict:
        """The extension as JSON data."""
        return {
            "source": self.source,
            "reason": self.reason,
            "plan": list(self.plan),
            "new_edges": self.new_edges,
            "new_states": self.new_states,
            "seconds": round(self.seconds, 3),
        }


class StateGraph:
    """States as integer ids (the initial state is 0), in the order the plans first reach them."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.states: list[frozenset[str]] = []
        self._ids: dict[frozenset[str], int] = {}
        self._out: list[dict[str, GraphEdge]] = []  # per node: action -> edge
        self.plans: list[tuple[str, ...]] = []
        self.extensions: list[GraphExtension] = []
        self._distance: list[int | None] | None = None
        self.init = self._node(task.init)

    # -- construction --------------------------------------------------------------------------

    def _node(self, state: frozenset[str]) -> int:
        nid = self._ids.get(state)
        if nid is None:
            nid = len(self.states)
            self._ids[state] = nid
            self.states.append(state)
            self._out.append({})
        return nid

    def add_plan(self, plan: Sequence[str], label: str = "plan", start: int | None = None) -> int:
        """Replay ``plan`` from the initial state (or from node ``start``) and merge its states and
        actions; returns how many edges were new. A plan from ``start`` is kept in
        :attr:`extensions`, one from the initial state in :attr:`plans`."""
        here = self.init if start is None else start
        state = self.states[here]
        before = sum(len(e) for e in self._out)
        steps = tuple(normalise_action(a) for a in plan)
        for i, name in enumerate(steps, start=1):
            if not self.task.has_action(name):
                schema = name.split(" ", 1)[0]
                raise PlanError(
                    f"{label} step {i}: unknown action '{name}' (no ground action of that name; "
                    f"is '{schema}' declared with these argument types?)"
                )
            act = self.task.action(name)
            if not act.applicable(state):
                missing = sorted(act.pre_pos - state)
                present = sorted(act.pre_neg & state)
                why = ", ".join([f"{a} is false" for a in missing] + [f"{a} is true" for a in present])
                raise PlanError(f"{label} step {i}: '{name}' is not applicable: {why}")
            state = act.apply(state)
            there = self._node(state)
            self._out[here].setdefault(name, GraphEdge(here, there, name))
            here = there
        self._distance = None
        if not self.task.is_goal(state):
            unmet = sorted(self.task.goal_pos - state) + [
                f"(not {a})" for a in sorted(self.task.goal_neg & state)
            ]
            raise PlanError(f"{label} ends in a state that misses the goal: {', '.join(unmet)}")
        if start is None:
            self.plans.append(steps)
        return sum(len(e) for e in self._out) - before

    def extend(self, start: int, plan: Sequence[str], reason: str, seconds: float = 0.0) -> GraphExtension:
        """Merge a plan found from node ``start`` (by replanning) and record where and why."""
        new_states = len(self.states)
        new_edges = self.add_plan(plan, label=f"replanned plan from node {start}", start=start)
        ext = GraphExtension(
            start,
            tuple(normalise_action(a) for a in plan),
            reason,
            new_edges,
            len(self.states) - new_states,
            seconds,
        )
        self.extensions.append(ext)
        return ext

    @property
    def distance(self) -> list[int | None]:
        """Fewest actions from each node to a goal node (``None``: no goal reachable in G)."""
        if self._distance is None:
            self._distance = self._distances()
        return self._distance

    def _distances(self) -> list[int | None]:
        # A backward breadth-first search from every goal node.
        into: list[list[int]] = [[] for _ in self.states]
        for edges in self._out:
            for e in edges.values():
                into[e.target].append(e.source)
        dist: list[int | None] = [None] * len(self.states)
        queue: deque[tuple[int, int]] = deque()
        for nid in self.goal_nodes:
            dist[nid] = 0
            queue.append((nid, 0))
        while queue:
            n, d = queue.popleft()
            for m in into[n]:
                if dist[m] is None:
                    dist[m] = d + 1
                    queue.append((m, d + 1))
        return dist

    # -- queries -------------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.states)

    def id_of(self, state: frozenset[str]) -> int | None:
        """The node of discrete state ``state``; None if the graph lacks it."""
        return self._ids.get(state)

    def out_edges(self, node: int) -> list[GraphEdge]:
        """The edges leaving ``node``."""
        return list(self._out[node].values())

    @property
    def edges(self) -> list[GraphEdge]:
        """Every edge of the graph."""
        return [e for edges in self._out for e in edges.values()]

    @property
    def goal_nodes(self) -> list[int]:
        """The nodes whose discrete state satisfies the goal."""
        return [i for i, s in enumerate(self.states) if self.task.is_goal(s)]

    def is_goal(self, node: int) -> bool:
        """True when ``node``'s discrete state satisfies the goal."""
        return self.task.is_goal(self.states[node])

    # -- export --------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The graph as JSON data (graph.json)."""
        return {
            "problem": self.task.name,
            "domain": self.task.domain_name,
            "init": self.init,
            "goal": sorted(self.task.goal_pos) + [f"(not {a})" for a in sorted(self.task.goal_neg)],
            "plans": [list(p) for p in self.plans],
            "extensions": [x.to_dict() for x in self.extensions],
            "nodes": [
                {
                    "id": i,
                    "atoms": sorted(s),
                    "goal": self.task.is_goal(s),
                    "distance": self.distance[i],
                }
                for i, s in enumerate(self.states)
            ],
            "edges": [{"source": e.source, "target": e.target, "action": e.action} for e in self.edges],
        }

    def to_json(self, indent: int | None = 1) -> str:
        """The graph as JSON text."""
        return json.dumps(self.to_dict(), indent=indent, sort_keys=False) + "\n"

    def to_dot(self) -> str:
        """Graphviz DOT: the initial node is a box, goal nodes are double circles; each node's
        tooltip lists the atoms that differ from the initial state."""
        lines = [
            "digraph state_graph {",
            "  rankdir=LR;",
            '  node [shape=circle, fontname="Helvetica", fontsize=10];',
            '  edge [fontname="Helvetica", fontsize=8];',
        ]
        init = self.states[self.init]
        for i, s in enumerate(self.states):
            shape = "doublecircle" if self.task.is_goal(s) else ("box" if i == self.init else "circle")
            d = self.distance[i]
            label = f"{i}\\nd={d if d is not None else '-'}"
            diff = sorted(f"+{a}" for a in s - init) + sorted(f"-{a}" for a in init - s)
            tooltip = _dot_escape(" ".join(diff) or "initial state")
            lines.append(f'  n{i} [label="{label}", shape={shape}, tooltip="{tooltip}"];')
        for e in self.edges:
            lines.append(f'  n{e.source} -> n{e.target} [label="{_dot_escape(e.action)}"];')
        lines.append("}")
        return "\n".join(lines) + "\n"


def _dot_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def build_state_graph(task: Task, plans: Iterable[Sequence[str]]) -> StateGraph:
    """Merge ``plans`` (each a sequence of action names) into a :class:`StateGraph`.

    Duplicate plans are merged once. Raises :class:`PlanError` for a plan that does not replay.
    """
    graph = StateGraph(task)
    _add_new_plans(graph, plans, "")
    return graph


def _add_new_plans(graph: StateGraph, plans: Iterable[Sequence[str]], label: str) -> tuple[int, int]:
    """Add the plans (from the initial state) that the graph does not hold yet; the i-th is named
    ``f"{label}plan {i}"`` in errors. Returns (plans added, new edges)."""
    seen = set(graph.plans)
    merged = new_edges = 0
    for i, plan in enumerate(plans, start=1):
        key = tuple(normalise_action(a) for a in plan)
        if key in seen:
            continue
        seen.add(key)
        if any(a in graph.task.refused for a in key):  # it needs an action that cannot be done
            continue
        new_edges += graph.add_plan(key, label=f"{label}plan {i}")
        merged += 1
    return merged, new_edges


@dataclasses.dataclass(frozen=True, slots=True)
class GraphResult:
    """The state graph and the top-k call that produced it."""

    graph: StateGraph
    topk: TopKResult


def start_state_graph(
    task: Task, k: int = 30, timeout: float = 60.0, wait: float = 10.0, satisficing: float = 30.0
) -> tuple[GraphResult, TopKJob | None]:
    """The anytime symbolic layer: a state graph to start the search with as soon as there is
    one, and K* still at work in the background where it has not finished yet.

    K* (``k`` plans, ``timeout`` seconds in all) gets ``wait`` seconds; where it ends within them
    the graph holds its plans and nothing runs on (the paper's configuration wherever K* is
    quick). Otherwise a satisficing greedy search (up to ``satisficing`` seconds) supplies one
    plan to start with and the returned job is K*, still running at a lower CPU priority: merge its
    plans with :meth:`StateGraph.add_plan` when :meth:`TopKJob.poll` gives them, and cancel it when
    the search ends. Raises as :func:`plan_state_graph` when no plan comes at all.
    """
    from kinotamp.symbolic.topk import plan_satisficing, start_topk

    job = start_topk(task.domain_file, task.problem_file, k=k, timeout=timeout)
    try:
        result = job.poll(wait=min(wait, timeout))
        if result is None and satisficing > 0:
            greedy = plan_satisficing(task.domain_file, task.problem_file, satisficing)
            if greedy.plans:
                detail = f"K* still running after {wait:g} s; {greedy.detail}"
                greedy = dataclasses.replace(greedy, detail=detail)
                job.lower_priority()  # from now on K* takes what CPU the search leaves
                return GraphResult(build_state_graph(task, greedy.plans), greedy), job
        if result is None:
            result = job.poll(wait=math.inf)
        assert result is not None
        result = _greedy_if_timed_out(task, result, satisficing).raise_for_status()
        return GraphResult(build_state_graph(task, result.plans), result), None
    except BaseException:
        job.cancel()
        raise


def merge_plans(graph: StateGraph, plans: Iterable[Sequence[str]], reason: str, seconds: float = 0.0) -> int:
    """Merge further plans from the initial state (K* finishing in the background); returns the
    number of new edges and records the growth in :attr:`StateGraph.extensions`."""
    states = len(graph.states)
    merged, new_edges = _add_new_plans(graph, plans, f"{reason}: ")
    new_states = len(graph.states) - states
    if merged:
        graph.extensions.append(
            GraphExtension(graph.init, (), f"{reason} ({merged} new plans)", new_edges, new_states, seconds)
        )
    return new_edges


def plan_state_graph(
    task: Task, k: int = 30, timeout: float = 60.0, satisficing: float = 30.0
) -> GraphResult:
    """Run K* on the task's files and merge its plans into a :class:`StateGraph`.

    When K* runs out of time without a plan (optimal top-k planning grows exponentially with the
    problem: Blocksworld n=14 already takes more than a minute), a satisficing greedy search
    (:func:`~kinotamp.symbolic.topk.plan_satisficing`, up to ``satisficing`` seconds; 0: none)
    supplies one plan instead. Raises :class:`UnsolvableError`, :class:`PlannerTimeoutError` or
    :class:`PlannerCrashError` when no plan came back; a timeout after some plans were found keeps
    those plans.
    """
    result = plan_topk(task.domain_file, task.problem_file, k=k, timeout=timeout)
    result = _greedy_if_timed_out(task, result, satisficing).raise_for_status()
    return GraphResult(build_state_graph(task, result.plans), result)


def _greedy_if_timed_out(task: Task, result: TopKResult, satisficing: float) -> TopKResult:
    """K*'s result, or, where K* ran out of time without a plan, the satisficing search's one
    plan (up to ``satisficing`` seconds; 0: none) when it finds one."""
    from kinotamp.symbolic.topk import TopKStatus, plan_satisficing

    if result.plans or result.status is not TopKStatus.TIMEOUT or satisficing <= 0:
        return result
    greedy = plan_satisficing(task.domain_file, task.problem_file, satisficing)
    if not greedy.plans:
        return result
    return dataclasses.replace(
        greedy,
        seconds=result.seconds + greedy.seconds,
        detail=f"K* found no plan within {result.detail}; {greedy.detail}",
    )
