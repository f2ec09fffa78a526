"""The symbolic layer: PDDL parsing and grounding, top-k planning, the discrete state graph."""

from kinotamp.symbolic.graph import GraphEdge, GraphResult, StateGraph, build_state_graph, plan_state_graph
from kinotamp.symbolic.pddl import GroundAction, Task, load_task, parse_domain, parse_problem
from kinotamp.symbolic.topk import DEFAULT_K, TopKResult, TopKStatus, plan_topk

__all__ = [
    "DEFAULT_K",
    "GraphEdge",
    "GraphResult",
    "GroundAction",
    "StateGraph",
    "Task",
    "TopKResult",
    "TopKStatus",
    "build_state_graph",
    "load_task",
    "parse_domain",
    "parse_problem",
    "plan_state_graph",
    "plan_topk",
]
