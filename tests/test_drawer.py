"""Drawers: a cabinet's drawer on a slide joint as part of the world's state, opened and closed by
its handle under physics (kinotamp.motion.refine.articulate), the Pantry domain that uses one, and
the replay's verdict on tampered drawer motions."""

from __future__ import annotations

import copy
import json
import re
import shutil
from dataclasses import replace

import numpy as np
import pytest

from kinotamp.cli import ExitCode, main
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import check_scene_against, get_binding
from kinotamp.errors import DomainError, SceneError
from kinotamp.model.violations import ExecutionCause
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.symbolic.pddl import load_task
from kinotamp.world.abstraction import disagreement, drawer_closed, drawer_open, rests_in_drawer
from kinotamp.world.mujoco_world import World
from kinotamp.world.scene import Box, Drawer, Scene, load_scene

TABLE = Box("table", (1.3, 1.3, 0.05), (0.35, 0.0, -0.025))
CABINET = Drawer("drawer", (0.75, 0.0), (0.30, 0.40, 0.16), front="-x", travel=0.22, handle=0.9)


def _scene(*objects: Box, drawer: Drawer = CABINET) -> Scene:
    return Scene(robot="ur5", table=TABLE, objects=objects, drawers=(drawer,))


def _in_drawer(name: str, along: float, size=(0.05, 0.05, 0.07), drawer: Drawer = CABINET) -> Box:
    x, y = drawer.at(along, 0.0)
    floor = drawer.area(0.0, drawer.opening).top
    return Box(name, size, (x, y, floor + size[2] / 2))


def test_a_drawer_is_part_of_the_scene_file_and_of_the_world_state(tmp_path):
    scene = _scene(_in_drawer("jar", 0.04), drawer=replace(CABINET, opening=0.1))
    path = scene.write(tmp_path / "scene.json")
    back = load_scene(path)
    assert back.drawers == scene.drawers and back.to_dict() == scene.to_dict()
    w = World(back)
    assert w.drawer_q("drawer") == pytest.approx(0.1)
    assert w.drawer_positions() == {"drawer": pytest.approx(0.1)}
    assert rests_in_drawer(w, "jar", "drawer") and not drawer_closed(w, "drawer")
    assert not drawer_open(w, "drawer")  # open from 0.75 of the travel (16.5 cm)
    w.set_drawer("drawer", 0.2)
    assert drawer_open(w, "drawer") and not rests_in_drawer(w, "jar", "drawer")  # the jar stayed
    snap = w.snapshot()
    w.set_drawer("drawer", 0.0)
    w.restore(snap)
    assert w.drawer_q("drawer") == pytest.approx(0.2)
    from kinotamp.viz.state import pose_world  # how a report poses a node's views

    state = {"objects": {}, "robot": w.arm_q.tolist(), "gripper": 0.02, "fixtures": {"drawer": 0.05}}
    pose_world(w, state)
    assert w.drawer_q("drawer") == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"open_at": 0.5}, r"drawers\[0\]\.open_at: 0\.5 is outside the slide joint's range \[0, 0\.22\]"),
        ({"closed_at": 0.2}, r"drawers\[0\]\.closed_at: 0\.2 must be below open_at"),
        ({"travel": 0.4}, r"drawers\[0\]\.travel: must be in \(0, 0\.276\]"),
        ({"front": "up"}, r"drawers\[0\]\.front: expected one of"),
        ({"handel": 0.5}, r"drawers\[0\]: unknown field"),
    ],
)
def test_a_drawer_out_of_range_names_the_file_and_the_field(tmp_path, change, message):
    data = _scene(_in_drawer("jar", 0.04)).to_dict()
    data["drawers"][0].update(change)
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneError, match=f"{path}: " + message):
        load_scene(path)


