from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from kinotamp.domains import DOMAINS
from kinotamp.errors import PlannerCrashError, PlannerTimeoutError, UnsolvableError
from kinotamp.symbolic import topk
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


@pytest.fixture
def started(monkeypatch):
    """The ids of the planner processes started (each the leader of its own process group)."""
    pids: list[int] = []
    real = subprocess.Popen

    class Recording(real):  # the real Popen; it only remembers the pid
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            pids.append(self.pid)

    monkeypatch.setattr(topk.subprocess, "Popen", Recording)
    return pids


def _alive_in_group(pgid: int) -> list[str]:
    """Processes of the group ``pgid`` that are still running (zombies are dead, just not reaped)."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "
        state, group = fields[0], int(fields[2])
        if group == pgid and state not in ("Z", "X"):
            alive.append(f"{entry.name} {stat[stat.index('(') : stat.rindex(')') + 1]} {state}")
    return alive


def _assert_group_gone(pgid: int) -> None:
    end = time.monotonic() + 3
    while _alive_in_group(pgid) and time.monotonic() < end:
        time.sleep(0.05)
    assert _alive_in_group(pgid) == []


@pytest.mark.slow
def test_timeout_keeps_to_the_budget_and_leaves_no_planner_process(tmp_path, started):
    dom, prob = DOMAINS["blocksworld"].write(16, 1, tmp_path)
    t0 = time.monotonic()
    res = plan_topk(dom, prob, k=100000, timeout=1.2)
    wall = time.monotonic() - t0
    assert res.status is TopKStatus.TIMEOUT
    # the budget is kept: K* left alone would stop at its own whole-second limit (2 s) at the
    # earliest; the margins are for the kill and the tempdir's removal on a loaded machine
    assert res.seconds <= 1.2 + 0.5 and wall <= 1.2 + 0.7, (res.seconds, wall)
    assert len(started) == 1
    _assert_group_gone(started[0])
    if not res.plans:
        with pytest.raises(PlannerTimeoutError, match="within 1.2 s"):
            res.raise_for_status()


@pytest.mark.slow
def test_a_planner_that_overruns_its_own_limit_is_killed_at_the_budget(tmp_path, started, monkeypatch):
    # The real K*, told a limit far beyond the budget: only the wall-clock budget stops it.
    monkeypatch.setattr(TopKQuery, "planner_seconds", property(lambda self: 600))
    dom, prob = DOMAINS["blocksworld"].write(16, 1, tmp_path)
    t0 = time.monotonic()
    res = plan_topk(dom, prob, k=100000, timeout=2)
    wall = time.monotonic() - t0
    assert res.status is TopKStatus.TIMEOUT and "killed" in res.detail
    # left alone it would run for 600 s: the budget killed it (margins for a loaded machine)
    assert 1.5 < res.seconds <= 2 + 0.5 and wall <= 2 + 1.5, (res.seconds, wall)
    _assert_group_gone(started[0])


class _Term(Exception):
    """What a program's SIGTERM handler raises."""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["keyboard-interrupt", "sigterm", "other-error"])
def test_an_interrupted_call_ends_the_whole_planner_group(tmp_path, started, how):
    dom, prob = DOMAINS["blocksworld"].write(16, 1, tmp_path)
    raised = {"keyboard-interrupt": KeyboardInterrupt, "sigterm": _Term, "other-error": RuntimeError}[how]
    sig = signal.SIGTERM if how == "sigterm" else signal.SIGALRM

    def handler(signum, frame):
        raise raised(f"signal {signum}")

    old = signal.signal(sig, handler)
    try:
        if how == "sigterm":
            timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGTERM))
            timer.start()
        else:
            signal.setitimer(signal.ITIMER_REAL, 1.0)
        with pytest.raises(raised):
            plan_topk(dom, prob, k=100000, timeout=60)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(sig, old)
    assert len(started) == 1
    _assert_group_gone(started[0])


def _fake_planner(monkeypatch, script: str) -> None:
    """The planner's command replaced by a Python one-liner given the plans file's path; the
    result is what a real K* run would show as exit code, output and plans file."""

    def argv(self, plans_json: Path) -> list[str]:
        return [sys.executable, "-c", script, str(plans_json)]

    monkeypatch.setattr(TopKQuery, "argv", argv)


def test_exit_0_without_plans_is_a_planner_failure_not_a_proof(monkeypatch, bw):
    _fake_planner(monkeypatch, "print('Found plans: 0'); print('search exit code: 0')")
    res = plan_topk(*bw, k=3, timeout=10)
    assert res.status is TopKStatus.CRASHED and res.plans == ()
    with pytest.raises(PlannerCrashError, match=r"exit code 0, but its plans file is missing"):
        res.raise_for_status()
    _fake_planner(monkeypatch, "import sys; open(sys.argv[1], 'w').write('{\"plans\": []}')")
    with pytest.raises(PlannerCrashError, match=r"exit code 0, but it wrote no plans and did not report"):
        plan_topk(*bw, k=3, timeout=10).raise_for_status()


GOOD_PLANS = {
    "plans": [{"cost": 2, "actions": ["pickup a", "stack a b"]}, {"cost": 4, "actions": ["(pickup b)"] * 4}]
}


