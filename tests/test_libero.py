"""kinotamp's LIBERO commands: the BDDL reader, the problem written from it, the judge
environment's location and bad input (fast); LIBERO itself listing, exporting and judging
(slow, where the judge environment is installed: ``kinotamp libero setup``)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinotamp.cli import main
from kinotamp.libero import (
    LiberoError,
    check_goal,
    goal_containers,
    goal_places,
    judge_episode,
    judge_python,
    parse_bddl,
    venv_dir,
    write_problem,
)
from kinotamp.libero.episode import CONTROL_DT, GRIP_SECONDS, MAX_SPEED, episode_targets, gripper_command
from kinotamp.model.refinement import Segment, Trajectory
from kinotamp.symbolic.pddl import load_task

BDDL = """(define (problem LIBERO_Floor_Manipulation)
  (:domain robosuite)
  (:language pick the soup and place it in the basket)
  (:regions
    (bin_region (:target floor) (:ranges ((-0.01 0.25 0.01 0.27))))
    (target_object_region (:target floor) (:ranges ((-0.145 -0.265 -0.095 -0.215))))
    (contain_region (:target basket_1))
  )
  (:fixtures)
  (:objects
    soup_1 - alphabet_soup
    basket_1 - basket
    milk_1 - milk
  )
  (:init
    (On soup_1 floor_target_object_region)
    (On milk_1 floor_target_object_region)
    (On basket_1 floor_bin_region)
  )
  (:goal
    (And (In soup_1 basket_1_contain_region))
  )
)
"""


def test_bddl_is_read_into_objects_regions_init_and_goal() -> None:
    t = parse_bddl(BDDL, "t.bddl")
    assert t.objects == {"soup_1": "alphabet_soup", "basket_1": "basket", "milk_1": "milk"}
    assert [r.site for r in t.regions] == [
        "floor_bin_region",
        "floor_target_object_region",
        "basket_1_contain_region",
    ]
    assert t.regions[0].ranges == ((-0.01, 0.25, 0.01, 0.27),)
    assert [str(a) for a in t.goal] == ["(in soup_1 basket_1_contain_region)"]
    assert t.goal[0].line == 21
    assert t.language == "pick the soup and place it in the basket"


def test_a_goal_predicate_not_yet_planned_for_is_refused_with_its_line() -> None:
    t = parse_bddl(BDDL.replace("(In soup_1 basket_1_contain_region)", "(Open basket_1)"), "t.bddl")
    with pytest.raises(LiberoError, match=r"t\.bddl:21: goal predicate 'open' .* supported: On, In"):
        check_goal(t)


def test_the_problem_has_the_goal_of_the_bddl_over_the_scene_objects(tmp_path: Path) -> None:
    t = parse_bddl(BDDL, "t.bddl")
    containers = goal_containers(t)
    assert containers == {"basket_1_contain_region": "basket_1"}
    dom, prob = write_problem(t, ["soup_1", "milk_1"], containers, tmp_path)
    task = load_task(dom / "domain.pddl", prob)
    assert set(task.goal_pos) == {"(in soup_1 basket_1)"}
    assert "(on soup_1 table)" in task.init and "(on milk_1 table)" in task.init
    assert 'regions = ["basket_1"]' in (dom / "binding.toml").read_text()


def test_a_place_the_goal_does_not_move_is_a_static_region_of_the_problem(tmp_path: Path) -> None:
    task = parse_bddl(BDDL.replace("(In soup_1 basket_1_contain_region)", "(On soup_1 milk_1)"), "t.bddl")
    assert goal_places(task, {"soup_1", "milk_1", "basket_1"}) == {"milk_1"}
    write_problem(task, ["soup_1"], {}, tmp_path, static_places=("milk_1",))
    problem = (tmp_path / "problem.pddl").read_text()
    assert "(:objects soup_1 - item milk_1 - place)" in problem and "(on soup_1 milk_1)" in problem
    assert 'regions = ["milk_1"]' in (tmp_path / "domain" / "binding.toml").read_text()


def test_an_in_goal_whose_region_is_no_objects_is_refused() -> None:
    t = parse_bddl(BDDL.replace("basket_1_contain_region)", "floor_bin_region)"), "t.bddl")
    with pytest.raises(LiberoError, match="'floor_bin_region' is no contain region of an object"):
        goal_containers(t)


def _segment(label: str, q: np.ndarray, gripper: float, dt: float = 0.004) -> Segment:
    return Segment(label, Trajectory(dt, q, np.gradient(q, dt, axis=0), q[[0, -1]]), gripper)


_ROOM = """<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1"/>
    <body name="living_room_table_main" pos="0 0 0">
      <geom type="box" size="0.30 0.40 0.012" pos="0.10 0 0.408"/>
      <geom type="box" size="0.05 0.40 0.012" pos="0.45 0 0.408"/>
      <geom type="box" size="0.30 0.35 0.19" pos="0.10 0 0.20"/>
    </body>
    <body name="cabinet_main" pos="0.30 0.30 0.52"><geom type="box" size="0.08 0.06 0.10"/></body>
    <body name="soup_1_main" pos="0.05 -0.10 0.46">
      <freejoint name="soup_1_joint0"/><geom type="box" size="0.03 0.03 0.04" mass="0.2"/>
    </body>
    <body name="plate_1_main" pos="0.20 0.10 0.4275">
      <freejoint name="plate_1_joint0"/><geom type="box" size="0.07 0.07 0.0075" mass="0.3"/>
    </body>
    <body name="wall" pos="4 0 1"><geom type="box" size="0.1 3 1"/></body>
    <body name="robot0_link0" pos="-0.6 0 0"><geom type="sphere" size="0.05"/></body>
  </worldbody>