def test_pantry_instances_start_as_their_problems_say(tmp_path):
    spec = DOMAINS["pantry"]
    for n in range(1, 7):
        inst = spec.generate(n, 3)
        assert len(inst.in_drawer) == (n + 1) // 2 and len(inst.on_table) == n // 2
        dom, prob = spec.write(n, 3, tmp_path / f"n{n}")
        task = load_task(dom, prob)
        scene = spec.scene_for(inst)
        check_scene_against(scene, task)
        b = get_binding(spec, task)
        assert not disagreement(b.abstract(World(scene)), task.init, b.GEOMETRIC)
        assert "(closed drawer)" in task.goal_pos
    with pytest.raises(DomainError, match="pantry needs n between 1 and 6"):
        spec.generate(7, 0)


def _user_pantry(tmp_path, edit):
    """A copy of the shipped Pantry domain with its binding's text edited."""
    src = DOMAINS["pantry"].folder
    dst = tmp_path / "my-pantry"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    text = (dst / "binding.toml").read_text()
    (dst / "binding.toml").write_text(edit(text))
    return dst


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda t: t.replace(
                'drawers = ["drawer"]\nregions = ["tray"]', 'regions = ["tray"]\nfixtures = ["drawer"]'
            ),
            r"binding\.toml: actions\.open-drawer\.fixture: 'drawer' \(of the ground action "
            r"'open-drawer drawer'\) is not a drawer with a slide joint",
        ),
        (
            lambda t: t.replace(
                'primitive = "open"\nfixture = "?d"', 'primitive = "open"\nfixture = "?d"\nto = 0.3'
            ),
            r"binding\.toml: actions\.open-drawer\.to: 0\.3 is not a value drawer 'drawer' can be opened to",
        ),
        (
            lambda t: t.replace('primitive = "close"\nfixture = "?d"', 'primitive = "close"'),
            r"binding\.toml: actions\.close-drawer\.fixture: missing: which parameter is the drawer",
        ),
    ],
)
def test_a_binding_that_moves_what_it_cannot_exits_3_naming_the_field(tmp_path, capsys, edit, message):
    folder = _user_pantry(tmp_path, edit)
    code = main(["solve", "--domain-dir", str(folder), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == ExitCode.BAD_INPUT, err
    assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "out" / "solution.json").exists()


@pytest.fixture(scope="module")
def opened():
    """A world with a jar standing in a closed drawer, and the refinement that opened it."""
    w = World(_scene(_in_drawer("jar", 0.04)))
    ref = Refiner(w)
    start = w.snapshot()
    jar0 = w.object_pose("jar")[0]
    r = ref.refine(Primitive(PrimitiveKind.OPEN, "drawer", joint_target=0.2), np.random.default_rng(1))
    return w, ref, start, jar0, r


@pytest.mark.slow
def test_a_drawer_opens_and_closes_by_its_handle_and_what_stands_in_it_rides_along(opened):
    w, ref, _, jar0, r = opened
    assert r.ok, r.violation
    q = w.drawer_q("drawer")
    assert q >= CABINET.open_at and r.params["joint_end"] == pytest.approx(q, abs=1e-6)
    assert [s.label for s in r.segments] == [
        "transit", "approach", "grasp", "pull", "release", "retreat", "transit", "settle"
    ]  # fmt: skip
    assert np.allclose(w.arm_q, w.robot.home, atol=0.05)  # the arm back at home
    assert r.margins is not None and r.margins.slip < 0.003
    jar = w.object_pose("jar")[0]
    assert np.linalg.norm(jar - (jar0 + np.array([-q, 0.0, 0.0]))) < 0.005  # it moved with the drawer
    assert rests_in_drawer(w, "jar", "drawer") and w.held_objects() == []
    c = ref.refine(Primitive(PrimitiveKind.CLOSE, "drawer", joint_target=0.003), np.random.default_rng(2))
    assert c.ok, c.violation
    assert w.drawer_q("drawer") <= CABINET.closed_at
    assert np.linalg.norm(w.object_pose("jar")[0] - jar0) < 0.008


@pytest.mark.slow
def test_a_hand_that_opens_mid_pull_loses_the_drawer(opened):
    from kinotamp.model.refinement import Segment
    from kinotamp.motion.execute import Watch, run
    from kinotamp.motion.refine.articulate import check_articulate

    w, _, start, _, r = opened
    assert r.ok
    segs = list(r.segments)
    k = next(i for i, s in enumerate(segs) if s.label == "pull")
    pull = segs[k].trajectory
    half = len(pull.q) // 3
    first = replace(pull, q=pull.q[:half], qd=pull.qd[:half])
    rest = replace(pull, q=pull.q[half:], qd=pull.qd[half:])
    segs[k : k + 1] = [Segment("pull", first, 0.0, "drawer"), Segment("pull", rest, 0.03, "drawer")]
    w.restore(start)
    log = run(w, segs, Watch(fixture="drawer"))
    v = check_articulate(w, log, "drawer", True)
    # the drawer slips out of the opened hand, or stops short, or the open fingers hit its panel
    lost = (ExecutionCause.SLIP, ExecutionCause.FIXTURE_SHORT, ExecutionCause.UNPLANNED_CONTACT)
    assert v is not None and v.cause in lost and v.where["segment"] == "pull", v


@pytest.mark.slow
def test_closing_a_drawer_on_what_stands_too_tall_in_it_is_caught():
    tall = replace(CABINET, opening=0.2)
    w = World(_scene(_in_drawer("bottle", 0.18, (0.05, 0.05, 0.14), tall), drawer=tall))
    assert rests_in_drawer(w, "bottle", "drawer")
    r = Refiner(w).refine(
        Primitive(PrimitiveKind.CLOSE, "drawer", joint_target=0.003), np.random.default_rng(0)
    )
    assert r.violation is not None
    assert r.violation.cause in (ExecutionCause.OBJECT_DISTURBED, ExecutionCause.UNPLANNED_CONTACT), (
        r.violation
    )
    assert "bottle" in r.violation.objects


@pytest.fixture(scope="module")
def pantry_run(tmp_path_factory):
    """Pantry n=1 solved with the CLI, replayed."""
    out = tmp_path_factory.mktemp("pantry")
    code = main(["solve", "pantry", "--n", "1", "--seed", "0", "--out", str(out), "--quiet"])
    return code, out


@pytest.mark.slow
def test_pantry_solves_and_replays_with_the_drawer_in_the_state(pantry_run):
    code, out = pantry_run
    assert code == ExitCode.OK
    sol = json.loads((out / "solution.json").read_text())
    acts = [a["action"] for a in sol["actions"]]
    assert acts[0] == "open-drawer drawer" and acts[-1] == "close-drawer drawer"
    first = sol["actions"][0]
    assert first["primitive"] == "open" and first["params"]["joint_end"] >= CABINET.open_at
    assert sol["final_state"]["fixtures"]["drawer"] <= CABINET.closed_at
    assert json.loads((out / "replay.json").read_text())["ok"] is True
    tree = json.loads((out / "tree.json").read_text())
    assert tree["nodes"][1]["continuous_state"]["fixtures"]["drawer"] >= CABINET.open_at


@pytest.mark.slow
def test_a_tampered_pull_fails_in_the_replay(pantry_run):
    from kinotamp.search.replay import replay

    _, out = pantry_run
    sol = json.loads((out / "solution.json").read_text())
    scene = load_scene(out / "scene.json")
    task = load_task(out / "domain.pddl", out / "problem.pddl")
    bad = copy.deepcopy(sol)
    for s in bad["actions"][0]["segments"]:
        if s["label"] == "pull":
            s["gripper"] = 0.03  # the hand open throughout the pull
    res = replay(scene, task, bad)
    assert not res.ok and res.actions[0].violation is not None
    v = res.actions[0].violation
    assert v.cause in (ExecutionCause.SLIP, ExecutionCause.FIXTURE_SHORT, ExecutionCause.UNPLANNED_CONTACT), v


@pytest.mark.slow
def test_the_recording_moves_the_drawer_and_plots_its_joint(pantry_run):
    from rerun.chunk import RrdReader

    from kinotamp.viz.recording import write_recording

    _, out = pantry_run
    path = write_recording(out, out / "run.rrd", views=False)
    chunks = list(RrdReader(str(path)).store().stream())
    timed = {str(c.entity_path) for c in chunks if "robot_time" in c.timeline_names}
    assert {"/plan/fixtures/drawer", "/world/drawer"} <= timed


NUDGE_PDDL = """(define (domain nudge)
  (:requirements :strips :typing)
  (:types item spot)
  (:predicates (at ?i - item ?s - spot))
  (:action push
    :parameters (?i - item ?from - spot ?to - spot)
    :precondition (at ?i ?from)
    :effect (and (at ?i ?to) (not (at ?i ?from)))))
"""
NUDGE_BINDING = """[domain]
name = "nudge"
robot = "ur5"

[objects]
regions = ["start", "goal", "aside"]

[predicates]
at = "in-region"

[actions.push]
primitive = "push"
object = "?i"
on = "?to"
"""
NUDGE_PROBLEM = """(define (problem nudge-one)
  (:domain nudge)
  (:objects start goal aside - spot box other - item)
  (:init (at box start) (at other aside))
  (:goal (at box goal)))
"""


def _nudge(tmp_path, other_at=(0.62, 0.3)):
    from kinotamp.world.scene import Region

    folder = tmp_path / "nudge"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(NUDGE_PDDL)
    (folder / "binding.toml").write_text(NUDGE_BINDING)
    (folder / "problem.pddl").write_text(NUDGE_PROBLEM)
    flat = dict(height=0.0, rgba=(0.3, 0.7, 0.3, 1))
    scene = Scene(
        robot="ur5",
        table=Box("table", (1.1, 1.3, 0.05), (0.3, 0.0, -0.025)),
        objects=(
            Box("box", (0.05, 0.05, 0.06), (0.45, 0.05, 0.03)),
            Box("other", (0.05, 0.05, 0.06), (*other_at, 0.03)),
        ),
        regions=(
            Region("start", (0.45, 0.05), (0.1, 0.1), **flat),
            Region("goal", (0.45, -0.2), (0.14, 0.14), **flat),
            Region("aside", other_at, (0.1, 0.1), **flat),
        ),
        domain=str(folder),
    )
    return folder, scene.write(folder / "scene.json")


@pytest.mark.slow
def test_a_push_slides_an_object_into_a_region_marked_on_the_table_and_a_knocked_neighbour_fails(tmp_path):
    from kinotamp.config import PlannerConfig
    from kinotamp.search.planner import solve
    from kinotamp.search.replay import replay

    folder, scene_file = _nudge(tmp_path)
    scene = load_scene(scene_file)
    assert World(scene).model.geom("goal").contype == 0  # a marking: nothing to collide with
    sol = solve(
        folder / "domain.pddl",
        folder / "problem.pddl",
        scene=scene,
        config=PlannerConfig(workers=1, timeout=120, seed=0),
    )
    assert sol.solved and sol.actions == ["push box start goal"]
    step = sol.steps[0].refinement
    assert step.primitive == "push" and [s.label for s in step.segments][2] == "push"
    doc = sol.to_dict()
    assert replay(sol.scene, sol.task, doc).ok
    # the same plan with the neighbour standing in the box's way: the push knocks it
    _, blocked_file = _nudge(tmp_path / "blocked", other_at=(0.45, -0.08))
    res = replay(load_scene(blocked_file), sol.task, doc)
    assert not res.ok
    v = res.actions[0].violation
    assert v is not None and v.cause is ExecutionCause.OBJECT_DISTURBED and "other" in v.objects, v


def test_a_push_to_a_raised_region_exits_3_naming_the_field(tmp_path, capsys):
    folder, scene_file = _nudge(tmp_path)
    data = json.loads(scene_file.read_text())
    data["regions"][1]["height"] = 0.01  # a slab: a push cannot climb onto it
    scene_file.write_text(json.dumps(data))
    code = main(
        ["solve", "--domain-dir", str(folder), "--problem-file", str(folder / "problem.pddl"),
         "--scene", str(scene_file), "--out", str(tmp_path / "out"), "--quiet"]
    )  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == ExitCode.BAD_INPUT, err
    assert re.search(
        r"binding\.toml: actions\.push\.on: 'goal' .* is neither a table nor a flat region", err
    ), err
