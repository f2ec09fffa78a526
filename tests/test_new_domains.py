"""The two domains of issue 13: packing (Panda, walled tray) and sorting (UR5, three bins)."""

from __future__ import annotations

import pytest

from kinotamp.domains.registry import get_binding, get_domain
from kinotamp.errors import DomainError
from kinotamp.symbolic.pddl import load_task


def _task(spec, inst, tmp_path):
    dom, prob = spec.write(inst.n, inst.seed, tmp_path)
    return load_task(dom, prob)


@pytest.mark.parametrize("n", range(2, 7))
def test_packing_instances_fill_the_tray_to_70_percent(n, tmp_path):
    spec = get_domain("packing")
    inst = spec.generate(n, 5)
    assert inst.fill >= 0.70 and len(set(inst.sizes)) == n  # mixed sizes
    scene = spec.scene_for(inst)
    assert scene.robot == "panda" and [c.name for c in scene.containers] == ["tray"]
    tray = scene.containers[0]
    floor = (tray.size[0] - 2 * tray.wall) * (tray.size[1] - 2 * tray.wall)
    assert sum(o.size[0] * o.size[1] for o in scene.objects) / floor >= 0.70
    task = _task(spec, inst, tmp_path)
    assert task.goal_pos == {f"(in {b} tray)" for b in inst.boxes}
    assert spec.generate(n, 5) == inst and spec.generate(n, 6) != inst


@pytest.mark.parametrize("n", range(4, 11))
def test_sorting_instances_have_stacks_three_colours_and_both_shapes(n, tmp_path):
    spec = get_domain("sorting")
    inst = spec.generate(n, 2)
    assert any(len(s) == 2 for s in inst.stacks) and sum(len(s) for s in inst.stacks) == n
    assert {inst.colour(i) for i in inst.items} == {"red", "green", "blue"}
    scene = spec.scene_for(inst)
    assert scene.robot == "ur5" and len(scene.containers) == 3
    assert {o.shape for o in scene.objects} <= {"box", "cylinder"}
    task = _task(spec, inst, tmp_path)
    assert all(f"(in {i} {inst.colour(i)}bin)" in task.goal_pos for i in inst.items)


def test_new_domains_refuse_sizes_they_do_not_have():
    with pytest.raises(DomainError, match=r"packing needs n between 2 and 6"):
        get_domain("packing").generate(7, 0)
    with pytest.raises(DomainError, match=r"sorting needs n between 4 and 10"):
        get_domain("sorting").generate(3, 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["packing", "sorting"])
def test_initial_scene_agrees_with_the_problem(name, tmp_path):
    from kinotamp.world.abstraction import disagreement
    from kinotamp.world.mujoco_world import World

    spec = get_domain(name)
    inst = spec.generate(spec.default_n, 0)
    task = _task(spec, inst, tmp_path)
    b = get_binding(spec, task)
    assert not disagreement(b.abstract(World(spec.scene_for(inst))), task.init, b.GEOMETRIC)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "n"), [("packing", 3), ("sorting", 4)])
def test_new_domains_solve_and_replay(name, n, tmp_path):
    from kinotamp.config import PlannerConfig
    from kinotamp.search.planner import solve
    from kinotamp.search.replay import replay

    spec = get_domain(name)
    inst = spec.generate(n, 1)
    dom, prob = spec.write(n, 1, tmp_path)
    sol = solve(dom, prob, scene=spec.scene_for(inst), config=PlannerConfig(workers=1, timeout=300, seed=1))
    assert sol.solved and len(sol.steps) == 2 * n
    res = replay(sol.scene, sol.task, sol.to_dict())
    assert res.ok, res.violation
