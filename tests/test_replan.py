"""Replanning from failure and the anytime symbolic layer: plans from reached states with what
geometry refused forbidden, K* finishing in the background, and the search using both."""

from __future__ import annotations

import contextlib
import json
import os
import time

import pytest

from kinotamp.config import PlannerConfig
from kinotamp.domains import DOMAINS
from kinotamp.domains.blocksworld import scene as bs
from kinotamp.search.planner import Planner, SolveStatus
from kinotamp.symbolic.graph import build_state_graph, merge_plans
from kinotamp.symbolic.pddl import ground, load_task, parse_domain, parse_problem
from kinotamp.symbolic.replan import ReplanQuery, capacity_after, grounded_pddl, place_predicates, replan
from kinotamp.symbolic.topk import TopKStatus, start_topk
from kinotamp.world.scene import Box, Scene

SIX = """(define (problem six) (:domain blocksworld-original) (:objects a b c d e f)
  (:init (arm-empty) (on-table a) (on b a) (on c b) (clear c) (on-table d) (on e d) (on f e) (clear f))
  (:goal (and (on a d) (on d f) (on-table f) (on b e) (on-table e) (on-table c))))"""


@pytest.fixture
def six():
    dom = parse_domain(text=DOMAINS["blocksworld"].domain_text())
    return ground(dom, parse_problem(dom, text=SIX))


def _run(task, plan, start=None):
    state = task.init if start is None else start
    for i, a in enumerate(plan):
        act = task.action(a)
        assert act.applicable(state), f"step {i} '{a}' does not apply"
        state = act.apply(state)
    return state


def test_a_replanned_plan_reaches_the_goal_from_a_reached_state(six):
    mid = _run(six, ["unstack c b", "putdown c", "unstack f e"])
    res = replan(six, ReplanQuery(mid), 20)
    assert res.status is TopKStatus.SOLVED
    assert six.is_goal(_run(six, res.plans[0], mid))


def test_forbidden_first_and_forbidden_actions_are_avoided(six):
    first = replan(six, ReplanQuery(six.init), 20).plans[0]
    res = replan(six, ReplanQuery(six.init, not_first=frozenset({first[0]})), 20)
    assert res.plans[0][0] != first[0]
    assert six.is_goal(_run(six, res.plans[0]))
    # a and b need not touch the table (they may wait on c, say): forbidden, they never appear
    res = replan(six, ReplanQuery(six.init, never=frozenset({"putdown a", "putdown b"})), 20)
    assert res.status is TopKStatus.SOLVED
    assert not {"putdown a", "putdown b"} & set(res.plans[0])
    assert six.is_goal(_run(six, res.plans[0]))


def test_a_goal_that_needs_a_forbidden_action_is_proved_to_have_no_plan(six):
    # c must end on the table: with every way of putting it there forbidden there is no plan
    res = replan(six, ReplanQuery(six.init, never=frozenset({"putdown c"})), 20)
    assert res.status is TopKStatus.UNSOLVABLE and not res.plans


def test_a_blocked_put_down_waits_until_something_left_the_table(six):
    assert place_predicates(six, "putdown c") == {"on-table"}
    assert place_predicates(six, "stack c e") == {"on"}
    mid = _run(six, ["unstack c b"])  # holding c; a and d on the table
    res = replan(six, ReplanQuery(mid, blocked=frozenset({"putdown c"})), 20)
    plan = res.plans[0]
    assert six.is_goal(_run(six, plan, mid))
    assert "putdown c" in plan  # the goal needs it ...
    before = plan[: plan.index("putdown c")]
    # ... only after a or d (on the table at the start) was picked up; not after a block the
    # plan itself put down and picked up again
    assert {"pickup a", "pickup d"} & set(before), plan


def test_the_grounded_encoding_is_propositional_pddl(six):
    g = grounded_pddl(six, ReplanQuery(six.init, never=frozenset({"putdown a"})))
    assert "putdown a" not in g.actions and len(g.actions) == len(six.actions) - 1
    assert ":parameters ()" in g.domain and "?" not in g.domain


def test_graph_extensions_record_where_and_why(six):
    g = build_state_graph(six, [replan(six, ReplanQuery(six.init), 20).plans[0]])
    mid = g.id_of(_run(six, g.plans[0][:2]))
    other = replan(
        six, ReplanQuery(g.states[mid], not_first=frozenset(e.action for e in g.out_edges(mid))), 20
    )
    edges_before = len(g.edges)
    ext = g.extend(mid, other.plans[0], "a test")
    assert ext.new_edges == len(g.edges) - edges_before > 0
    assert len(g.out_edges(mid)) == 2 and g.distance[mid] is not None
    assert json.loads(g.to_json())["extensions"][0]["source"] == mid
    assert len(g.plans) == 1  # an extension is not a plan from the initial state