@pytest.mark.parametrize("cut", [1, 10, 30, -2])
def test_a_truncated_plans_file_is_a_planner_failure(monkeypatch, bw, cut):
    text = json.dumps(GOOD_PLANS)[:cut]
    _fake_planner(monkeypatch, f"import sys; open(sys.argv[1], 'w').write({text!r})")
    res = plan_topk(*bw, k=3, timeout=10)
    assert res.status is TopKStatus.CRASHED and res.plans == ()
    pattern = r"exit code 0, but its plans file is not valid JSON .*truncated\?"
    with pytest.raises(PlannerCrashError, match=pattern):
        res.raise_for_status()


@pytest.mark.parametrize(
    "doc, why",
    [
        ([], "has no list of 'plans'"),
        ({"plans": {"a": 1}}, "has no list of 'plans'"),
        ({"plans": [{"cost": 1}]}, "has a plan 0 without a list of action names"),
        ({"plans": [{"actions": ["a"]}, {"actions": [3]}]}, "has a plan 1 without a list of action names"),
        ({"plans": [{"actions": ["a"], "cost": "cheap"}]}, "has a plan 0 whose cost is 'cheap'"),
    ],
)
def test_a_plans_file_of_the_wrong_shape_is_a_planner_failure(monkeypatch, bw, tmp_path, doc, why):
    f = tmp_path / "plans.json"
    f.write_text(json.dumps(doc))
    assert topk._read_plans(f) == ((), (), why)
    _fake_planner(monkeypatch, f"import sys; open(sys.argv[1], 'w').write({json.dumps(doc)!r})")
    with pytest.raises(PlannerCrashError, match="its plans file " + re.escape(why)):
        plan_topk(*bw, k=3, timeout=10).raise_for_status()


def test_a_good_plans_file_is_read_cheapest_first(tmp_path):
    f = tmp_path / "plans.json"
    f.write_text(json.dumps(GOOD_PLANS))
    plans, costs, why = topk._read_plans(f)
    assert why == "" and plans[0] == ("pickup a", "stack a b") and costs == (2.0, 4.0)


def test_exit_12_without_the_planners_proof_is_not_unsolvable(monkeypatch, bw):
    _fake_planner(monkeypatch, "import sys; open(sys.argv[1], 'w').write('{\"plans\": []}'); sys.exit(12)")
    res = plan_topk(*bw, k=3, timeout=10)
    assert res.status is TopKStatus.CRASHED and "without a proof" in res.detail
    proof = "Completely explored state space -- no solution!"
    _fake_planner(monkeypatch, f"import sys; print({proof!r}); sys.exit(12)")
    assert plan_topk(*bw, k=3, timeout=10).status is TopKStatus.UNSOLVABLE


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
    assert q.planner_seconds == 2  # whole seconds, below the 2.5 s budget
    assert argv[argv.index("--overall-time-limit") + 1] == "3s"
    assert any("k=7" in a and "max_time=2" in a for a in argv)
    assert TopKQuery(*bw, timeout=0.5).planner_seconds == 1
    assert TopKQuery(*bw, timeout=60).planner_seconds == 54
    with pytest.raises(ValueError, match="k must be at least 1"):
        TopKQuery(*bw, k=0)
    with pytest.raises(ValueError, match="timeout must be positive"):
        TopKQuery(*bw, timeout=0)


@pytest.mark.slow
def test_a_satisficing_plan_when_optimal_top_k_runs_out_of_time(tmp_path):
    """Blocksworld n=20: K* finds no plan in a few seconds, the greedy search does; the graph holds
    that one plan and it is a valid plan of the grounded task."""
    import subprocess
    import sys

    from kinotamp.symbolic.graph import plan_state_graph
    from kinotamp.symbolic.pddl import load_task

    out = tmp_path / "bw20"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "kinotamp.cli",
            "generate",
            "blocksworld",
            "--n",
            "20",
            "--seed",
            "600",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    task = load_task(out / "domain.pddl", out / "problem.pddl")
    res = plan_state_graph(task, k=30, timeout=3.0, satisficing=20.0)
    assert "greedy search" in res.topk.detail and len(res.graph.plans) == 1
    state = task.init
    for name in res.graph.plans[0]:
        action = task.action(name)
        assert action.applicable(state), name
        state = action.apply(state)
    assert task.is_goal(state)
    assert res.graph.distance[res.graph.init] == len(res.graph.plans[0])
    with pytest.raises(PlannerTimeoutError):  # without the fallback, the same call finds nothing
        plan_state_graph(task, k=30, timeout=3.0, satisficing=0)


def test_a_translator_traceback_is_reported_as_its_exception_not_as_the_whole_trace():
    from kinotamp.symbolic.topk import _last_lines

    trace = (
        'b\'Traceback (most recent call last):\\n  File "t.py", line 1\\n    tag = alist[0]'
        "\\nIndexError: list index out of range\\n'"
    )
    assert _last_lines(trace) == ["the translator raised IndexError: list index out of range"]
    assert _last_lines("one\ntwo\n\nthree\nfour") == ["two", "three", "four"]
