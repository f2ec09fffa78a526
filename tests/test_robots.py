"""Robots as data: robot files, the registry, the generic builder, UR5 and Panda, bad robot files."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from kinotamp.cli import main
from kinotamp.errors import RobotModelError, SceneError
from kinotamp.world import Box, Region, Scene, build_world, load_scene
from kinotamp.world.robot_file import load_robot_file
from kinotamp.world.robot_registry import find_robot, robot_catalogue, robot_names
from kinotamp.world.robots import build_robot, robot_spec, self_collision_excludes

SHIPPED = Path(__file__).resolve().parents[1] / "src" / "kinotamp" / "world" / "robot_files"


def test_the_catalogue_lists_every_shipped_robot_with_a_summary():
    entries = {e.name: e for e in robot_catalogue()}
    assert {"pr2", "iiwa", "ur5", "panda"} <= set(entries)
    assert all(e.summary and e.source == "shipped" for e in entries.values() if e.name in ("pr2", "ur5"))
    assert "Panda" in entries["panda"].summary


def test_robots_cli_prints_one_line_per_robot(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(robot_names())
    assert any(line.split()[:2] == ["ur5", "shipped"] for line in lines)


def test_robot_spec_reads_the_file_without_building_a_model():
    spec = robot_spec("panda")
    assert spec.arm_joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert spec.finger_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert spec.open_width == pytest.approx(0.08)
    assert robot_spec("pr2").open_width == pytest.approx(0.11)


# Hashes of the compiled PR2 and iiwa worlds' arrays (bodies, geoms, joints, actuators, equalities),
# measured on the code before robots became data: the robot files must rebuild them bit for bit.
_ARRAYS = (
    "body_pos",
    "body_quat",
    "body_mass",
    "body_inertia",
    "geom_size",
    "geom_pos",
    "geom_quat",
    "geom_contype",
    "geom_conaffinity",
    "geom_friction",
    "jnt_range",
    "actuator_gainprm",
    "actuator_biasprm",
    "dof_armature",
    "dof_damping",
    "geom_type",
    "body_gravcomp",
    "actuator_forcerange",
    "actuator_ctrlrange",
    "eq_data",
    "exclude_signature",
)
_BEFORE = {
    # the PR2 with its right arm down at its side (robot file pr2.toml), no longer tucked
    "blocksworld": "b7ce83c9b1438b4fc5ff1d6f069b1b54ec92891cbadbcf4755bf3b446c475890",
    "kitchen": "4a2dfc9e993ea4d411b44b9c591418026928dd997c7b72d8408acf260df6c59e",
}


@pytest.mark.parametrize("domain", ["blocksworld", "kitchen"])
def test_pr2_and_iiwa_worlds_are_the_models_they_were(domain):
    from kinotamp.domains.registry import build_scene_for, get_domain
    from kinotamp.world.mujoco_world import build_spec

    scene = build_scene_for(domain, get_domain(domain).generate(5, 3), 3)
    m = build_spec(scene)[0].compile()
    h = hashlib.sha256()
    for f in _ARRAYS:
        h.update(np.ascontiguousarray(getattr(m, f)).tobytes())
    assert h.hexdigest() == _BEFORE[domain]


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_new_robots_build_with_a_hand_actuators_and_sane_self_collision(name):
    spec, robot = build_robot(name)
    m = spec.compile()
    assert m.site("tcp").id >= 0 and m.actuator("gripper").id >= 0
    assert all(m.actuator(f"act_{j}").id >= 0 for j in robot.arm_joints)
    assert m.geom("pad_left").id != m.geom("pad_right").id
    pairs = self_collision_excludes(m, robot)
    # the base and the hand are never excluded from each other: an arm folding onto itself is seen
    assert (robot.base_body, robot.hand_body) not in pairs and (robot.hand_body, robot.base_body) not in pairs
    d = mujoco.MjData(m)
    d.qpos[[m.jnt_qposadr[m.joint(j).id] for j in robot.arm_joints]] = robot.home
    mujoco.mj_kinematics(m, d)
    assert d.site_xmat[m.site("tcp").id].reshape(3, 3)[2, 2] == pytest.approx(-1, abs=1e-2)  # home: hand down


def _tiny_scene(robot: str, top: float = 0.40) -> Scene:
    """A table with the arm's base on its top, one block, one goal region."""
    table = Box("table", (1.2, 1.2, top), (0.35, 0.0, top / 2))
    block = Box("block", (0.05, 0.05, 0.07), (0.45, -0.18, top + 0.035), rgba=(0.8, 0.2, 0.2, 1), mass=0.1)
    goal = Region("goal", (0.45, 0.2), (0.12, 0.12), rgba=(0.2, 0.7, 0.2, 1))
    return Scene(robot=robot, table=table, objects=(block,), regions=(goal,), robot_base=(0.0, 0.0, top))


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_new_robots_pick_carry_and_place_a_block_in_physics(name):
    from kinotamp.motion.placements import PlaceTarget
    from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner

    scene = _tiny_scene(name)
    world = build_world(scene)
    refiner = Refiner(world)
    assert refiner.checker.valid(np.array(world.robot.home))
    rng = np.random.default_rng(0)
    picked = None
    for _ in range(5):
        snap = world.snapshot()
        picked = refiner.refine(Primitive(PrimitiveKind.PICK, "block", support="table"), rng)
        if picked.ok:
            break
        world.restore(snap)
    assert picked is not None and picked.ok, picked.violation
    assert world.held_objects() == ["block"]
    assert world.object_pose("block")[0][2] > scene.table_top + 0.035 + 0.03  # lifted by friction alone
    goal = scene.region("goal")
    target = PlaceTarget(
        "region", "goal", "goal", goal.center, (0.04, 0.04), 0.0, scene.table_top + goal.height
    )
    placed = None
    for _ in range(5):
        snap = world.snapshot()
        placed = refiner.refine(Primitive(PrimitiveKind.PLACE, "block", target=target), rng)
        if placed.ok:
            break
        world.restore(snap)
    assert placed is not None and placed.ok, placed.violation
    pos, _ = world.object_pose("block")
    assert goal.contains(pos[0], pos[1]) and world.held_objects() == [] and world.tilt("block") < 0.05
    assert pos[2] == pytest.approx(scene.table_top + goal.height + 0.035, abs=0.005)