def _group_alive(pgid: int, settle: float = 0.0) -> bool:
    """Whether any process of the group is left (``settle``: seconds to let killed ones be reaped)."""
    end = time.monotonic() + settle
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        if time.monotonic() >= end:
            return True
        time.sleep(0.05)


def test_kstar_in_the_background_gives_its_plans_or_is_cancelled(tmp_path):
    dom, prob = DOMAINS["blocksworld"].write(5, 3, tmp_path)
    job = start_topk(dom, prob, k=5, timeout=30)
    deadline = time.monotonic() + 30
    result = None
    while result is None and time.monotonic() < deadline:
        result = job.poll(wait=0.2)
    assert result is not None and result.status is TopKStatus.SOLVED and len(result.plans) == 5
    task = load_task(dom, prob)
    g = build_state_graph(task, result.plans[:1])
    assert merge_plans(g, result.plans, "K* finished") >= 0 and len(g.plans) == 5
    assert g.extensions[-1].reason.startswith("K* finished")
    # a job cancelled while it runs leaves no process behind
    dom16, prob16 = DOMAINS["blocksworld"].write(16, 600, tmp_path / "big")
    job = start_topk(dom16, prob16, k=30, timeout=30)
    assert job.poll(wait=0.5) is None
    pgid = job._proc.pid  # K* runs as its own process group
    assert _group_alive(pgid)
    job.cancel()
    assert job.result is not None and job.result.status is TopKStatus.TIMEOUT
    assert not _group_alive(pgid, settle=2.0)


def _far_block_scene(tmp_path):
    """a, b and d within reach, c far out at the back of the table where no IK reaches it."""
    cube = (bs.CUBE,) * 3
    z = bs.TABLE_TOP + bs.CUBE / 2

    def box(name, x, y, rgba):
        return Box(name, cube, (x, y, z), (1, 0, 0, 0), rgba, mass=0.2, friction=1.0)

    objs = (
        box("a", 0.48, 0.32, (0.85, 0.1, 0.1, 1)),
        box("b", 0.48, 0.52, (0.1, 0.7, 0.2, 1)),
        box("c", 1.00, -0.25, (0.1, 0.25, 0.9, 1)),
        box("d", 0.60, 0.18, (0.95, 0.85, 0.1, 1)),
    )
    scene = Scene(robot="pr2", table=bs.TABLE, objects=objs, cameras=bs.CAMERAS, domain="blocksworld")
    problem = tmp_path / "p.pddl"
    problem.write_text(
        "(define (problem far) (:domain blocksworld-original) (:objects a b c d)\n"
        "  (:init (arm-empty) (on-table a) (clear a) (on-table b) (clear b) (on-table c) (clear c)\n"
        "         (on-table d) (clear d))\n"
        "  (:goal (and (on a b) (on b d))))\n"
    )
    domain = tmp_path / "d.pddl"
    domain.write_text(DOMAINS["blocksworld"].domain_text())
    return load_task(domain, problem), scene


@pytest.mark.slow
@pytest.mark.parametrize("replans", [1, 0])
def test_the_search_replans_past_an_action_that_geometry_refuses(tmp_path, replans):
    task, scene = _far_block_scene(tmp_path)
    # the only plan the graph knows goes by c, which the arm cannot reach
    plan = ["pickup a", "stack a c", "pickup b", "stack b d", "unstack a c", "stack a b"]
    graph = build_state_graph(task, [plan])
    assert [e.action for e in graph.out_edges(graph.id_of(task.action("pickup a").apply(task.init)))] == [
        "stack a c"
    ]
    cfg = PlannerConfig(workers=1, timeout=120, retries=1, max_backtracks=1, replans=replans)
    sol = Planner(task, scene, cfg, graph=graph).run()
    if replans == 0:
        assert sol.status is SolveStatus.EXHAUSTED
        assert sol.stats.replans == 0
        return
    assert sol.status is SolveStatus.SOLVED, sol.stats.to_dict()
    assert "stack a c" not in sol.actions
    assert sol.stats.replans >= 1 and sol.stats.graph_extensions
    node = sol.tree[sol.stats.graph_extensions[0]["node"]]
    assert node.replans and "stack a c" in node.replans[0]["forbidden_first"]
    asked = node.replans[0]["asked"]  # every question put there, the last one answered
    assert asked and asked[-1]["status"] == "solved" and all(a["seconds"] >= 0 for a in asked)
    assert sum(len(r.get("asked", [])) for n in sol.tree.nodes for r in n.replans) == sol.stats.replans
    assert any("graph extended here" in note for note in node.notes)
    assert json.loads(sol.tree.to_json())["nodes"][node.id]["replans"]


