"""Objects of several convex parts (an OBJ file of ``o`` groups): one geom a part in the world, a
bowl too wide for the hand held by its rim, put down upright."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from kinotamp.errors import SceneError
from kinotamp.geometry import Pose
from kinotamp.motion.grasps import sample_grasp
from kinotamp.motion.placements import level_hand, table_area
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.world import Box, Scene, build_world
from kinotamp.world.meshes import mesh_parts, thinnest_top_part

TOP = 0.40
TILT = math.radians(20.0)  # the bowl's walls lean out by this


def _box_corners(centre, half, rot) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return np.asarray(centre) + (signs * half) @ np.asarray(rot).T


def _bowl(
    path: Path, radius: float = 0.05, height: float = 0.05, walls: int = 16, groups: bool = True
) -> Path:
    """An OBJ file of a bowl: a floor slab and ``walls`` boxes 3 mm thick leaning out by TILT, each
    its own ``o`` group (or all one hull, ``groups=False``); its bottom at z = 0."""
    parts = [_box_corners((0.0, 0.0, 0.002), (0.03, 0.03, 0.002), np.eye(3))]
    length = (height - 0.004) / math.cos(TILT)
    for k in range(walls):
        a = 2 * math.pi * k / walls
        out = np.array([math.cos(a), math.sin(a), 0.0])
        along = np.array([-math.sin(a), math.cos(a), 0.0])
        up = math.cos(TILT) * np.array([0.0, 0.0, 1.0]) + math.sin(TILT) * out  # the wall's slope
        thick = np.cross(along, up)  # outward, square to the wall
        base = (radius - 0.5 * length * math.sin(TILT)) * out
        centre = base + np.array([0.0, 0.0, 0.004 + 0.5 * height - 0.002])
        rot = np.stack([thick, along, up], axis=1)
        parts.append(_box_corners(centre, (0.0015, math.pi * radius / walls, length / 2), rot))
    rows = []
    for i, p in enumerate(parts):
        if groups:
            rows.append(f"o part{i}\n")
        rows += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in p]
    path.write_text("".join(rows))
    return path


def _scene(objects, robot="panda") -> Scene:
    table = Box("table", (1.2, 1.2, TOP), (0.35, 0.0, TOP / 2))
    return Scene(robot=robot, table=table, objects=tuple(objects), robot_base=(0.0, 0.0, TOP))


def _bowl_object(tmp_path: Path, groups: bool = True, pos=(0.5, -0.1)) -> Box:
    f = _bowl(tmp_path / "bowl.obj", groups=groups)
    v = np.concatenate(mesh_parts(f))
    size = tuple(float(x) for x in np.ptp(v, axis=0))
    return Box("bowl", size, (pos[0], pos[1], TOP + size[2] / 2), mass=0.05, shape="mesh", mesh=str(f))


def _refined(world, refiner: Refiner, primitive: Primitive, rng: np.random.Generator):
    """The primitive refined and run, tried again from the same state up to 5 times."""
    for _ in range(5):
        snap = world.snapshot()
        ref = refiner.refine(primitive, rng)
        if ref.ok:
            break
        world.restore(snap)
    return ref


def test_an_obj_file_of_groups_is_an_object_of_one_geom_a_part(tmp_path):
    bowl = _bowl_object(tmp_path)
    assert len(mesh_parts(bowl.mesh)) == 17
    world = build_world(_scene([bowl]))
    geoms = world.object_geoms["bowl"]
    assert len(geoms) == 17 and world.object_geom["bowl"] == geoms[0]
    assert float(world.model.body_mass[world.object_body["bowl"]]) == pytest.approx(0.05)
    assert len(world.object_parts("bowl")) == 17
    world.step(200)
    pos, _ = world.object_pose("bowl")
    assert pos[2] == pytest.approx(TOP + bowl.size[2] / 2, abs=0.002) and world.tilt("bowl") < 0.01


def test_a_bowl_wider_than_the_hand_is_refused_as_one_hull_and_held_by_a_part(tmp_path):
    whole = _bowl_object(tmp_path, groups=False)
    with pytest.raises(SceneError, match=r"objects\[0\]\.size: 'bowl' is 0\.10\d m across.*convex parts"):
        _scene([whole])
    bowl = _bowl_object(tmp_path)
    assert thinnest_top_part(mesh_parts(bowl.mesh)) < 0.02
    assert _scene([bowl]).objects[0].name == "bowl"


def test_a_rim_grasp_closes_square_across_a_leaning_wall(tmp_path):
    """Most rim grasps close square across the wall, leaning with it; the share PART_LESS_TILT
    leans by a random part of the wall's slope (the hand's outer end higher), never more."""
    bowl = _bowl_object(tmp_path)
    world = build_world(_scene([bowl]))
    pose = Pose.from_pos_quat(*world.object_pose("bowl"))
    rng = np.random.default_rng(3)
    square = less = 0
    for _ in range(40):
        g = sample_grasp("bowl", pose, bowl.size, rng, 0.07, parts=world.object_parts("bowl"))
        assert g is not None
        y = g.tcp.rot[:, 1]  # the closing axis
        lean = math.asin(abs(y[2]))
        assert lean < TILT + math.radians(4)
        if abs(lean - TILT) < math.radians(4):
            square += 1
            assert g.width < 0.008  # the wall's 3 mm (and the step of the tilt search)
        else:
            less += 1
        rim = math.hypot(*(g.tcp.pos[:2] - pose.pos[:2]))
        assert 0.035 < rim < 0.055  # at the wall, not across the bowl
    assert square >= 20 and less >= 4
    assert sample_grasp("bowl", pose, bowl.size, rng, 0.07) is None  # without its parts: too wide


def test_a_rim_grasp_holds_the_wall_from_just_under_the_rim(tmp_path):
    """With the hand's measurements, a part grasp puts the pads' top edge PAD_BELOW_PART under
    the part's top (the hand as high as it can stand), shallower than a box's top grasp."""
    from kinotamp.motion.grasps import PAD_BELOW_PART, TOP_DEPTH, HandFit

    bowl = _bowl_object(tmp_path)
    world = build_world(_scene([bowl]))
    pose = Pose.from_pos_quat(*world.object_pose("bowl"))
    parts = world.object_parts("bowl")
    hand = HandFit(pad_reach=0.0096, pad_back=-0.0094, pad_half_x=0.01, hand_half_x=0.03)
    rng = np.random.default_rng(4)
    for _ in range(10):
        g = sample_grasp("bowl", pose, bowl.size, rng, 0.07, hand=hand, parts=parts)
        z = g.obj_T_tcp.rot[:, 2]  # the approach, in the bowl's frame
        near = [p for p in parts if np.linalg.norm(p.mean(axis=0)[:2] - g.obj_T_tcp.pos[:2]) < 0.012]
        top = min(float(((p - g.obj_T_tcp.pos) @ z).min()) for p in near)  # the wall's top, ahead
        assert -top == pytest.approx(PAD_BELOW_PART - hand.pad_back, abs=1e-3)
        assert -top < TOP_DEPTH - 0.005


def test_what_an_object_stands_on_is_what_its_lift_may_leave(tmp_path):
    """World.resting_under: a bowl on a 1 cm plate stands on the plate, not the table under it;
    a block beside it on the table; the robot's hand is never counted."""
    plate = Box("plate", (0.2, 0.2, 0.01), (0.5, -0.1, TOP + 0.005))
    bowl = _bowl_object(tmp_path)
    bowl = Box(
        bowl.name,
        bowl.size,
        (0.5, -0.1, TOP + 0.01 + bowl.size[2] / 2),
        mass=0.05,
        shape="mesh",
        mesh=bowl.mesh,
    )
    block = Box("block", (0.04, 0.04, 0.04), (0.5, 0.2, TOP + 0.02))
    world = build_world(
        Scene(
            robot="panda",
            table=Box("table", (1.2, 1.2, TOP), (0.35, 0.0, TOP / 2)),
            objects=(bowl, block),
            fixtures=(plate,),
            robot_base=(0.0, 0.0, TOP),
        )
    )
    assert world.resting_under("bowl") == ["plate"]
    assert world.resting_under("block") == ["table"]