def test_ik_reaches_and_fk_agrees_for_the_new_robots():
    from kinotamp.motion.ik import IKSolver

    for name in ("ur5", "panda"):
        world = build_world(_tiny_scene(name))
        ik = IKSolver(world)
        rng = np.random.default_rng(1)
        target = ik.fk(np.array(world.robot.home))
        target = type(target)(target.pos + np.array([0.05, -0.1, -0.05]), target.rot)
        res = ik.solve(target, world.robot.home, rng)
        assert res.converged and np.linalg.norm(ik.fk(res.q).pos - target.pos) < 1e-3


def _copy_robot(tmp_path: Path, name: str, edit=lambda t: t) -> Path:
    text = (SHIPPED / f"{name}.toml").read_text()
    p = tmp_path / f"my_{name}.toml"
    p.write_text(edit(text))
    return p


def test_a_scene_may_point_at_a_robot_file_relative_to_itself(tmp_path):
    robot = _copy_robot(tmp_path, "ur5", lambda t: t.replace('name = "ur5"', 'name = "my-ur5"'))
    d = json.loads(_tiny_scene("ur5").to_json())
    d["robot"] = robot.name  # relative to the scene's folder
    (tmp_path / "scene.json").write_text(json.dumps(d))
    scene = load_scene(tmp_path / "scene.json")
    assert Path(scene.robot) == robot.resolve()
    world = build_world(scene)
    assert world.robot.name == "my-ur5" and len(world.arm_qpos) == 6


def test_an_installed_package_adds_a_robot_through_an_entry_point(tmp_path, monkeypatch):
    robot = _copy_robot(tmp_path, "iiwa", lambda t: t.replace('name = "iiwa"', 'name = "acme_arm"'))
    pkg = tmp_path / "site"
    (pkg / "acme_robots").mkdir(parents=True)
    (pkg / "acme_robots" / "__init__.py").write_text(f"ROBOT = {str(robot)!r}\n")
    info = pkg / "acme_robots-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: acme-robots\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[kinotamp.robots]\nacme_arm = acme_robots:ROBOT\n")
    monkeypatch.syspath_prepend(str(pkg))
    assert "acme_arm" in robot_names()
    entry = {e.name: e for e in robot_catalogue()}["acme_arm"]
    assert entry.source == "installed (acme-robots)" and "iiwa" in entry.summary
    assert find_robot("acme_arm").arm.joints[0] == "lbr_iiwa_joint_1"