@pytest.mark.slow
def test_the_search_starts_on_a_satisficing_plan_and_merges_kstar_when_it_finishes(tmp_path):
    dom, prob = DOMAINS["blocksworld"].write(4, 2, tmp_path)
    scene = bs.build_scene(DOMAINS["blocksworld"].generate(4, 2))
    # a wait too short for K*: the search starts on the greedy plan, K* joins in the background
    cfg = PlannerConfig(workers=1, timeout=120, topk_wait=0.05, seed=2)
    planner = Planner(load_task(dom, prob), scene, cfg)
    assert len(planner.graph.plans) == 1
    job = planner._topk_job
    sol = planner.run()
    assert sol.status is SolveStatus.SOLVED
    joined = [x for x in sol.stats.graph_extensions if x["reason"].startswith("K* finished")]
    if joined:  # K* finished before the search did: its plans are in the graph
        assert len(sol.graph.plans) > 1
    assert job is not None and job.result is not None and not _group_alive(job._proc.pid, settle=2.0)


def test_an_action_blocked_by_an_object_waits_until_that_object_or_one_on_it_moved(six):
    # 'unstack f e' refused because the arm ran into c (top of the other tower): c must move first
    res = replan(six, ReplanQuery(six.init, blocked_by=(("unstack f e", frozenset({"c"})),)), 20)
    plan = res.plans[0]
    assert six.is_goal(_run(six, plan))
    moves_c = [i for i, a in enumerate(plan) if a.split()[0] in ("unstack", "pickup") and a.split()[1] == "c"]
    assert moves_c and moves_c[0] < plan.index("unstack f e"), plan
    # without the block the cheapest plan may start with f; with it, it never does
    assert plan[0] != "unstack f e"


def test_the_report_lists_the_graph_extensions_escaped():
    from kinotamp.viz.html import _extensions_section

    stats = {
        "replans": 3,
        "graph_extensions": [
            {
                "node": 7,
                "source": 4,
                "reason": "its actions failed <in every retry>",
                "plan": ["stack a b", "pickup c"],
                "new_states": 2,
                "new_edges": 3,
                "seconds": 0.4,
            }
        ],
    }
    html = _extensions_section(stats, {})
    assert "asked 3 times" in html and "<td>h7</td><td>s4</td>" in html
    assert "&lt;in every retry&gt;" in html and "<in every" not in html
    assert _extensions_section({"replans": 0}, {}) == ""


def test_kstar_waited_for_runs_at_normal_priority_and_yields_once_in_the_background(tmp_path):
    dom, prob = DOMAINS["blocksworld"].write(20, 600, tmp_path)
    job = start_topk(dom, prob, k=30, timeout=20)
    try:
        assert job.poll(wait=0.3) is None
        pgid = job._proc.pid
        assert os.getpriority(os.PRIO_PROCESS, pgid) == os.getpriority(os.PRIO_PROCESS, 0)
        job.lower_priority()
        assert os.getpriority(os.PRIO_PROCESS, pgid) == max(10, os.getpriority(os.PRIO_PROCESS, 0))
    finally:
        job.cancel()


BACK = """(define (problem back) (:domain blocksworld-original) (:objects a b c d e f)
  (:init (arm-empty) (on-table a) (on b a) (on c b) (clear c) (on-table d) (on e d) (on f e) (clear f))
  (:goal (and (on c b) (on-table f) (on e f))))"""


def test_a_blocker_put_back_where_it_stood_blocks_the_action_again():
    # 'unstack f e' refused with c in the arm's way, and the goal wants c back on b: the plan may
    # not take c off b and put it straight back to free the action
    dom = parse_domain(text=DOMAINS["blocksworld"].domain_text())
    task = ground(dom, parse_problem(dom, text=BACK))
    query = ReplanQuery(task.init, blocked_by=(("unstack f e", frozenset({"c"})),))
    g = grounded_pddl(task, query)
    stack_cb = g.actions.index("stack c b")
    unstack_cb = g.actions.index("unstack c b")
    text = g.domain
    assert "(kt-blocked0))" in text.split(f"(:action a{stack_cb}\n")[1].split("(:action")[0]
    assert "(not (kt-blocked0))" in text.split(f"(:action a{unstack_cb}\n")[1].split("(:action")[0]
    plan = replan(task, query, 20).plans[0]
    state = task.init
    for a in plan:
        if a == "unstack f e":
            assert "(on c b)" not in state, plan
        state = task.action(a).apply(state)
    assert task.is_goal(state) and "unstack f e" in plan


