"""The hybrid state tree planner: solve end to end, determinism, the tree JSON, the guides."""

from __future__ import annotations

import dataclasses
import json

import pytest

from kinotamp.config import PlannerConfig, VLMConfig
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for, get_binding
from kinotamp.errors import ConfigError, GuideError, SceneError
from kinotamp.guide.vlm import VLMGuide
from kinotamp.model.tree import HybridTree
from kinotamp.search.planner import Planner, SolveStatus, solve
from kinotamp.symbolic.pddl import load_task
from kinotamp.world import build_world
from vlm_server import ScriptedVLM


def _instance(tmp_path, domain, n, seed):
    dom, prob = DOMAINS[domain].write(n, seed, tmp_path / f"{domain}{n}_{seed}")
    return dom, prob, build_scene_for(domain, DOMAINS[domain].generate(n, seed))


def _final_state_satisfies_goal(sol) -> bool:
    """Check the goal afresh: a new world restored to the final snapshot, abstracted."""
    world = build_world(sol.scene)
    world.restore(sol.tree[sol.final_node].snapshot)
    binding = get_binding(sol.scene.domain)
    geo = [a for a in sol.task.goal_pos if a.strip("()").split()[0] in binding.GEOMETRIC]
    other = [a for a in sol.task.goal_pos if a not in geo]
    observed = binding.abstract(world)
    return all(a in observed for a in geo) and all(a in sol.tree[sol.final_node].atoms for a in other)


@pytest.mark.parametrize(("domain", "n"), [("blocksworld", 4), ("kitchen", 3)])
@pytest.mark.parametrize("seed", [0, *(pytest.param(s, marks=pytest.mark.slow) for s in range(1, 5))])
def test_default_guide_solves_and_the_final_simulated_state_satisfies_the_goal(tmp_path, domain, n, seed):
    dom, prob, scene = _instance(tmp_path, domain, n, seed)
    sol = solve(dom, prob, scene=scene, config=PlannerConfig(seed=seed, workers=1, timeout=60))
    assert sol.status is SolveStatus.SOLVED, (sol.status, sol.stats.violations)
    assert sol.stats.wall < 60
    assert sol.goal_missing == []
    assert _final_state_satisfies_goal(sol)
    # the plan replays symbolically to the goal, and each step has its trajectories
    state = sol.task.init
    for step in sol.steps:
        state = sol.task.action(step.action).apply(state)
        if step.refinement.primitive != "none":
            assert step.refinement.segments and step.refinement.segments[0].trajectory.duration > 0
    assert sol.task.is_goal(state)
    assert sol.stats.accounted >= 0.95


@pytest.mark.slow
def test_same_seed_gives_an_identical_solution_in_one_or_two_processes(tmp_path):
    dom, prob, scene = _instance(tmp_path, "blocksworld", 3, 1)
    a = solve(dom, prob, scene=scene, config=PlannerConfig(seed=1, workers=1))
    b = solve(dom, prob, scene=scene, config=PlannerConfig(seed=1, workers=2))
    assert a.solved and b.solved
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.tree.to_json() == b.tree.to_json()


@pytest.mark.slow
@pytest.mark.parametrize("batch", [1, 0])
def test_lazy_expansion_refines_the_nearest_candidates_first_and_still_solves(tmp_path, batch):
    dom, prob, scene = _instance(tmp_path, "blocksworld", 4, 2)
    lazy = solve(
        dom, prob, scene=scene, config=PlannerConfig(seed=2, workers=1, expansion="lazy", lazy_batch=batch)
    )
    full = solve(dom, prob, scene=scene, config=PlannerConfig(seed=2, workers=1, expansion="all"))
    assert lazy.solved and full.solved and lazy.goal_missing == []
    assert lazy.stats.refinements < full.stats.refinements
    # "all" tries every edge of s_t at each expansion; "lazy" goes on to farther candidates
    # (the next of a level with batch 1, the next level with batch 0) only when every attempt
    # before them in that round failed
    dist = lazy.graph.distance
    for node in lazy.tree.nodes:
        rounds = {}
        for a in node.attempts:
            rounds.setdefault(a.round, []).append(a)
        for atts in rounds.values():
            levels = [dist[a.target_state] for a in atts]
            assert levels == sorted(levels)
            earlier = atts[:-1] if batch == 1 else [a for a in atts if dist[a.target_state] < levels[-1]]
            assert not any(a.feasible for a in earlier)
    root = full.tree[0]
    assert {a.action for a in root.attempts if a.round == 0} == {
        e.action for e in full.graph.out_edges(root.state)
    }