def test_a_hand_holding_its_object_tilted_is_turned_to_stand_it_upright():
    down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    c, s = math.cos(0.35), math.sin(0.35)
    tilted = Pose(np.zeros(3), down.T @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]))
    hand = level_hand(down, tilted)
    assert (hand @ tilted.rot)[2, 2] == pytest.approx(1.0)  # the object's z axis is the world's
    slight = Pose(np.zeros(3), down.T @ np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -0.05], [0.0, 0.05, 1.0]]))
    assert np.array_equal(level_hand(down, slight), down)  # a small tilt is left to settle


def test_a_panda_lifts_a_bowl_by_its_rim_and_puts_it_down_upright(tmp_path):
    bowl = _bowl_object(tmp_path)
    world = build_world(_scene([bowl]))
    refiner = Refiner(world)
    rng = np.random.default_rng(0)
    ref = _refined(world, refiner, Primitive(PrimitiveKind.PICK, "bowl", support="table"), rng)
    assert ref.ok, ref.violation
    assert world.held_objects() == ["bowl"] and world.tilt("bowl") < 0.1
    assert world.object_pose("bowl")[0][2] > TOP + bowl.size[2] / 2 + 0.03  # lifted
    target = table_area(world, (0.45, 0.15), (0.1, 0.1))
    ref = _refined(world, refiner, Primitive(PrimitiveKind.PLACE, "bowl", target=target), rng)
    assert ref.ok, ref.violation
    pos, _ = world.object_pose("bowl")
    assert world.held_objects() == [] and world.tilt("bowl") < 0.05
    assert abs(pos[0] - 0.45) <= 0.1 and abs(pos[1] - 0.15) <= 0.1