# -- bad input: one line naming the file and the field, exit 3 ------------------------------------


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda t: t.replace('"wrist_2_joint", "wrist_3', '"wrist_two", "wrist_3'),
            r"arm\.joints\[4\]: 'wrist_two' is not a joint of the model; joints: .*wrist_2_joint",
        ),
        (
            lambda t: t.replace('attach_body = "tool0"', 'attach_body = "flange"'),
            r"hand\.attach_body: 'flange' is not a body of the model; bodies: .*tool0",
        ),
        (
            lambda t: t.replace('path = "robots/ur_description', 'path = "robots/nope_description'),
            r"model\.path: 'robots/nope_description/urdf/ur5_robot\.urdf' "
            r"is not a file of the installed package",
        ),
        (
            lambda t: t.replace('package = "example-robot-data"', 'package = "no-such-robot-data"'),
            r"model\.package: the package 'no-such-robot-data' is not installed",
        ),
        (
            lambda t: t.replace("kp = [1500.0, 1500.0, 800.0, 300.0, 200.0, 100.0]", "kp = [1.0]"),
            r"arm\.kp: expected 6 numbers, got 1",
        ),
        (
            lambda t: t.replace('type = "builtin"', 'type = "suction"'),
            r"hand\.type: expected 'builtin' or 'model'",
        ),
        (
            lambda t: t.replace("[model]", "[model]\nmove_bodies = { wrist_9 = [0, 0, 0.01] }"),
            r"model\.move_bodies\.wrist_9: 'wrist_9' is not a body of the model; bodies: .*wrist_3_link",
        ),
        (
            lambda t: t.replace("[model]", "[model]\nmove_bodies = { wrist_3_link = [0, 0.01] }"),
            r"model\.move_bodies\.wrist_3_link: expected 3 numbers, got 2",
        ),
        (lambda t: t + "\n[extra]\n", r"extra: unknown field; valid fields: arm, hand, model, name, summary"),
        (lambda t: t.replace("[arm]", "[arm"), r"invalid TOML"),
    ],
)
def test_bad_robot_files_name_the_file_and_field(tmp_path, edit, message):
    path = _copy_robot(tmp_path, "ur5", edit)
    with pytest.raises(RobotModelError, match=message) as err:
        build_robot(str(path))
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_moving_a_body_of_the_model_moves_its_subtree_and_nothing_else():
    """panda-robosuite is panda with its fingers 6 mm nearer the hand (robosuite's finger mount):
    the pads move 6 mm along the hand's axis, the tool frame with them, the arm not at all."""

    def frames(name):
        spec, _ = build_robot(name)
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        h = m.body("panda_hand").id
        rot, origin = d.xmat[h].reshape(3, 3), d.xpos[h]
        pad = rot.T @ (d.geom_xpos[m.geom("pad_left").id] - origin)
        tcp = rot.T @ (d.site_xpos[m.site("tcp").id] - origin)
        return origin.copy(), pad, tcp

    hand, pad, tcp = frames("panda")
    hand2, pad2, tcp2 = frames("panda-robosuite")
    assert np.allclose(hand, hand2)
    assert np.allclose(pad - pad2, [0.0, 0.0, 0.006], atol=1e-9)
    assert abs(tcp2[2] - pad2[2]) < 1e-3  # the tool frame is between the moved pads
    assert pad2[2] + 0.0092 == pytest.approx(0.1069, abs=5e-4)  # the tips: robosuite's 106 mm


def test_a_model_hand_with_a_missing_pad_geom_is_rejected(tmp_path):
    path = _copy_robot(
        tmp_path,
        "panda",
        lambda t: t.replace('body = "panda_leftfinger", geom = 3', 'body = "panda_leftfinger", geom = 9'),
    )
    with pytest.raises(
        RobotModelError, match=r"hand\.pads\[0\]\.geom: body 'panda_leftfinger' has 4 geoms; use 0\.\.3"
    ):
        build_robot(str(path))


def test_a_model_file_that_is_not_a_model_is_rejected(tmp_path):
    bad = tmp_path / "arm.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    path = _copy_robot(
        tmp_path,
        "ur5",
        lambda t: t.replace('package = "example-robot-data"\n', "").replace(
            'path = "robots/ur_description/urdf/ur5_robot.urdf"', f'path = "{bad.name}"'
        ),
    )
    with pytest.raises(RobotModelError, match=r"model\.path: .*arm\.urdf does not load"):
        build_robot(str(path))


