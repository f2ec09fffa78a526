from __future__ import annotations

import json

import pytest

from kinotamp.domains import DOMAINS
from kinotamp.errors import PlanError
from kinotamp.symbolic.graph import build_state_graph, plan_state_graph
from kinotamp.symbolic.pddl import ground, load_task, parse_domain, parse_problem

TINY = """(define (problem tiny) (:domain blocksworld-original) (:objects a b c)
  (:init (arm-empty) (on-table a) (on b a) (clear b) (on-table c) (clear c))
  (:goal (and (on b c))))"""


@pytest.fixture
def tiny():
    dom = parse_domain(text=DOMAINS["blocksworld"].domain_text())
    return ground(dom, parse_problem(dom, text=TINY))


def S(*atoms):
    return frozenset(atoms)


def test_hand_built_graph_for_three_blocks(tiny):
    plans = [
        ["unstack b a", "stack b c"],
        ["unstack b a", "putdown b", "pickup b", "stack b c"],
        ["unstack b a", "stack b a", "unstack b a", "stack b c"],  # a loop back to the start
    ]
    g = build_state_graph(tiny, plans)
    base = {"(arm-empty)", "(on-table a)", "(on-table c)"}
    s0 = S(*base, "(on b a)", "(clear b)", "(clear c)")
    s1 = S("(on-table a)", "(on-table c)", "(holding b)", "(clear a)", "(clear c)")
    s2 = S(*base, "(on b c)", "(clear b)", "(clear a)")
    s3 = S(*base, "(on-table b)", "(clear a)", "(clear b)", "(clear c)")
    expected_nodes = [s0, s1, s2, s3]
    assert g.states == expected_nodes
    expected_edges = {
        (0, 1, "unstack b a"),
        (1, 2, "stack b c"),
        (1, 3, "putdown b"),
        (3, 1, "pickup b"),
        (1, 0, "stack b a"),
    }
    got = [(e.source, e.target, e.action) for e in g.edges]
    assert len(got) == len(set(got)) == 5  # no duplicate edges
    assert set(got) == expected_edges
    assert g.goal_nodes == [2]
    assert g.distance == [2, 1, 0, 2]
    assert g.init == 0
    assert [len(p) for p in g.plans] == [2, 4, 4]


def test_duplicate_plans_merge_once(tiny):
    g = build_state_graph(tiny, [["unstack b a", "stack b c"], ["(UNSTACK B A)", "stack  b c"]])
    assert len(g.plans) == 1 and len(g.edges) == 2


def test_inapplicable_action_is_an_error(tiny):
    with pytest.raises(
        PlanError, match=r"plan 1 step 3: 'stack b a' is not applicable: \(holding b\) is false"
    ):
        build_state_graph(tiny, [["unstack b a", "putdown b", "stack b a"]])


def test_unknown_action_is_an_error(tiny):
    with pytest.raises(PlanError, match=r"plan 2 step 1: unknown action 'fly b'"):
        build_state_graph(tiny, [["unstack b a", "stack b c"], ["fly b"]])


def test_plan_missing_goal_is_an_error(tiny):
    with pytest.raises(PlanError, match=r"plan 1 ends in a state that misses the goal: \(on b c\)"):
        build_state_graph(tiny, [["unstack b a", "putdown b"]])


def test_json_and_dot(tiny):
    g = build_state_graph(tiny, [["unstack b a", "stack b c"]])
    d = json.loads(g.to_json())
    assert {"plans", "nodes", "edges", "init"} <= d.keys()
    assert d["plans"] == [["unstack b a", "stack b c"]]
    assert d["nodes"][2] == {"id": 2, "atoms": sorted(g.states[2]), "goal": True, "distance": 0}
    assert d["edges"][0] == {"source": 0, "target": 1, "action": "unstack b a"}
    dot = g.to_dot()
    assert dot.startswith("digraph") and 'n0 -> n1 [label="unstack b a"]' in dot
    assert "n2 [" in dot and "doublecircle" in dot


@pytest.mark.parametrize("domain,n", [("blocksworld", 6), ("blocksworld", 10), ("kitchen", 6)])
def test_generated_graphs(domain, n, tmp_path):
    task = load_task(*DOMAINS[domain].write(n, 0, tmp_path))
    res = plan_state_graph(task, k=30, timeout=60)
    g = res.graph
    assert len(g.plans) == 30 == len(set(g.plans))
    assert g.goal_nodes
    assert g.distance[g.init] == min(len(p) for p in g.plans)
    # every node lies on some plan, so every node reaches a goal
    assert all(d is not None for d in g.distance)


def test_negative_fluent_precondition():
    dom = parse_domain(
        text="""(define (domain lamp) (:requirements :strips :negative-preconditions)
        (:predicates (on) (done))
        (:action switch-on :parameters () :precondition (not (on)) :effect (on))
        (:action finish :parameters () :precondition (on) :effect (done)))"""
    )
    task = ground(dom, parse_problem(dom, text="(define (problem p) (:domain lamp) (:init) (:goal (done)))"))
    assert task.action("switch-on").pre_neg == {"(on)"}
    g = build_state_graph(task, [["switch-on", "finish"]])
    assert g.distance[g.init] == 2
    with pytest.raises(PlanError, match=r"'switch-on' is not applicable: \(on\) is true"):
        build_state_graph(task, [["switch-on", "switch-on", "finish"]])