def test_lazy_patience_retries_the_nearest_action_before_a_farther_one(tmp_path):
    """Blocksworld n=2 with the block the goal puts on the other beyond the arm's reach: its pick
    (nearest to the goal) fails in every round. With lazy_patience 1 the farther pick is tried in
    the same round; with 3, only in the third round at the node, after two of the nearest alone."""
    dom, prob, scene = _instance(tmp_path, "blocksworld", 2, 0)  # goal: (on magenta navy)
    far = tuple(
        dataclasses.replace(o, pos=(1.0, *o.pos[1:])) if o.name == "magenta" else o for o in scene.objects
    )
    scene = dataclasses.replace(scene, objects=far)

    def root_rounds(patience):
        cfg = PlannerConfig(seed=0, workers=1, lazy_patience=patience, timeout=6)
        root = solve(dom, prob, scene=scene, config=cfg).tree[0]
        return [[(a.action, a.feasible) for a in root.attempts if a.round == r] for r in range(3)]

    assert root_rounds(1)[0] == [("pickup magenta", False), ("pickup navy", True)]
    assert root_rounds(3) == [
        [("pickup magenta", False)],
        [("pickup magenta", False)],
        [("pickup magenta", False), ("pickup navy", True)],
    ]
    with pytest.raises(ConfigError, match="lazy_patience must be"):
        PlannerConfig(lazy_patience=0)


def test_expansion_options_are_validated():
    with pytest.raises(ConfigError, match="expansion must be one of auto, all, lazy"):
        PlannerConfig(expansion="greedy")
    with pytest.raises(ConfigError, match="lazy_batch must be 0"):
        PlannerConfig(lazy_batch=-1)
    assert (
        PlannerConfig().lazy
        and not PlannerConfig(guide="bfs").lazy
        and PlannerConfig(guide="bfs", expansion="lazy").lazy
    )


def test_tree_json_round_trips(tmp_path):
    dom, prob, scene = _instance(tmp_path, "kitchen", 2, 0)
    sol = solve(dom, prob, scene=scene, config=PlannerConfig(workers=1))
    text = sol.tree.to_json()
    again = HybridTree.from_json(text)
    assert again.to_json() == text
    data = json.loads(text)
    node = data["nodes"][1]
    assert {"name", "discrete_state", "continuous_state", "edges"} <= set(node)
    assert set(node["continuous_state"]) == {"objects", "robot", "gripper"}
    edge = data["nodes"][0]["edges"][0]
    assert {"action", "feasible", "params"} <= set(edge)


def test_bfs_guide_solves_a_small_problem(tmp_path):
    dom, prob, scene = _instance(tmp_path, "blocksworld", 3, 0)
    sol = solve(dom, prob, scene=scene, config=PlannerConfig(guide="bfs", workers=1, timeout=60))
    assert sol.solved and sol.stats.guide["name"] == "bfs"


def test_a_timeout_ends_the_search_unsolved(tmp_path):
    # ten blocks: K* takes well under a second, the search some twenty actions at a few tenths of
    # a second each, so the limit falls in the search even on a loaded machine
    dom, prob, scene = _instance(tmp_path, "blocksworld", 10, 0)
    sol = solve(dom, prob, scene=scene, config=PlannerConfig(workers=1, timeout=4.0))
    assert sol.status is SolveStatus.TIMEOUT and not sol.solved and sol.goal_missing


def test_a_scene_that_disagrees_with_the_problem_is_refused(tmp_path):
    dom, prob, scene = _instance(tmp_path, "blocksworld", 3, 0)
    # every block on the table in a row, while the problem stacks some of them
    row = tuple(
        dataclasses.replace(o, pos=(0.6, 0.12 + 0.15 * i, scene.table_top + 0.04))
        for i, o in enumerate(scene.objects)
    )
    moved = dataclasses.replace(scene, objects=row)
    task = load_task(dom, prob)
    with pytest.raises(SceneError, match="disagrees with the problem's :init"):
        Planner(task, moved, PlannerConfig(workers=1))