</mujoco>"""


def test_a_table_that_is_a_fixture_of_many_boxes_is_found_under_the_objects(tmp_path: Path) -> None:
    """No LIBERO ``table_collision``: the table is the static body the objects stand on, its top
    the union of its boxes at the top's height; what stands on it within reach is a fixture, its
    base under the top and the far wall are not. A place the plan never moves (the plate, wider
    than the hand) is a region at its top."""
    import mujoco

    from kinotamp.errors import SceneError
    from kinotamp.libero.scene import scene_from_export

    m = mujoco.MjModel.from_xml_string(_ROOM)
    export = {
        "mjcf": _ROOM,
        "qpos": mujoco.MjData(m).qpos.tolist(),
        "objects": ["soup_1", "plate_1"],
        "bodies": {"soup_1": "soup_1_main", "plate_1": "plate_1_main"},
        "sites": {},
        "robot_joints": [],
    }
    with pytest.raises(SceneError, match="'plate_1' is 0.140 m across"):
        scene_from_export(export, tmp_path / "meshes")
    scene = scene_from_export(export, tmp_path / "meshes", places=frozenset({"plate_1"})).scene
    (plate,) = scene.regions
    assert plate.name == "plate_1" and plate.center == pytest.approx((0.20, 0.10))
    assert plate.size == pytest.approx((0.14, 0.14)) and plate.height == pytest.approx(0.015)
    top = scene.table.pos[2] + scene.table.size[2] / 2
    assert top == pytest.approx(0.42)
    assert scene.table.size[0] == pytest.approx(0.70) and scene.table.size[1] == pytest.approx(0.80)
    (cab,) = scene.fixtures
    assert cab.name.startswith("fixture_cabinet_main")
    assert cab.pos == pytest.approx((0.30, 0.30, 0.52)) and cab.size == pytest.approx((0.16, 0.12, 0.20))
    assert [o.name for o in scene.objects] == ["soup_1"]


def test_the_libero_table_counts_each_suite_and_sets_the_published_numbers_beside() -> None:
    from kinotamp.libero.bench import FIELDS, libero_table

    def row(suite, task, init, success, steps, budget=280, status="solved", replay="True", error=""):
        r = dict.fromkeys(FIELDS, "")
        r.update(suite=suite, task=task, init=init, status=status, success=str(success), steps=steps)
        r.update(budget=budget, within_budget=str(steps <= budget), replay_ok=replay, error=error)
        r.update(planning_s="1.5", plan_robot_s="6.0")
        return r

    rows = [
        row("libero_object", 0, 2, True, 250),
        row("libero_object", 0, 3, True, 290),
        row("libero_object", 1, 2, False, 0, status="exhausted", replay=""),
        row("libero_object_swap", 0, 2, True, 200),
    ]
    text = libero_table(rows)
    (obj,) = [ln for ln in text.splitlines() if ln.startswith("| libero_object |")]
    assert "| 3 (2 x 2) | 2/3 (67 %) | 1/3 | 2/2 plans | 1.5 | 6.0 | 88.4 % | 98.4 % | 98.8 % |" in obj
    (swap,) = [ln for ln in text.splitlines() if ln.startswith("| libero_object_swap |")]
    assert "1/1 (100 %)" in swap and "88.4 % (base suite)" in swap
    assert "- libero_object task 1 state 2: exhausted" in text


def test_a_libero_folder_keeps_to_one_way_of_planning_and_the_table_says_what_was_seen(
    tmp_path: Path,
) -> None:
    from kinotamp.libero.bench import COLUMNS, libero_table, run_rows
    from kinotamp.perception import DEFAULT_NOISE

    out = tmp_path / "b"
    out.mkdir()
    row = dict.fromkeys(COLUMNS, "")
    row.update(suite="libero_object", task="0", init="2", status="solved", success="True", steps="200")
    row.update(budget="280", within_budget="True", replay_ok="True", planning_s="1.2", plan_robot_s="6.0")
    with (out / "libero.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerow(row)
    with pytest.raises(
        LiberoError, match=r"planned from the true state, these would be planned from the camera"
    ):
        run_rows(["libero_object"], [0, 1], [2], out, 60.0, perceive=DEFAULT_NOISE)
    assert not (out / "runs").exists()  # refused before anything ran
    seen = dict(row, perceived=DEFAULT_NOISE.to_text(), pose_err_median_mm="1.8", pose_err_max_mm="3.4")
    seen["yaw_err_median_deg"] = "0.4"
    text = libero_table([seen, dict(seen, init="3", pose_err_median_mm="2.6", pose_err_max_mm="5.0")])
    assert "Planned from LIBERO's own cameras" in text and "median pose error 2.2 mm (1.8-2.6)" in text
    assert "the largest 5.0 mm" in text
    assert "own cameras" not in libero_table([row])


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (("--set", "libero"), 3, "--set libero needs --suite"),
        (
            ("--set", "libero", "--suite", "libero_object", "--noise", "default"),
            3,
            "--noise goes with --perceive",
        ),
        (("--perceive",), 3, "--perceive and --noise go with --set libero"),
        (
            ("--set", "libero", "--suite", "libero_object", "--inits", "10-12"),
            3,
            "initial state 12 is held out",
        ),
        (("--set", "libero", "--suite", "libero_object", "--tasks", "3-1"), 2, "expected indices like 0-9"),
        (("--suite", "libero_object", "--domain", "blocksworld"), 3, "--suite goes with --set libero"),
    ],
)
def test_bench_libero_refuses_bad_input_before_running_anything(
    tmp_path: Path, capsys, args, code, text
) -> None:
    out = tmp_path / "b"
    assert main(["bench", *args, "--out", str(out)]) == code
    assert text in capsys.readouterr().err
    assert not out.exists()


def test_a_plan_becomes_20_hz_targets_no_faster_than_the_controller_follows() -> None:
    t = np.linspace(0.0, 1.0, 251)[:, None]
    fast = _segment("transit", np.hstack([2.0 * t, np.zeros((251, 6))]), 0.04)  # 2 rad/s for 1 s
    grasp = _segment("grasp", np.repeat(fast.trajectory.q[-1:], 76, axis=0), 0.0)  # 0.3 s
    targets = episode_targets([fast, grasp], 0.04)
    steps = np.abs(np.diff(targets[:, :7], axis=0)).max(axis=1)
    assert steps.max() <= MAX_SPEED * CONTROL_DT + 1e-9
    assert targets[-1, 0] == pytest.approx(2.0)
    n_grasp = int(np.sum(targets[:, 7] == 1.0))
    assert n_grasp == round(GRIP_SECONDS / CONTROL_DT)  # the 0.3 s close lasts 0.6 s
    assert np.all(targets[: len(targets) - n_grasp, 7] == -1.0)


def test_a_part_open_hand_is_robosuite_s_own_gripper_command_between_open_and_closed() -> None:
    assert [gripper_command(o, 0.04) for o in (0.04, 0.0, 0.02, 0.015, 0.05)] == [-1.0, 1.0, 0.0, 0.25, -1.0]
    q = np.zeros((11, 7))
    targets = episode_targets([_segment("transit", q, 0.02), _segment("grasp", q, 0.0)], 0.04)
    assert set(targets[:, 7]) == {0.0, 1.0} and targets[0, 7] == 0.0 and targets[-1, 7] == 1.0


def test_the_judge_environment_goes_where_the_variable_says(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("KINOTAMP_LIBERO_VENV", str(tmp_path / "v"))
    assert venv_dir() == tmp_path / "v"
    assert judge_python().parent.parent == tmp_path / "v"


def test_an_environment_that_cannot_be_made_exits_3_in_one_line(monkeypatch, tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("KINOTAMP_LIBERO_VENV", str(blocker / "venv"))
    out = tmp_path / "out"
    assert main(["libero", "export", "libero_object", "0", "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot create the LIBERO judge environment" in err[0]
    assert not out.exists()


def test_libero_usage_errors_exit_2() -> None:
    assert main(["libero", "export", "libero_object"]) == 2
    assert main(["libero", "export", "libero_object", "-1", "--out", "x"]) == 2
    assert main(["libero"]) == 2


# -- LIBERO itself ---------------------------------------------------------------------------

needs_libero = pytest.mark.skipif(
    not judge_python().is_file(),
    reason="the LIBERO judge environment is not installed (kinotamp libero setup)",
)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(Path(sys.executable).with_name("kinotamp")), *args],
        capture_output=True,
        text=True,
        env=dict(os.environ),
    )


@pytest.mark.slow
@needs_libero
def test_libero_lists_its_suites_and_the_tasks_of_one() -> None:
    r = _cli("libero", "list", "libero_spatial")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 10 and lines[0].startswith("  0  pick up the black bowl")


@pytest.mark.slow
@needs_libero
@pytest.mark.parametrize(
    ("args", "text"),
    [
        (("libero_nope", "0"), "unknown LIBERO suite 'libero_nope'; valid: libero_10"),
        (("libero_spatial", "10"), "task 10 is out of range for suite 'libero_spatial': valid 0-9"),
        (("libero_spatial", "0", "--init", "50"), "initial state 50 is out of range: valid 0-49"),
        (("libero_goal", "0"), "goal predicate 'open'"),
        (
            ("libero_10", "5"),
            "(in black_book_1 desk_caddy_1_back_contain_region): 'desk_caddy_1_back_contain_region' is no "
            "contain region of an object",
        ),
    ],
)
def test_bad_libero_input_exits_3_naming_the_value(tmp_path: Path, args, text) -> None:
    out = tmp_path / "out"
    r = _cli("libero", "export", *args, "--out", str(out), "--quiet")
    assert r.returncode == 3
    assert text in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
@needs_libero
def test_an_exported_task_is_a_kinotamp_world_with_libero_s_arm(tmp_path: Path) -> None:
    from kinotamp.libero.scene import arm_frame_error
    from kinotamp.world import World
    from kinotamp.world.scene import load_scene

    out = tmp_path / "lo"
    r = _cli("libero", "export", "libero_object", "0", "--init", "1", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} >= {
        "export.json",
        "task.bddl",
        "scene.xml",
        "scene.json",
        "problem.pddl",
    }
    meta = json.loads((out / "export.json").read_text())
    scene = load_scene(out / "scene.json")
    world = World(scene)
    assert set(world.object_names) == set(meta["objects"]) - {"basket_1"}
    assert [r.name for r in scene.regions] == ["basket_1"]
    export = {**meta, "mjcf": (out / "scene.xml").read_text()}
    for q in ([0.0] * 7, [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5]):
        assert arm_frame_error(export, scene, np.array(q)) < 1e-3
    # every object of kinotamp's copy stands where LIBERO's settled scene has it
    pos = np.array(meta["qpos"])
    for o in scene.objects:
        body_z = pos[meta["joints"][meta["bodies"][o.name].replace("_main", "_joint0")]["qpos"] + 2]
        assert abs(o.pos[2] - body_z) < 0.08


@pytest.mark.slow
@needs_libero
def test_libero_judges_an_episode_and_its_recorded_actions_give_the_same_verdict() -> None:
    exported = subprocess.run(
        [str(judge_python()), "-P", str(Path(__file__).parents[1] / "src/kinotamp/libero/worker.py")],
        input=json.dumps(
            {"cmd": "export", "suite": "libero_object", "task": 0, "init": 1, "kp": 400, "settle": 10}
        ),
        capture_output=True,
        text=True,
    )
    meta = json.loads(exported.stdout.strip().splitlines()[-1])
    q0 = np.array(meta["qpos"])[[meta["joints"][j]["qpos"] for j in meta["robot_joints"]]]
    goal = q0 + np.array([0.2, 0, 0, 0, 0, 0, 0])
    # the hand open, then commanded half open (robosuite's gripper holds 5 mm steps): 2 cm a finger
    targets = [[*(q0 + (goal - q0) * min(1.0, k / 20)), -1.0 if k < 20 else 0.0] for k in range(40)]
    v = judge_episode("libero_object", 0, 1, targets=np.array(targets))
    assert v.steps == 40 and v.budget == 280 and len(v.actions) == 10 + 40 + 20
    assert not v.success  # the arm only turned: the soup is not in the basket
    assert np.abs(np.array(v.final_q) - goal).max() < 2e-3
    assert np.abs(np.abs(v.final_fingers) - 0.02).max() < 1e-3, v.final_fingers
    assert {a[7] for a in v.actions[10 + 20 :]} == {1.0, 0.0}  # stepped toward closed, then held
    again = judge_episode("libero_object", 0, 1, actions=v.actions)
    assert again.actions == v.actions and again.final_q == v.final_q
    assert again.to_dict() == v.to_dict()


@pytest.mark.slow
@needs_libero
def test_a_libero_task_planned_by_kinotamp_succeeds_by_libero_s_own_check(tmp_path: Path) -> None:
    """libero_object task 0 in initial state 1 (a tuning state), through ``kinotamp bench --set
    libero``: planned, replayed in kinotamp's world, judged a success by LIBERO within the suite's
    budget, the row and the table written; the same verdict again from the recorded actions in a
    fresh LIBERO environment; a second sweep runs nothing."""
    out = tmp_path / "bench"
    args = ("bench", "--set", "libero", "--suite", "libero_object", "--tasks", "0", "--inits", "1")
    r = _cli(*args, "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    folder = out / "runs" / "libero_object-0-1"
    verdict = json.loads((folder / "libero.json").read_text())
    assert verdict["success"] and verdict["within_budget"] and verdict["kinotamp_replay_ok"]
    assert verdict["plan"] == ["pick alphabet_soup_1 table", "put-in alphabet_soup_1 basket_1"]
    assert verdict["max_rise"]["alphabet_soup_1"] > 0.05  # LIBERO's hand lifted the soup
    assert json.loads((folder / "stats.json").read_text())["status"] == "solved"
    assert len(json.loads((folder / "tree.json").read_text())["nodes"]) >= 3  # root, pick, put-in
    actions = json.loads((folder / "actions.json").read_text())["actions"]
    assert len(actions) == 10 + verdict["steps"] + 20
    with (out / "libero.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["success"] == "True" and int(row["steps"]) == verdict["steps"]
    name, mm = row["picked_rise_mm"].split("=")
    assert name == "alphabet_soup_1" and int(mm) > 50 and row["held_down"] == ""
    assert "| libero_object | 1 (1 x 1) | 1/1 (100 %) | 1/1 |" in (out / "libero.md").read_text()
    again = _cli("libero", "rerun", str(folder))
    assert again.returncode == 0 and "LIBERO: success" in again.stdout
    resumed = _cli(*args, "--out", str(out))
    assert resumed.returncode == 0 and "0 run now, 1 already" in resumed.stdout


@pytest.mark.slow
@needs_libero
def test_a_libero_task_planned_from_libero_s_own_cameras_succeeds(tmp_path: Path) -> None:
    """libero_object task 0 in initial state 0 (a tuning state) with ``--perceive``: LIBERO's
    agentview and wrist views rendered at export, every object localised within millimetres of
    kinotamp's copy of the state, the plan made on the perceived scene, replayed in the true one
    and judged a success by LIBERO."""
    out = tmp_path / "p"
    r = _cli("libero", "solve", "libero_object", "0", "--init", "0", "--perceive", "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "perception  6 objects: pose error median" in r.stdout
    seen = json.loads((out / "perception" / "perception.json").read_text())
    assert seen["cameras"] == ["agentview", "robot0_eye_in_hand"] and seen["source"] == "LIBERO's cameras"
    errors = [e["position"] for e in seen["errors"].values()]
    assert len(errors) == 6 and sorted(errors)[3] < 0.005 and max(errors) < 0.01
    assert max(e["yaw"] for e in seen["errors"].values()) < 0.1  # up to each mesh's own symmetry
    verdict = json.loads((out / "libero.json").read_text())
    assert verdict["success"] and verdict["kinotamp_replay_ok"]
    assert verdict["perception"]["median_position_mm"] < 5
    for name in ("manifest.json", "models.json", "agentview.depth.npy", "robot0_eye_in_hand.masks.npz"):
        assert (out / "perception" / "views" / name).is_file()
    assert (out / "perception" / "clouds.png").is_file() and (
        out / "camera" / "agentview.color.npy"
    ).is_file()


@pytest.mark.slow
@needs_libero
def test_a_living_room_task_stands_its_objects_on_the_living_room_table(tmp_path: Path) -> None:
    """libero_10 task 0 (a tuning state): no ``table_collision`` there; the table is the living
    room's, 0.44 m above the floor, every object stands on it, the basket's drop region holds both
    cans side by side, and the scene's objects had come to rest before the export (its wait)."""
    from kinotamp.world.scene import load_scene

    out = tmp_path / "l10"
    r = _cli("libero", "export", "libero_10", "0", "--init", "1", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    scene = load_scene(out / "scene.json")
    top = scene.table.pos[2] + scene.table.size[2] / 2
    assert 0.40 < top < 0.46
    for o in scene.objects:
        assert abs(o.pos[2] - o.size[2] / 2 - top) < 0.015, o.name
    (basket,) = scene.regions
    assert min(basket.size) > 2 * 0.063  # two 6.3 cm cans side by side
    assert 0 <= json.loads((out / "export.json").read_text())["wait"] <= 100


def test_the_opening_inside_a_containers_walls_is_read_from_its_collision_geoms() -> None:
    import mujoco

    from kinotamp.libero.scene import _inner_half

    # a basket of four walls 1 cm thick around a 12 x 16 cm opening, on a floor that spans it
    xml = """<mujoco><worldbody><body name="basket" pos="0.3 0.1 0.05">
      <geom type="box" size="0.07 0.09 0.005" pos="0 0 -0.04"/>
      <geom type="box" size="0.005 0.09 0.04" pos="0.065 0 0"/>
      <geom type="box" size="0.005 0.09 0.04" pos="-0.065 0 0"/>
      <geom type="box" size="0.06 0.005 0.04" pos="0 0.085 0"/>
      <geom type="box" size="0.06 0.005 0.04" pos="0 -0.085 0"/>
      <geom type="box" size="0.005 0.005 0.005" pos="0 0 0.2" contype="0" conaffinity="0"/>
    </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    root = m.body("basket").id
    assert np.allclose(_inner_half(m, d, root, np.array([0.3, 0.1, 0.05])), [0.06, 0.08], atol=1e-9)
    # off the middle, the nearer wall bounds each axis
    assert np.allclose(_inner_half(m, d, root, np.array([0.32, 0.09, 0.05])), [0.04, 0.07], atol=1e-9)


def test_a_regions_gap_is_read_and_checked() -> None:
    from kinotamp.errors import SceneError
    from kinotamp.world import Box
    from kinotamp.world.scene import Scene

    table = Box("table", (1.0, 1.0, 0.7), (0.4, 0.0, 0.35))
    cube = Box("cube", (0.05, 0.05, 0.05), (0.45, 0.1, 0.725))
    base = json.loads(
        Scene(robot="panda", table=table, objects=(cube,), robot_base=(0.0, 0.0, 0.7)).to_json()
    )
    base["regions"] = [{"name": "tray", "center": [0.5, 0.0], "size": [0.2, 0.2], "gap": 0.002}]
    assert Scene.from_dict(base).region("tray").gap == 0.002
    assert Scene.from_dict(json.loads(Scene.from_dict(base).to_json())).region("tray").gap == 0.002
    base["regions"][0]["gap"] = -0.01
    with pytest.raises(SceneError, match=r"regions\[0\]: gap must be positive, got -0.01"):
        Scene.from_dict(base)


def test_a_success_is_counted_to_the_step_libero_s_check_first_held() -> None:
    """The published evaluations end an episode at its first success: a plan whose last moves
    (the hand backing off) run past the budget after the check held is within it; a failure is
    counted to its end."""
    from kinotamp.libero.judge import Verdict

    def verdict(end: bool, first: int | None) -> dict:
        return Verdict("libero_spatial", 0, 2, end, end, 233, 220, [], [], {}, first_success=first).to_dict()

    won = verdict(True, 181)
    assert won["steps"] == 233 and won["steps_to_success"] == 181 and won["within_budget"] is True
    late = verdict(True, 221)
    assert late["within_budget"] is False
    lost = verdict(False, 181)  # held once, not at the end: a failure, counted to its end
    assert lost["steps_to_success"] == 233 and lost["within_budget"] is False


def test_things_on_or_in_a_fixture_s_region_get_a_place_of_their_own(tmp_path: Path) -> None:
    """A bowl on a stove's cook region (a fixture's region) is on a place named after it; a bowl
    the BDDL puts in a drawer's region likewise."""
    from kinotamp.libero.problem import fixture_perches

    text = (
        BDDL.replace(
            "(:fixtures)", "(:fixtures\n    stove_1 - flat_stove\n    cabinet_1 - wooden_cabinet\n  )"
        )
        .replace(
            "(contain_region (:target basket_1))",
            "(contain_region (:target basket_1))\n    (cook_region (:target stove_1))\n"
            "    (top_region (:target cabinet_1))",
        )
        .replace("(On milk_1 floor_target_object_region)", "(On milk_1 stove_1_cook_region)")
        .replace("(On soup_1 floor_target_object_region)", "(In soup_1 cabinet_1_top_region)")
    )
    task = parse_bddl(text, "t.bddl")
    items = {"soup_1", "milk_1"}
    assert fixture_perches(task, items) == {"stove_1_cook_region": "milk_1", "cabinet_1_top_region": "soup_1"}
    write_problem(
        task,
        ["soup_1", "milk_1"],
        {"basket_1_contain_region": "basket_1"},
        tmp_path,
        static_places=("cabinet_1_top_region", "stove_1_cook_region"),
    )
    text = (tmp_path / "problem.pddl").read_text()
    for atom in ("(on milk_1 stove_1_cook_region)", "(on soup_1 cabinet_1_top_region)"):
        assert atom in text
    load_task(tmp_path / "domain" / "domain.pddl", tmp_path / "problem.pddl")


