"""Objects and fixtures as data: cylinders, meshes, walled containers and shelves, their grasps."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from kinotamp.cli import main
from kinotamp.errors import SceneError
from kinotamp.geometry import Pose
from kinotamp.motion.collision import CollisionChecker
from kinotamp.motion.grasps import sample_grasp
from kinotamp.motion.placements import container_target, shelf_target, table_area
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.world import Box, Scene, build_world, load_scene
from kinotamp.world.scene import Container, Shelf

TOP = 0.40


def _prism(path: Path, radius: float = 0.025, height: float = 0.07, sides: int = 8) -> Path:
    """An OBJ file of an upright prism whose base sits at z=0 (its origin is not its centre)."""
    verts = [
        (radius * math.cos(2 * math.pi * k / sides), radius * math.sin(2 * math.pi * k / sides), z)
        for z in (0.0, height)
        for k in range(sides)
    ]
    faces = [(i + 1, (i + 1) % sides + 1, (i + 1) % sides + 1 + sides, i + 1 + sides) for i in range(sides)]
    faces += [tuple(range(sides, 0, -1)), tuple(range(sides + 1, 2 * sides + 1))]
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in verts) + "".join(
        "f " + " ".join(map(str, f)) + "\n" for f in faces
    )
    path.write_text(text)
    return path


def _scene(objects, robot="ur5", **kw) -> Scene:
    table = Box("table", (1.2, 1.2, TOP), (0.35, 0.0, TOP / 2))
    return Scene(robot=robot, table=table, objects=tuple(objects), robot_base=(0.0, 0.0, TOP), **kw)


BIN = Container("bin", (0.45, 0.22), (0.2, 0.16, 0.08))
SHELF = Shelf("shelf", (0.0, -0.5), (0.3, 0.2, 0.3), levels=2, back="-y")


def _mesh_object(tmp_path: Path, pos=(0.45, -0.2)) -> Box:
    d = json.loads(_scene([], containers=(BIN,), shelves=(SHELF,)).to_json())
    d["objects"] = [
        {"name": "prism", "shape": "mesh", "mesh": "prism.obj", "pos": [pos[0], pos[1], TOP + 0.035]}
    ]
    _prism(tmp_path / "prism.obj")
    (tmp_path / "scene.json").write_text(json.dumps(d))
    return load_scene(tmp_path / "scene.json").objects[0]


def test_a_scene_with_every_kind_of_object_and_fixture_round_trips_through_json(tmp_path):
    prism = _mesh_object(tmp_path)
    can = Box("can", (0.06, 0.06, 0.12), (0.3, -0.1, TOP + 0.06), shape="cylinder", mass=0.2, friction=0.8)
    scene = _scene([can, prism], containers=(BIN,), shelves=(SHELF,))
    again = Scene.from_dict(json.loads(scene.to_json()), source=str(tmp_path / "scene.json"))
    assert again == scene
    assert prism.size == pytest.approx((0.05, 0.05, 0.07))
    assert {p.name for p in scene.fixture_parts()} >= {
        "bin_floor",
        "bin_wall_n",
        "shelf_board_2",
        "shelf_back",
    }
    # a box-only scene's JSON has no shape, container or shelf fields (it reads as it always did)
    plain = json.loads(_scene([Box("b", (0.05, 0.05, 0.05), (0.4, 0.0, TOP + 0.025))]).to_json())
    assert "containers" not in plain and "shape" not in plain["objects"][0]


def test_a_mesh_object_is_centred_on_its_bounding_box_and_rests_on_the_table(tmp_path):
    prism = _mesh_object(tmp_path)
    world = build_world(_scene([prism]))
    m, d = world.model, world.data
    g = world.object_geom["prism"]
    k = int(m.geom_dataid[g])
    verts = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
    world_v = d.geom_xpos[g] + verts @ d.geom_xmat[g].reshape(3, 3).T
    lo, hi = world_v.min(axis=0), world_v.max(axis=0)
    assert (lo + hi) / 2 == pytest.approx(prism.pos, abs=1e-6)
    assert hi - lo == pytest.approx(prism.size, abs=1e-6)
    world.simulate(1.0)
    pos, _ = world.object_pose("prism")
    assert np.linalg.norm(pos - prism.pos) < 2e-3 and world.tilt("prism") < 0.01


def test_cylinders_and_objects_in_a_bin_stand_still_in_physics():
    can = Box("can", (0.06, 0.06, 0.12), (0.3, -0.1, TOP + 0.06), shape="cylinder", mass=0.2)
    inside = Box("cube", (0.05, 0.05, 0.05), (0.45, 0.22, TOP + 0.01 + 0.025), mass=0.1)
    world = build_world(_scene([can, inside], containers=(BIN,)))
    assert world.model.geom_type[world.object_geom["can"]] == mujoco.mjtGeom.mjGEOM_CYLINDER
    world.simulate(1.0)
    for o in (can, inside):
        pos, _ = world.object_pose(o.name)
        assert np.linalg.norm(pos - o.pos) < 2e-3 and world.tilt(o.name) < 0.01


def test_the_collision_checker_sees_container_walls_and_shelf_boards():
    cube = Box("cube", (0.05, 0.05, 0.05), (0.3, -0.1, TOP + 0.025))
    world = build_world(_scene([cube], containers=(BIN,), shelves=(SHELF,)))
    checker = CollisionChecker(world)
    rot = np.eye(3)
    on_wall = Pose(np.array([0.45, 0.22 + 0.08, TOP + 0.05]), rot)
    hit = checker.object_contact("cube", on_wall)
    assert hit is not None and hit.b == "bin_wall_n"
    inside = Pose(np.array([0.45, 0.22, TOP + 0.01 + 0.026]), rot)
    assert checker.object_contact("cube", inside, allow=("bin_floor",)) is None
    in_board = Pose(np.array([0.0, -0.5, TOP + 0.15]), rot)
    assert checker.object_contact("cube", in_board).b == "shelf_board_1"


def test_an_object_overlapping_a_container_wall_is_refused():
    cube = Box("cube", (0.05, 0.05, 0.05), (0.45, 0.30, TOP + 0.01 + 0.025))
    with pytest.raises(SceneError, match=r"'cube' and 'bin_wall_n' overlap"):
        _scene([cube], containers=(BIN,))


def test_container_and_shelf_areas_are_their_free_floors():
    a = BIN.area(TOP)
    assert a.support == "bin_floor" and a.top == pytest.approx(TOP + 0.01)
    assert a.half == pytest.approx((0.09, 0.07))
    s1, s2 = SHELF.area(TOP, 1), SHELF.area(TOP, 2)
    assert (
        s1.support == "shelf_board_1"
        and s1.top == pytest.approx(TOP + 0.15)
        and s2.top == pytest.approx(TOP + 0.3)
    )
    assert SHELF.area(TOP, 0).support == "table"
    with pytest.raises(SceneError, match="level 3 does not exist; use 0..2"):
        SHELF.area(TOP, 3)


# -- grasps ------------------------------------------------------------------------------------


def test_cylinder_top_grasps_take_any_roll_and_close_across_the_diameter():
    rng = np.random.default_rng(0)
    pose = Pose(np.array([0.4, 0.0, 0.5]), np.eye(3))
    grasps = [
        sample_grasp("c", pose, (0.06, 0.06, 0.12), rng, 0.1, "top", shape="cylinder") for _ in range(200)
    ]
    assert all(g is not None and g.width == pytest.approx(0.06) for g in grasps)
    assert all(g.tcp.rot[:, 2] == pytest.approx([0, 0, -1]) for g in grasps)
    rolls = np.array([math.atan2(g.tcp.rot[1, 1], g.tcp.rot[0, 1]) for g in grasps])
    # not four face-aligned rolls but a spread over the circle
    assert len(np.unique(np.round(rolls, 2))) > 100 and np.ptp(rolls) > 5.5
    assert sample_grasp("c", pose, (0.12, 0.12, 0.1), rng, 0.1, "top", shape="cylinder") is None


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_side_grasps_come_in_horizontally_at_mid_height_with_the_hand_upright(shape):
    rng = np.random.default_rng(1)
    pose = Pose(np.array([0.4, 0.0, 0.5]), np.eye(3))
    for _ in range(50):
        g = sample_grasp("o", pose, (0.05, 0.05, 0.16), rng, 0.1, "side", shape=shape)
        assert g is not None
        assert abs(g.tcp.rot[2, 2]) < 1e-9 and g.tcp.rot[:, 0] == pytest.approx(
            [0, 0, 1]
        )  # approach level, x up
        assert abs(g.tcp.pos[2] - 0.5) <= 0.005 + 1e-9  # at mid-height, within the jitter
        assert np.linalg.norm(g.pregrasp.pos[:2] - pose.pos[:2]) > np.linalg.norm(
            g.tcp.pos[:2] - pose.pos[:2]
        )


def test_an_unknown_grasp_shape_is_an_error():
    with pytest.raises(ValueError, match="unknown shape 'sphere'; valid: box, cylinder, mesh"):
        sample_grasp(
            "o",
            Pose(np.zeros(3), np.eye(3)),
            (0.05, 0.05, 0.05),
            np.random.default_rng(0),
            0.1,
            shape="sphere",
        )


# -- pick and place in physics -------------------------------------------------------------------


def _pick_place(world, obj, target, approach="top"):
    refiner = Refiner(world)
    rng = np.random.default_rng(0)
    for _ in range(5):
        snap = world.snapshot()
        ref = refiner.refine(Primitive(PrimitiveKind.PICK, obj, support="table", approaches=(approach,)), rng)
        if ref.ok:
            break
        world.restore(snap)
    assert ref.ok, ref.violation
    assert world.held_objects() == [obj]
    for _ in range(5):
        snap = world.snapshot()
        ref = refiner.refine(Primitive(PrimitiveKind.PLACE, obj, target=target), rng)
        if ref.ok:
            break
        world.restore(snap)
    assert ref.ok, ref.violation
    assert world.held_objects() == [] and world.tilt(obj) < 0.05
    return world.object_pose(obj)[0]


def test_ur5_puts_a_cylinder_into_a_walled_bin():
    can = Box("can", (0.05, 0.05, 0.08), (0.45, -0.2, TOP + 0.04), shape="cylinder", mass=0.1)
    world = build_world(_scene([can], containers=(BIN,)))
    pos = _pick_place(world, "can", container_target(world, "bin"))
    assert BIN.contains(pos[0], pos[1], margin=0.025) and pos[2] == pytest.approx(
        TOP + 0.01 + 0.04, abs=0.005
    )


def test_panda_side_grasps_a_tall_box_and_stands_it_up_elsewhere():
    tall = Box("tall", (0.05, 0.05, 0.16), (0.45, -0.2, TOP + 0.08), mass=0.1)
    world = build_world(_scene([tall], robot="panda"))
    pos = _pick_place(world, "tall", table_area(world, (0.55, 0.02), (0.05, 0.05)), approach="side")
    assert (
        abs(pos[0] - 0.55) <= 0.05
        and abs(pos[1] - 0.02) <= 0.05
        and pos[2] == pytest.approx(TOP + 0.08, abs=0.005)
    )


def test_ur5_puts_a_mesh_object_on_a_shelf_top(tmp_path):
    prism = _mesh_object(tmp_path)
    world = build_world(_scene([prism], shelves=(SHELF,)))
    pos = _pick_place(world, "prism", shelf_target(world, "shelf", 2))
    area = SHELF.area(TOP, 2)
    assert abs(pos[0] - area.center[0]) <= area.half[0] and abs(pos[1] - area.center[1]) <= area.half[1]
    assert pos[2] == pytest.approx(TOP + 0.3 + 0.035, abs=0.005)


# -- bad input -----------------------------------------------------------------------------------


def _scene_file(tmp_path: Path, edit) -> Path:
    d = json.loads(_scene([Box("cube", (0.05, 0.05, 0.05), (0.3, -0.1, TOP + 0.025))]).to_json())
    edit(d)
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda d: d["objects"][0].update(shape="mesh", mesh="gone.stl"),
            r"objects\[0\]\.mesh: mesh file '.*gone\.stl' not found",
        ),
        (
            lambda d: d["objects"][0].update(shape="mesh", mesh="junk.stl"),
            r"objects\[0\]\.mesh: mesh file '.*junk\.stl' has no volume",
        ),
        (
            lambda d: d["objects"][0].update(shape="mesh", mesh="scene.json"),
            r"objects\[0\]\.mesh: '.*scene\.json' is not a mesh file; "
            r"use an OBJ \(\.obj\) or STL \(\.stl\) file",
        ),
        (
            lambda d: d["objects"][0].update(shape="mesh", mesh="."),
            r"objects\[0\]\.mesh: '.*' is not a mesh file",
        ),
        (
            lambda d: d["objects"][0].update(shape="sphere"),
            r"objects\[0\]\.shape: expected one of box, cylinder, mesh",
        ),
        (
            lambda d: d["objects"][0].update(shape="cylinder", size=[0.05, 0.04, 0.1]),
            r"objects\[0\]\.size: a cylinder's size is \[diameter, diameter, height\]",
        ),
        (
            lambda d: d["objects"][0].update(mesh="x.obj"),
            r"objects\[0\]\.mesh: only an object with shape 'mesh'",
        ),
        (
            lambda d: d.update(containers=[{"name": "bin", "center": [0.45, 0.2]}]),
            r"containers\[0\]: missing field 'size'",
        ),
        (
            lambda d: d.update(
                containers=[{"name": "bin", "center": [0.45, 0.2], "size": [0.2, 0.2, 0.1], "lid": 1}]
            ),
            r"containers\[0\]: unknown field 'lid'",
        ),
        (
            lambda d: d.update(
                shelves=[{"name": "s", "center": [0, -0.5], "size": [0.3, 0.2, 0.3], "levels": 0}]
            ),
            r"shelves\[0\]\.levels: expected a whole number of at least 1",
        ),
        (
            lambda d: d.update(
                shelves=[{"name": "s", "center": [0, -0.5], "size": [0.3, 0.2, 0.3], "back": "up"}]
            ),
            r"shelves\[0\]\.back: expected '\+x', '-x', '\+y' or '-y'",
        ),
        (
            lambda d: d["objects"][0].update(size=[0.2, 0.2, 0.05], pos=[0.4, 0.0, TOP + 0.025]),
            r"objects\[0\]\.size: 'cube' is 0\.200 m across.*robot 'ur5' grasps \(0\.100 m\)",
        ),
    ],
)
def test_bad_objects_and_fixtures_name_the_file_and_field(tmp_path, edit, message):
    (tmp_path / "junk.stl").write_bytes(b"solid nothing\nendsolid\n")
    path = _scene_file(tmp_path, edit)
    with pytest.raises(SceneError, match=message) as err:
        load_scene(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_a_missing_mesh_through_the_cli_is_exit_3_with_one_line(tmp_path, capsys):
    path = _scene_file(tmp_path, lambda d: d["objects"][0].update(shape="mesh", mesh="meshes/mug.obj"))
    (tmp_path / "p.pddl").write_text("(define (problem p) (:domain d) (:objects cube))")
    rc = main(
        [
            "scene",
            "--scene",
            str(path),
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
    assert "objects[0].mesh: mesh file" in err and "mug.obj' not found" in err
    assert not (tmp_path / "out").exists()