def _on_table(state) -> int:
    return sum(1 for x in state if x.startswith("(on-table "))


def test_a_capped_support_never_holds_more_than_its_capacity(six):
    # the goal has three blocks on the table; with room for three, no plan step may put a fourth
    # there (blocks wait on other blocks instead), and with room for two there is no plan at all
    res = replan(six, ReplanQuery(six.init, capacity=(("(on-table ?)", 3),)), 20)
    assert res.status is TopKStatus.SOLVED
    state = six.init
    for a in res.plans[0]:
        state = six.action(a).apply(state)
        assert _on_table(state) <= 3, res.plans[0]
    assert six.is_goal(state)
    assert (
        replan(six, ReplanQuery(six.init, capacity=(("(on-table ?)", 2),)), 20).status
        is TopKStatus.UNSOLVABLE
    )


def test_a_state_past_a_cap_learned_elsewhere_may_only_lower_the_count(six):
    mid = _run(six, ["unstack c b", "putdown c", "unstack f e", "putdown f", "unstack b a", "putdown b"])
    assert _on_table(mid) == 5
    res = replan(six, ReplanQuery(mid, capacity=(("(on-table ?)", 3),)), 20)
    counts, state = [], mid
    for a in res.plans[0]:
        state = six.action(a).apply(state)
        counts.append(_on_table(state))
    assert six.is_goal(state)
    assert all(b <= max(a, 3) for a, b in zip([5, *counts], counts)), (res.plans[0], counts)


def test_a_full_table_caps_the_table_and_never_below_the_goal(six):
    blocks = frozenset("abcdef")
    mid = _run(six, ["unstack c b", "putdown c", "unstack f e", "putdown f", "unstack b a"])
    # four blocks on the table when putting b down found no room: the table holds four
    assert capacity_after(six, mid, "putdown b", blocks) == [("(on-table ?)", 4)]
    # at the start two stand there, but the goal puts three there: three
    assert capacity_after(six, six.init, "putdown c", blocks) == [("(on-table ?)", 3)]
    # a block's top is no fixed support: a stack that found no pose teaches no capacity
    assert capacity_after(six, mid, "stack b d", blocks) == []


@contextlib.contextmanager
def _looping_planner(tmp_path, **config):
    """A planner (not run) on the far-block scene whose graph holds a loop: pickup a, putdown a
    brings the branch back to the start; with its root node made."""
    task, scene = _far_block_scene(tmp_path)
    graph = build_state_graph(
        task, [["pickup a", "putdown a", "pickup b", "stack b d", "pickup a", "stack a b"]]
    )
    planner = Planner(task, scene, PlannerConfig(workers=1, **config), graph=graph)
    try:
        root = planner._make_node(graph.init, planner.world.snapshot(), None, None, {})
        yield planner, root, graph.id_of(task.action("pickup a").apply(task.init))
    finally:
        planner.expander.close(abandon=True)
        if planner._topk_job is not None:
            planner._topk_job.cancel()


def _offered(planner, node) -> list[str]:
    """The actions the planner would refine at ``node``."""
    return [e.action for batch in planner._candidates(node) for e in batch]


@pytest.mark.parametrize("revisits", [0, 1])
def test_a_branch_does_not_go_back_into_a_state_it_has_been_in(tmp_path, revisits):
    with _looping_planner(tmp_path, max_revisits=revisits) as (planner, root, held_a):
        held = planner._make_node(held_a, root.snapshot, root, "pickup a", {})
        offered = _offered(planner, held)
        back = planner._loops_back(held)
    if revisits == 0:  # neither refined nor asked of the replanner as a first step
        assert offered == [] and back == {"putdown a"}
    else:
        assert offered == ["putdown a"] and back == frozenset()


@pytest.mark.parametrize("cap", [3, 0])
def test_a_discrete_state_holds_a_bounded_number_of_nodes(tmp_path, cap):
    with _looping_planner(tmp_path, max_state_nodes=cap) as (planner, root, held_a):
        offered = []
        for _ in range(4):  # retries at the root put a node into 'holding a' each time it is offered
            offered.append("pickup a" in _offered(planner, root))
            planner._make_node(held_a, root.snapshot, root, "pickup a", {})
    assert offered == ([True, True, True, False] if cap == 3 else [True] * 4)
