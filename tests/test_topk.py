from __future__ import annotations

import pytest

from kinotamp.domains import DOMAINS
from kinotamp.errors import PlannerCrashError, PlannerTimeoutError, UnsolvableError
from kinotamp.symbolic.pddl import load_task
from kinotamp.symbolic.topk import TopKQuery, TopKStatus, plan_topk


@pytest.fixture
def bw(tmp_path):
    return DOMAINS["blocksworld"].write(5, 1, tmp_path)


def test_k_distinct_valid_plans_cheapest_first(bw):
    dom, prob = bw
    task = load_task(dom, prob)
    res = plan_topk(dom, prob, k=12, timeout=30)
    assert res.status is TopKStatus.SOLVED
    assert len(res.plans) == 12 and len(set(res.plans)) == 12
    assert list(res.costs) == sorted(res.costs)
    for plan in res.plans:
        s = task.init
        for name in plan:
            a = task.action(name)
            assert a.applicable(s)
            s = a.apply(s)
        assert task.is_goal(s)


def test_unsolvable(tmp_path, bw):
    dom, _ = bw
    prob = tmp_path / "u.pddl"
    prob.write_text(
        "(define (problem u) (:domain blocksworld-original) (:objects a b)"
        " (:init (arm-empty) (on-table a) (on-table b) (clear a) (clear b))"
        " (:goal (and (on a b) (on b a))))"
    )
    res = plan_topk(dom, prob, k=5, timeout=30)
    assert res.status is TopKStatus.UNSOLVABLE and res.plans == ()
    with pytest.raises(UnsolvableError, match="no plan"):
        res.raise_for_status()


def test_timeout(tmp_path):
    dom, prob = DOMAINS["blocksworld"].write(16, 1, tmp_path)
    res = plan_topk(dom, prob, k=100000, timeout=1)
    assert res.status is TopKStatus.TIMEOUT
    assert res.seconds < 15
    if not res.plans:
        with pytest.raises(PlannerTimeoutError, match="within 1 s"):
            res.raise_for_status()


def test_crash_is_its_own_outcome(tmp_path, bw):
    # The planner's own translator rejects this file (our parser would have refused it first).
    _, prob = bw
    broken = tmp_path / "broken.pddl"
    broken.write_text("(define (domain d) (:predicates (p)) (:action a :parameters () :effect (and (q))))")
    res = plan_topk(broken, prob, k=3, timeout=10)
    assert res.status is TopKStatus.CRASHED and "exit code" in res.detail
    with pytest.raises(PlannerCrashError, match="K\\* failed"):
        res.raise_for_status()


def test_query_is_inspectable_and_validated(tmp_path, bw):
    q = TopKQuery(*bw, k=7, timeout=2.5)
    argv = q.argv(tmp_path / "plans.json")
    assert "--overall-time-limit" in argv and "3s" in argv
    assert any("k=7" in a and "max_time=3" in a for a in argv)
    with pytest.raises(ValueError, match="k must be at least 1"):
        TopKQuery(*bw, k=0)
    with pytest.raises(ValueError, match="timeout must be positive"):
        TopKQuery(*bw, timeout=0)