def test_config_is_validated_and_loads_from_toml(tmp_path):
    with pytest.raises(ConfigError, match="guide must be one of heuristic, bfs, vlm"):
        PlannerConfig(guide="oracle")
    f = tmp_path / "p.toml"
    f.write_text('retries = 2\nguide = "bfs"\n[motion]\ngoal_samples = 5\n')
    cfg = PlannerConfig.from_toml(f)
    assert cfg.retries == 2 and cfg.guide == "bfs" and cfg.motion.goal_samples == 5
    f.write_text("retrys = 2\n")
    with pytest.raises(ConfigError, match="unknown key retrys"):
        PlannerConfig.from_toml(f)


# -- the VLM guide, against a local server that speaks /v1/chat/completions --------------------


def test_vlm_guide_needs_an_endpoint(monkeypatch):
    for var in ("KINOTAMP_VLM_BASE_URL", "OPENAI_BASE_URL", "KINOTAMP_VLM_MODEL"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(GuideError, match="needs an endpoint and a model"):
        VLMGuide(VLMConfig())


@pytest.mark.slow
def test_vlm_guide_survives_bad_answers_and_the_planner_finishes(tmp_path):
    dom, prob, scene = _instance(tmp_path, "kitchen", 2, 0)
    script = ["malformed", "out_of_range", "timeout", "500"]
    with ScriptedVLM(script, delay=1.5) as srv:
        vlm = VLMConfig(
            base_url=srv.url, model="test-vlm", timeout=0.5, retries=1, cache_dir=str(tmp_path / "cache")
        )
        sol = solve(
            dom, prob, scene=scene, config=PlannerConfig(guide="vlm", workers=1, vlm=vlm, timeout=120)
        )
    assert sol.solved
    g = sol.stats.guide
    assert g["name"] == "vlm" and g["model_requests"] >= 4
    assert g["fallbacks"] >= 2  # (malformed, out of range) and (timeout, 500) each used up a decision
    assert any("not valid JSON" in e or "no JSON object" in e for e in g["errors"])
    assert any("from 0 to" in e for e in g["errors"])
    assert any("Timeout" in e for e in g["errors"]) and any(
        "500" in e or "InternalServer" in e for e in g["errors"]
    )
    first = srv.requests[0]["body"]
    assert srv.requests[0]["path"].endswith("/chat/completions") and first["model"] == "test-vlm"
    parts = first["messages"][1]["content"]
    assert sum(p["type"] == "image_url" for p in parts) >= 3  # the current node and each candidate
    assert parts[1]["image_url"]["url"].startswith("data:image/png;base64,")
    assert g["prompt_tokens"] > 0


@pytest.mark.slow
def test_vlm_answers_are_cached_and_replayed(tmp_path):
    dom, prob, scene = _instance(tmp_path, "kitchen", 2, 0)
    cache = tmp_path / "cache"
    with ScriptedVLM([], default={"choice": 1, "node": "h0", "reason": "the other one"}) as srv:
        vlm = VLMConfig(base_url=srv.url, model="test-vlm", cache_dir=str(cache))
        live = solve(dom, prob, scene=scene, config=PlannerConfig(guide="vlm", workers=1, vlm=vlm))
        asked = len(srv.requests)
    assert live.solved and asked > 0 and live.stats.guide["fallbacks"] == 0
    assert len(list(cache.glob("*.json"))) == asked
    replay = VLMConfig(model="test-vlm", cache_dir=str(cache), replay_only=True)
    again = solve(dom, prob, scene=scene, config=PlannerConfig(guide="vlm", workers=1, vlm=replay))
    assert again.stats.guide["model_requests"] == 0 and again.stats.guide["cache_hits"] == asked
    assert again.actions == live.actions


@pytest.mark.slow
def test_vlm_backtrack_prompt_names_a_candidate(tmp_path):
    dom, prob, scene = _instance(tmp_path, "kitchen", 2, 0)
    task = load_task(dom, prob)
    planner = Planner(
        task, scene, PlannerConfig(workers=1), domain_text=dom.read_text(), problem_text=prob.read_text()
    )
    planner.run()
    tree = planner.tree
    stuck, candidates = tree[len(tree) - 1], [tree[0], tree[1], tree[2]]
    with ScriptedVLM(["out_of_range", {"node": "h2", "reason": "move the other food first"}]) as srv:
        guide = VLMGuide(VLMConfig(base_url=srv.url, model="m", retries=2))
        choice = guide.choose_backtrack(planner.ctx, stuck, candidates, [])
    assert choice.node == 2 and not choice.fallback and "other food" in choice.reason
    text = " ".join(p.get("text", "") for p in srv.requests[0]["body"]["messages"][1]["content"])
    assert "search tree (JSON)" in text and "h1" in text


def test_heuristic_backtrack_undoes_the_move_of_the_blockers_root_not_a_stack_onto_it():
    from kinotamp.guide.heuristic import HeuristicGuide
    from kinotamp.model.guide import GuideContext
    from kinotamp.model.tree import HybridNode
    from kinotamp.model.violations import Violation, ViolationKind
    from kinotamp.motion.refine import Refinement

    tree = HybridTree()
    steps = [
        (None, None, "none"),
        ("putdown blue", "blue", "place"),
        ("pickup teal", "teal", "pick"),
        ("stack teal blue", "teal", "place"),
        ("pickup black", "black", "pick"),
    ]
    for i, (action, obj, prim) in enumerate(steps):
        node = HybridNode(
            i,
            i,
            frozenset({"(on teal blue)", "(on-table blue)"}),
            {},
            [],
            0.0,
            parent=None if i == 0 else i - 1,
            action=action,
            depth=i,
        )
        node.refinement = None if action is None else Refinement(prim, obj)
        tree.add(node)
    ctx = GuideContext(tree, None, "", "", lambda n: {}, lambda: None, frozenset({"blue", "teal", "black"}))
    hit = Violation(
        ViolationKind.GOAL_IN_COLLISION, "teal touches l_forearm_link", ("black", "teal", "l_forearm_link")
    )
    choice = HeuristicGuide().choose_backtrack(ctx, tree[4], list(tree.nodes[:4]), [hit])
    # teal's stack stands where blue was put down: resample that put-down (resume at h0), rather
    # than undoing 'stack teal blue', which does not move blue
    assert choice.node == 0 and "putdown blue" in choice.reason


def test_heuristic_backtrack_defers_the_action_that_built_up_an_unmoved_stack():
    from kinotamp.guide.heuristic import HeuristicGuide
    from kinotamp.model.guide import GuideContext
    from kinotamp.model.tree import HybridNode
    from kinotamp.model.violations import Violation, ViolationKind
    from kinotamp.motion.refine import Refinement

    # grey stands where the scene put it; navy went onto it, and the tall stack is in the way
    atoms = frozenset({"(on-table grey)", "(on navy grey)", "(holding blue)"})
    tree = HybridTree()
    steps = [
        (None, None, "none"),
        ("pickup navy", "navy", "pick"),
        ("stack navy grey", "navy", "place"),
        ("pickup blue", "blue", "pick"),
    ]
    for i, (action, obj, prim) in enumerate(steps):
        node = HybridNode(i, i, atoms, {}, [], 0.0, parent=None if i == 0 else i - 1, action=action, depth=i)
        node.refinement = None if action is None else Refinement(prim, obj)
        tree.add(node)
    ctx = GuideContext(tree, None, "", "", lambda n: {}, lambda: None, frozenset({"grey", "navy", "blue"}))
    hit = Violation(
        ViolationKind.GOAL_IN_COLLISION, "navy touches l_forearm_link", ("blue", "navy", "l_forearm_link")
    )
    choice = HeuristicGuide().choose_backtrack(ctx, tree[3], list(tree.nodes[:3]), [hit])
    assert choice.node == 1 and choice.avoid == ("stack navy grey",)
    # resumed there, the deferred action is the last successor the guide takes
    tree[1].deferred.append("stack navy grey")
    kids = []
    for j, action in enumerate(("stack navy grey", "putdown navy")):
        kid = HybridNode(
            4 + j, 10 + j, atoms, {}, [], 0.0, parent=1, action=action, depth=2, distance=3 if j == 0 else 5
        )
        kids.append(tree.add(kid))
    assert HeuristicGuide().choose_successor(ctx, tree[1], kids).node == kids[1].id
    assert HybridTree.from_json(tree.to_json())[1].deferred == ["stack navy grey"]