def test_turned_boxes_overlap_only_where_their_footprints_do():
    """Footprints compared on the edge directions of both (separating axes): a thin panel turned
    by 65 degrees beside a box does not touch it, though their axis-aligned bounds overlap; two
    boxes squared with the world compare as before."""
    from kinotamp.world.scene.layout import overlap_xy, penetration
    from kinotamp.world.scene.parts import yaw_quat

    panel = Box("panel", (0.005, 0.2, 0.1), (0.0, 0.0, 0.05), yaw_quat(math.radians(65)))
    n = (math.cos(math.radians(65)), math.sin(math.radians(65)))  # square to the panel
    beside = Box("beside", (0.06, 0.06, 0.1), (0.06 * n[0], 0.06 * n[1], 0.05))
    assert penetration(panel, beside) < 0
    fx, fy = panel.footprint()  # its bounds squared with the world reach over the box
    assert fx > beside.pos[0] - 0.03 and fy > beside.pos[1] - 0.03
    a = Box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = Box("b", (0.1, 0.1, 0.1), (0.08, 0.03, 0.05))
    assert overlap_xy(a, b) == pytest.approx(0.02)


def test_a_region_slab_may_be_thin_with_room_under_it(tmp_path):
    from kinotamp.world.scene import Region

    ledge = Region("ledge", (0.6, 0.3), (0.1, 0.1), height=0.2, thickness=0.01)
    world = build_world(
        Scene(
            robot="panda",
            table=Box("table", (1.2, 1.2, TOP), (0.35, 0.0, TOP / 2)),
            objects=(),
            regions=(ledge,),
            robot_base=(0.0, 0.0, TOP),
        )
    )
    g = world.model.geom("ledge").id
    assert world.model.geom_size[g][2] == pytest.approx(0.005)
    assert world.data.geom_xpos[g][2] == pytest.approx(TOP + 0.195)
    doc = world.scene.to_dict()
    assert doc["regions"][0]["thickness"] == 0.01
    assert Scene.from_dict(doc).regions[0] == ledge
    with pytest.raises(SceneError, match=r"regions\[0\]\.thickness: must be 0"):
        Scene.from_dict({**doc, "regions": [{**doc["regions"][0], "thickness": -0.01}]})