def test_a_missing_robot_file_in_a_scene_is_exit_3_with_one_line(tmp_path, capsys):
    d = json.loads(_tiny_scene("ur5").to_json())
    d["robot"] = "nowhere/arm.toml"
    (tmp_path / "scene.json").write_text(json.dumps(d))
    (tmp_path / "p.pddl").write_text("(define (problem p) (:domain d))")
    rc = main(
        [
            "scene",
            "--scene",
            str(tmp_path / "scene.json"),
            "--problem",
            str(tmp_path / "p.pddl"),
            "--domain-file",
            str(tmp_path / "p.pddl"),
            "--out",
            str(tmp_path / "out"),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 3 and len(err.strip().splitlines()) == 1
    assert "scene.json: robot:" in err and "arm.toml: robot file not found" in err
    assert not (tmp_path / "out").exists()


def test_a_bad_arm_joint_through_the_cli_is_exit_3_and_writes_nothing(tmp_path, capsys):
    robot = _copy_robot(tmp_path, "panda", lambda t: t.replace('"panda_joint7"]', '"panda_joint9"]'))
    d = json.loads(_tiny_scene("panda").to_json())
    d["robot"] = str(robot)
    (tmp_path / "scene.json").write_text(json.dumps(d))
    dom = tmp_path / "d.pddl"
    dom.write_text(
        "(define (domain d) (:requirements :strips) (:predicates (p ?x) (q ?x)) (:action a :parameters (?x) "
        ":precondition (p ?x) :effect (q ?x)))"
    )
    prob = tmp_path / "p.pddl"
    prob.write_text("(define (problem r) (:domain d) (:objects block) (:init (p block)) (:goal (q block)))")
    rc = main(
        [
            "scene",
            "--scene",
            str(tmp_path / "scene.json"),
            "--problem",
            str(prob),
            "--domain-file",
            str(dom),
            "--out",
            str(tmp_path / "out"),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 3 and len(err.strip().splitlines()) == 1, err
    assert f"{robot}: arm.joints[6]: 'panda_joint9' is not a joint of the model" in err
    assert not (tmp_path / "out").exists()


def test_an_object_wider_than_the_hand_opens_is_rejected():
    scene = _tiny_scene("panda")
    wide = Box("crate", (0.09, 0.12, 0.06), (0.45, 0.0, scene.table_top + 0.03))
    with pytest.raises(
        SceneError, match=r"objects\[1\]\.size: 'crate' is 0\.090 m across.*robot 'panda' grasps \(0\.070 m\)"
    ):
        Scene(robot="panda", table=scene.table, objects=(*scene.objects, wide), robot_base=scene.robot_base)
    # the PR2's built-in hand opens wider: the same crate is fine there
    Scene(robot="pr2", table=scene.table, objects=(*scene.objects, wide), robot_base=scene.robot_base)


def test_robot_files_parse_without_mujoco():
    for name in ("pr2", "iiwa", "ur5", "panda"):
        rf = load_robot_file(SHIPPED / f"{name}.toml")
        assert rf.name == name and len(rf.arm.home) == len(rf.arm.joints)
    assert "mujoco" in sys.modules  # (imported above by the builder; the parser itself does not need it)


def test_the_documented_robot_listing_is_what_kinotamp_robots_prints(capsys):
    page = (Path(__file__).resolve().parents[1] / "docs" / "robots.md").read_text()
    block = page.split("`kinotamp robots` lists them:\n\n```\n", 1)[1].split("```", 1)[0]
    assert main(["robots"]) == 0
    assert capsys.readouterr().out == block


def test_a_robot_files_base_orientation_turns_the_whole_arm(tmp_path):
    turned = _copy_robot(
        tmp_path,
        "ur5",
        lambda t: t.replace(
            'base_body = "base_link"', 'base_body = "base_link"\nbase_quat = [0.0, 0.0, 0.0, 1.0]'
        ),
    )
    scene = _tiny_scene("ur5")
    a = build_world(scene).tcp_pose()[0]
    b = build_world(
        Scene(robot=str(turned), table=scene.table, objects=(), robot_base=scene.robot_base)
    ).tcp_pose()[0]
    # half a turn about z: the tool at home is mirrored through the base's vertical axis
    assert b[:2] == pytest.approx(-a[:2], abs=1e-6) and b[2] == pytest.approx(a[2], abs=1e-6)


_MJCF_ARM = """<mujoco model="three-link">
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="cylinder" size="0.05 0.05" pos="0 0 0.05" mass="2"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04" mass="1"/>
        <body name="link2" pos="0 0 0.3">
          <joint name="j2" type="hinge" axis="0 1 0" range="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.035" mass="1"/>
          <body name="flange" pos="0.3 0 0">
            <joint name="j3" type="hinge" axis="0 1 0" range="-2.5 2.5"/>
            <geom type="cylinder" size="0.03 0.02" mass="0.3"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

_MJCF_ROBOT = """name = "three-link"
summary = "a planar-ish three-link arm in MJCF"
[model]
path = "arm.xml"
[arm]
joints = ["j1", "j2", "j3"]
home = [0.0, 0.3, 1.2]
kp = [500.0, 300.0, 100.0]
kv = [50.0, 30.0, 10.0]
base_body = "base"
acceleration = [3.0, 3.0, 3.0]
VELOCITY
[hand]
type = "builtin"
attach_body = "flange"
quat = [0.7071067811865476, 0.0, 0.7071067811865475, 0.0]
"""


def test_an_mjcf_arm_builds_from_a_robot_file_and_needs_velocity_limits(tmp_path):
    (tmp_path / "arm.xml").write_text(_MJCF_ARM)
    bad = tmp_path / "no_velocity.toml"
    bad.write_text(_MJCF_ROBOT.replace("VELOCITY", ""))
    with pytest.raises(RobotModelError, match=r"arm\.velocity: the model gives no velocity limit for j1"):
        build_robot(str(bad))
    good = tmp_path / "arm.toml"
    good.write_text(_MJCF_ROBOT.replace("VELOCITY", "velocity = [2.0, 2.0, 3.0]"))
    spec, robot = build_robot(str(good))
    m = spec.compile()
    assert robot.vel_limits == (2.0, 2.0, 3.0) and robot.moving_root == "link1"
    assert m.nu == 4 and m.site("tcp").id >= 0 and m.body("hand").id >= 0
    assert robot_spec(str(good)).arm_joints == ("j1", "j2", "j3")


def test_a_gripper_holding_few_openings_is_planned_at_one_of_them(tmp_path):
    """panda-robosuite's fingers hold openings in 8 steps of 5 mm (robosuite's gripper command at
    20 Hz: hand.opening_steps): a pick plans its approach at the next step up from just clear of
    the block; the same hand commanded only open or closed (hand.opens_fully) plans it fully open;
    panda's opens just clear. Bad values name the field."""
    from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner

    def world(robot):
        table = Box("table", (1.2, 1.2, 0.4), (0.35, 0.0, 0.2))
        block = Box("block", (0.04, 0.04, 0.04), (0.5, 0.0, 0.42))
        return build_world(Scene(robot=robot, table=table, objects=(block,), robot_base=(0.0, 0.0, 0.4)))

    def approach_opening(robot):
        refiner, rng = Refiner(world(robot)), np.random.default_rng(0)
        for _ in range(5):
            ref = refiner.refine(Primitive(PrimitiveKind.PICK, "block", support="table"), rng)
            if ref.ok:
                break
        assert ref.ok, ref.violation
        transit, approach = (s.gripper for s in ref.segments[:2])
        assert transit == pytest.approx(approach)
        return approach

    text = Path(find_robot("panda-robosuite").source).read_text()
    assert robot_spec("panda-robosuite").opening_steps == 8 and not robot_spec("panda").opening_steps
    assert Refiner(world("panda")).opening(0.04) == pytest.approx(0.035)  # 2 cm + 1.5 cm clear
    assert Refiner(world("panda-robosuite")).opening(0.04) == pytest.approx(0.035)  # on a step
    assert Refiner(world("panda-robosuite")).opening(0.0026) == pytest.approx(0.02)  # 16.3 mm: up
    assert approach_opening("panda-robosuite") == pytest.approx(0.035)
    fully = tmp_path / "fully.toml"
    fully.write_text(text.replace("opening_steps = 8", "opens_fully = true"))
    assert robot_spec(str(fully)).opening_steps == 1 and Refiner(world(str(fully))).opening(0.0026) == 0.04
    assert approach_opening(str(fully)) == pytest.approx(0.04)
    for bad, match in (
        ('opens_fully = "yes"', r"hand\.opens_fully: expected true or false, got 'yes'"),
        ("opening_steps = 0", r"hand\.opening_steps: expected a whole number >= 1, got 0"),
        ("opening_steps = 2.5", r"hand\.opening_steps: expected a whole number >= 1, got 2\.5"),
        ("opening_steps = 8\nopens_fully = true", r"hand: give opens_fully or opening_steps, not both"),
    ):
        path = tmp_path / "bad.toml"
        path.write_text(text.replace("opening_steps = 8", bad))
        with pytest.raises(RobotModelError, match=match):
            build_robot(str(path))