@pytest.mark.slow
@needs_libero
def test_a_libero_spatial_bowl_is_held_by_its_rim_and_put_on_the_plate(tmp_path: Path) -> None:
    """libero_spatial task 0 in initial state 1 (a tuning state): the 10.7 cm black bowls, wider
    than the Panda's hand, are exported as their collision boxes, one convex part each; the plan
    holds the bowl by its rim, puts it on the plate, and LIBERO's own check says so within the
    suite's budget of 220 steps, LIBERO's hand lifting the bowl off the table on the way."""
    out = tmp_path / "s"
    r = _cli("libero", "solve", "libero_spatial", "0", "--init", "1", "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    obj = (out / "meshes" / "akita_black_bowl_1.obj").read_text()
    assert obj.count("\no part") + obj.startswith("o part") == 40  # LIBERO's 40 collision boxes
    verdict = json.loads((out / "libero.json").read_text())
    assert verdict["success"] and verdict["within_budget"] and verdict["kinotamp_replay_ok"]
    assert verdict["plan"] == ["pick akita_black_bowl_1 table", "place akita_black_bowl_1 plate_1"]
    assert verdict["steps_to_success"] < verdict["steps"] <= verdict["steps_to_success"] + 40
    assert verdict["max_rise"]["akita_black_bowl_1"] > 0.04  # carried, not dragged
    assert verdict["held_down_at_start"] == {}
    # the fingers stepped to the planned opening, 2 cm a finger across the 2.6 mm rim, and held
    # there (a zero gripper action), not opened all the way; open again at the end
    grips = [a[7] for a in json.loads((out / "actions.json").read_text())["actions"]]
    assert 0.0 in grips and abs(max(verdict["final_fingers"]) - 0.02) < 2e-3
    bowl, plate = (np.array(verdict["final_positions"][n][:2]) for n in ("akita_black_bowl_1", "plate_1"))
    assert np.linalg.norm(bowl - plate) < 0.03  # LIBERO's On: within 3 cm of the plate's origin


@pytest.mark.slow
@needs_libero
def test_an_object_libero_s_start_holds_down_is_named_by_the_export(tmp_path: Path) -> None:
    """libero_spatial task 7 in initial state 0 (a tuning state): while LIBERO's settling steps
    drop the black bowl onto the stove, its floor closes around the stove's 1 mm burner plate, and
    a lift of 5 N beyond its 5.6 g weight no longer raises it; the export names it and what holds
    it, and nothing else in the scene (every other object rests free)."""
    out = tmp_path / "e"
    r = _cli("libero", "export", "libero_spatial", "7", "--init", "0", "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    held = json.loads((out / "export.json").read_text())["held_down"]
    assert list(held) == ["akita_black_bowl_1"]
    assert held["akita_black_bowl_1"]["touching"][0] == "flat_stove_1_collision_burner"
    assert held["akita_black_bowl_1"]["rise_mm"] < 2


@pytest.mark.slow
@needs_libero
def test_a_start_that_libero_s_own_check_disagrees_with_too_is_said_so(tmp_path: Path) -> None:
    """libero_spatial task 5 in initial state 0 (a tuning state): the bowl the BDDL puts on the
    ramekin falls onto it while settling and comes to rest leaning off it; kinotamp refuses the
    start (exit 3, naming the atom), and says that LIBERO's own predicate finds it false as well."""
    out = tmp_path / "s"
    r = _cli("libero", "solve", "libero_spatial", "5", "--init", "0", "--out", str(out))
    assert r.returncode == 3, r.stdout + r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "-(on akita_black_bowl_1 glazed_rim_porcelain_ramekin_1)" in line
    atom = "(on akita_black_bowl_1 glazed_rim_porcelain_ramekin_1)"
    assert line.endswith(f"LIBERO's own check of its settled start finds {atom} false too")
    init = json.loads((out / "export.json").read_text())["init_in_libero"]
    assert init["(on akita_black_bowl_2 cookies_1)"] is True  # what does hold, holds