def test_a_rim_grasp_turns_the_hand_little_from_where_it_points(tmp_path):
    """Given the heading the hand's x axis has now, rim grasps are drawn among the parts it turns
    least to, the pads the way round that turns it least: within a quarter turn of it; a share
    ANY_PART of them among all the parts (a bowl in a drawer may be held only from one side)."""
    bowl = _bowl_object(tmp_path)
    world = build_world(_scene([bowl]))
    pose = Pose.from_pos_quat(*world.object_pose("bowl"))
    rng = np.random.default_rng(5)
    parts = world.object_parts("bowl")
    for toward in (0.0, 1.0, -2.5):
        near = 0
        for _ in range(40):
            g = sample_grasp("bowl", pose, bowl.size, rng, 0.07, parts=parts, toward=toward)
            x = g.obj_T_tcp.rot[:, 0]
            off = (math.atan2(x[1], x[0]) - toward + math.pi) % (2 * math.pi) - math.pi
            near += abs(off) < math.radians(50)
        assert 20 <= near <= 36  # about half and a share of the other half; never all


def test_round_things_whose_boxes_overlap_at_the_corners_stand_side_by_side(tmp_path):
    """A bowl and a can set diagonally so that their bounding boxes overlap by a centimetre but
    their round footprints are apart: a valid scene; pushed together, they overlap."""
    bowl = _bowl_object(tmp_path, pos=(0.5, -0.1))
    d = 0.055 + 0.03 + 0.004  # the bowl's radius, the can's, 4 mm between them
    at = (0.5 + d / math.sqrt(2), -0.1 + d / math.sqrt(2))
    can = Box("can", (0.06, 0.06, 0.1), (at[0], at[1], TOP + 0.05), shape="cylinder")
    assert _scene([bowl, can]).objects[1].name == "can"
    close = Box("can", (0.06, 0.06, 0.1), (0.5 + 0.07, -0.1, TOP + 0.05), shape="cylinder")
    with pytest.raises(SceneError, match="'bowl' and 'can' overlap"):
        _scene([bowl, close])


def test_an_object_partly_under_a_slab_is_lifted_up_and_out_from_under_it(monkeypatch):
    """A block whose far edge stands 4 mm under a slab 5 mm above its top: lifted straight back
    along the approach it would strike the slab, so the pick lifts it up and away from the slab
    (motion/refine/pick.LIFT_AWAY); with no such lift every grasp is refused, naming the slab."""
    import kinotamp.motion.refine.pick as pick

    block = Box("block", (0.04, 0.04, 0.06), (0.5, 0.0, TOP + 0.03), mass=0.05)
    slab = Box("slab", (0.2, 0.3, 0.005), (0.5 + 0.02 - 0.004 + 0.1, 0.0, TOP + 0.06 + 0.0075))

    def pick_block():
        world = build_world(dataclasses.replace(_scene([block]), fixtures=(slab,)))
        ref = _refined(
            world,
            Refiner(world),
            Primitive(PrimitiveKind.PICK, "block", support="table"),
            np.random.default_rng(0),
        )
        return world, ref

    world, ref = pick_block()
    assert ref.ok, ref.violation
    pos, _ = world.object_pose("block")
    assert pos[0] < 0.5 - 0.03 and pos[2] > TOP + 0.03 + 0.05  # up, and out from under the slab
    monkeypatch.setattr(pick, "LIFT_AWAY", ())
    _, ref = pick_block()
    assert not ref.ok and "slab" in ref.violation.objects
