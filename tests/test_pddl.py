from __future__ import annotations

import pytest

from kinotamp.domains import DOMAINS
from kinotamp.errors import PDDLError
from kinotamp.symbolic.pddl import ground, load_task, parse_domain, parse_problem

TYPED = """
(define (domain typed)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types block - movable  movable table - object)
  (:constants t0 - table)
  (:predicates (on ?x - movable ?y - object) (free ?x - object) (painted ?x - block))
  (:action move
    :parameters (?b - block ?from - object ?to - object)
    :precondition (and (on ?b ?from) (free ?to) (not (= ?from ?to)) (not (painted ?b)))
    :effect (and (on ?b ?to) (free ?from) (not (on ?b ?from)) (not (free ?to)))))
"""

PROBLEM = """
(define (problem p) (:domain typed)
  (:objects a b - block)
  (:init (on a t0) (on b t0) (free a) (free b) (free t0))
  (:goal (and (on a b) (not (on b a)))))
"""


def test_typing_constants_equality_and_negation_ground_correctly():
    dom = parse_domain(text=TYPED)
    assert dom.is_subtype("block", "object") and not dom.is_subtype("table", "movable")
    task = ground(dom, parse_problem(dom, text=PROBLEM))
    assert task.objects == {"t0": "table", "a": "block", "b": "block"}
    names = {a.name for a in task.actions}
    assert "move a t0 b" in names
    assert not any(a.name.split()[2] == a.name.split()[3] for a in task.actions)  # (= ?from ?to) pruned
    assert not any(a.name.startswith("move t0") for a in task.actions)  # t0 is no block
    move = task.action("move a t0 b")
    assert move.pre_neg == frozenset()  # (painted ?b) is static: decided while grounding
    s1 = move.apply(task.init)
    assert "(on a b)" in s1 and "(on a t0)" not in s1 and "(free t0)" in s1 and "(free b)" not in s1
    assert task.is_goal(s1) and not task.is_goal(task.init)
    prob2 = PROBLEM.replace("(free t0))", "(free t0) (painted a))")
    task2 = ground(dom, parse_problem(dom, text=prob2))
    assert not any(a.name.startswith("move a ") for a in task2.actions)
    assert any(a.name.startswith("move b ") for a in task2.actions)


def test_static_facts_stay_in_states():
    dom = parse_domain(
        text="""(define (domain s) (:predicates (link ?a ?b) (at ?a))
        (:action go :parameters (?a ?b) :precondition (and (at ?a) (link ?a ?b))
         :effect (and (at ?b) (not (at ?a)))))"""
    )
    task = ground(
        dom,
        parse_problem(
            dom,
            text="""(define (problem q) (:domain s) (:objects x y z)
        (:init (at x) (link x y) (link y z)) (:goal (at z)))""",
        ),
    )
    assert task.static == {"(link x y)", "(link y z)"}
    assert {a.name for a in task.actions} == {"go x y", "go y z"}  # only linked pairs are grounded
    s = task.action("go y z").apply(task.action("go x y").apply(task.init))
    assert s == {"(at z)", "(link x y)", "(link y z)"}


def test_delete_then_add():
    dom = parse_domain(
        text="""(define (domain d) (:predicates (p))
        (:action flip :parameters () :precondition (p) :effect (and (not (p)) (p))))"""
    )
    task = ground(dom, parse_problem(dom, text="(define (problem q) (:domain d) (:init (p)) (:goal (p)))"))
    assert task.action("flip").apply(task.init) == {"(p)"}


@pytest.mark.parametrize("name", sorted(DOMAINS))
def test_shipped_domains_parse(name, tmp_path):
    dom, prob = DOMAINS[name].write(4, 0, tmp_path)
    task = load_task(dom, prob)
    assert task.actions and task.goal_pos and not task.is_goal(task.init)


def test_paper_kitchen_domain_and_ours_ground_the_same(paper_dir, tmp_path):
    paper = paper_dir / "domains" / "domain_kitchen.pddl"
    problem = paper_dir / "experiments" / "kitchen" / "problem" / "kitchen4_1.pddl"
    ours = tmp_path / "domain.pddl"
    ours.write_text(DOMAINS["kitchen"].domain_text())
    a, b = load_task(paper, problem), load_task(ours, problem)
    assert a.init == b.init and a.goal_pos == b.goal_pos
    assert {x.name: (x.pre_pos, x.pre_neg, x.add, x.delete) for x in a.actions} == {
        x.name: (x.pre_pos, x.pre_neg, x.add, x.delete) for x in b.actions
    }


def test_paper_blocksworld_problems_run_on_our_domain(paper_dir, tmp_path):
    ours = tmp_path / "domain.pddl"
    ours.write_text(DOMAINS["blocksworld"].domain_text())
    probs = sorted((paper_dir / "experiments" / "blocksworld_pr" / "problem").glob("*.pddl"))
    assert len(probs) >= 20
    for p in probs:
        a = load_task(paper_dir / "domains" / "domain_blocksworld_pr.pddl", p)
        b = load_task(ours, p)
        assert {x.name for x in a.actions} == {x.name for x in b.actions}


def test_unsupported_requirement_is_refused_by_name():
    with pytest.raises(
        PDDLError, match=r"<domain>:1:35: requirement ':conditional-effects' is not supported"
    ):
        parse_domain(text="(define (domain d) (:requirements :conditional-effects) (:predicates (p)))")
