"""The motion layer: IK, collision checking, RRT-Connect, timing, refinement and execution."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for
from kinotamp.geometry import Pose, rotation_angle
from kinotamp.model.violations import ViolationKind
from kinotamp.motion.collision import CollisionChecker
from kinotamp.motion.ik import POS_TOL, ROT_TOL, IKSolver
from kinotamp.motion.placements import PlaceTarget, sample_placement, table_area
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.motion.rrt import RRTQuery, plan_path
from kinotamp.motion.timing import time_parameterise
from kinotamp.world import Box, build_world
from kinotamp.world.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


def _world(domain, n=3, seed=0):
    return build_world(build_scene_for(domain, DOMAINS[domain].generate(n, seed)))


@pytest.fixture(scope="module", params=["blocksworld", "kitchen"])
def world(request):
    return _world(request.param)


def test_fk_of_ik_is_within_tolerance(world):
    ik = IKSolver(world)
    rng = np.random.default_rng(0)
    solved = 0
    for _ in range(30):
        target = ik.fk(rng.uniform(world.arm_limits[:, 0], world.arm_limits[:, 1]))
        r = ik.solve(target, world.robot.home, rng)
        if not r.converged:
            continue
        solved += 1
        got = ik.fk(r.q)
        assert np.linalg.norm(got.pos - target.pos) < POS_TOL
        assert rotation_angle(got.rot, target.rot) < ROT_TOL
        assert np.all(r.q >= world.arm_limits[:, 0] - 1e-6) and np.all(r.q <= world.arm_limits[:, 1] + 1e-6)
    assert solved >= 25


def test_ik_reports_an_unreachable_pose():
    world = _world("kitchen")
    r = IKSolver(world).solve(Pose([3.0, 0.0, 0.5], np.eye(3)), world.robot.home, np.random.default_rng(0))
    assert not r.converged and r.pos_error > 1.0


def test_checker_sees_the_table_and_leaves_the_world_alone(world):
    cc = CollisionChecker(world)
    cc.set_query()
    assert cc.contact(np.array(world.robot.home)) is None
    before = world.data.qpos.copy()
    rng = np.random.default_rng(1)
    hits = [cc.contact(rng.uniform(world.arm_limits[:, 0], world.arm_limits[:, 1])) for _ in range(200)]
    assert any(h is not None for h in hits)  # random postures do collide with something
    assert np.array_equal(world.data.qpos, before)


@pytest.mark.parametrize("seed", range(6))
def test_every_state_of_an_rrt_path_is_collision_free(world, seed):
    cc = CollisionChecker(world)
    cc.set_query()
    rng = np.random.default_rng(seed)
    res = None
    for _ in range(10):  # a random free goal may lie where the arm cannot go from home: try another
        goal = rng.uniform(world.arm_limits[:, 0], world.arm_limits[:, 1])
        if not cc.valid(goal):
            continue
        res = plan_path(
            RRTQuery(np.array(world.robot.home), goal, world.arm_limits, seed, time_limit=2.0), cc
        )
        if res.path is not None:
            break
        assert res.reason  # a failure says why
    assert res is not None and res.path is not None, "RRT-Connect found no path to any of 10 free goals"
    assert np.allclose(res.path[0], world.robot.home) and np.allclose(res.path[-1], goal)
    fresh = CollisionChecker(world)  # an independent checker, at a finer step than the planner's
    fresh.set_query()
    assert fresh.path_contact(res.path, resolution=0.005) is None


def test_rrt_is_repeatable_for_a_seed(world):
    cc = CollisionChecker(world)
    cc.set_query()
    rng = np.random.default_rng(7)
    goals = [
        g
        for g in (rng.uniform(world.arm_limits[:, 0], world.arm_limits[:, 1]) for _ in range(50))
        if cc.valid(g)
    ]
    compared = 0
    for goal in goals[:5]:
        q = RRTQuery(np.array(world.robot.home), goal, world.arm_limits, 3)
        a, b = plan_path(q, cc), plan_path(q, cc)
        assert (a.path is None) == (b.path is None)
        if a.path is not None:
            assert np.array_equal(a.path, b.path)
            compared += 1
    assert compared >= 1, "no path found to compare"


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.lists(st.floats(-3, 3), min_size=3, max_size=3), min_size=2, max_size=6),
    st.floats(0.1, 1.0),
)
def test_timed_trajectory_respects_velocity_and_acceleration_limits(points, speed):
    path = np.array(points)
    vel, acc, dt = np.array([1.0, 2.0, 0.5]), np.array([2.0, 5.0, 1.0]), 0.004
    tr = time_parameterise(path, vel, acc, dt, speed)
    assert np.allclose(tr.q[0], path[0]) and np.allclose(tr.q[-1], path[-1])
    assert np.all(np.abs(tr.qd) <= vel * speed + 1e-9)
    fd_v = np.diff(tr.q, axis=0) / dt
    assert np.all(np.abs(fd_v) <= vel * speed + 1e-6)
    fd_a = np.diff(fd_v, axis=0) / dt
    assert np.all(np.abs(fd_a) <= acc * speed * (1 + 1e-6) + 1e-6)
    # the geometry is the path's: every sample lies on one of its segments
    for q in tr.q[:: max(1, len(tr.q) // 50)]:
        d = min(_dist_to_segment(q, a, b) for a, b in zip(path[:-1], path[1:]))
        assert d < 1e-9


def _dist_to_segment(p, a, b):
    ab = b - a
    n2 = float(ab @ ab)
    t = 0.0 if n2 < 1e-18 else float(np.clip((p - a) @ ab / n2, 0, 1))
    return float(np.linalg.norm(p - (a + t * ab)))


def test_a_block_boxed_in_by_fixtures_gives_a_violation_not_an_exception():
    base = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, 0))
    name = base.objects[0].name
    obj = dataclasses.replace(base.objects[0], pos=(0.55, 0.3, base.table_top + 0.04), quat=(1, 0, 0, 0))
    walls = tuple(
        Box(
            f"wall{i}",
            (0.02, 0.08, 0.2) if i < 2 else (0.08, 0.02, 0.2),
            (0.55 + dx, 0.3 + dy, base.table_top + 0.1),
        )
        for i, (dx, dy) in enumerate([(0.052, 0), (-0.052, 0), (0, 0.052), (0, -0.052)])
    )
    scene = dataclasses.replace(base, objects=(obj,), fixtures=walls)
    world = build_world(scene)
    ref = Refiner(world).refine(
        Primitive(PrimitiveKind.PICK, name, support="table"), np.random.default_rng(0)
    )
    assert not ref.ok
    assert ref.violation.kind in (ViolationKind.GOAL_IN_COLLISION, ViolationKind.NO_IK)
    assert name in ref.violation.objects and "wall" in ref.violation.detail


def _scene_with_support(support: Box):
    base = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, 0))
    block = dataclasses.replace(base.objects[0], pos=(0.5, 0.15, base.table_top + 0.04), quat=(1, 0, 0, 0))
    return dataclasses.replace(base, objects=(block,), fixtures=(support,)), block.name


def _pick_then_place(scene, name, target, tilt_fixture=None):
    world = build_world(scene)
    refiner = Refiner(world)
    if tilt_fixture is not None:  # scenes hold upright boxes only: tilt the compiled fixture
        fixture, quat = tilt_fixture
        for m in (world.model, refiner.checker.model):
            m.geom_quat[m.geom(fixture).id] = quat
        world.restore(world.snapshot())
    rng = np.random.default_rng(0)
    for _ in range(5):
        snap = world.snapshot()
        if refiner.refine(Primitive(PrimitiveKind.PICK, name, support="table"), rng).ok:
            break
        world.restore(snap)
    else:
        pytest.fail("could not pick the block")
    for _ in range(5):
        snap = world.snapshot()
        ref = refiner.refine(Primitive(PrimitiveKind.PLACE, name, target=target), rng)
        if ref.violation is None or ref.violation.kind is ViolationKind.EXECUTION_VIOLATION:
            return ref
        world.restore(snap)
    pytest.fail(f"no placement was executed: {ref.violation}")


def test_releasing_onto_a_tilted_support_is_an_execution_violation():
    top = 0.71
    ramp = Box("ramp", (0.16, 0.16, 0.10), (0.58, 0.35, top + 0.05))
    scene, name = _scene_with_support(ramp)
    # tilted 0.5 rad about x; the block is let go just above its highest point under the block
    target = PlaceTarget("region", "ramp", "ramp", (0.58, 0.35), (0.06, 0.06), 0.0, top + 0.118)
    ref = _pick_then_place(scene, name, target, ("ramp", [np.cos(0.25), np.sin(0.25), 0, 0]))
    assert ref.violation is not None and ref.violation.kind is ViolationKind.EXECUTION_VIOLATION
    assert name in ref.violation.objects and "ramp" in ref.violation.detail


def test_releasing_onto_a_support_too_small_is_an_execution_violation():
    top = 0.71
    post = Box("post", (0.015, 0.015, 0.08), (0.58, 0.35, top + 0.04))
    scene, name = _scene_with_support(post)
    # let go with the block's centre 3 cm off the post: nothing holds it up
    target = PlaceTarget("object", "post", "post", (0.58 + 0.03, 0.35), (0.0075, 0.0075), 0.0, top + 0.08)
    ref = _pick_then_place(scene, name, target)
    assert ref.violation is not None and ref.violation.kind is ViolationKind.EXECUTION_VIOLATION
    assert name in ref.violation.objects and "post" in ref.violation.detail


@pytest.mark.slow
def test_pick_and_place_round_trips_with_both_robots():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import motion_speed
    finally:
        sys.path.pop(0)
    stats = {"actions": [], "failures": __import__("collections").Counter(), "examples": {}}
    assert motion_speed.blocksworld_trial(0, stats)
    assert motion_speed.kitchen_trial(0, stats)
    picks = [a for a in stats["actions"] if a[0] == "pick" and a[3]]
    assert picks and all(a[1] > 0 for a in picks)


def test_the_table_area_placement_lands_on_the_table():
    world = _world("blocksworld", 3, 1)
    t = table_area(world, (0.55, 0.33), (0.15, 0.26))
    assert t.contains(0.55, 0.33) and not t.contains(0.0, 0.0)


def test_a_table_area_with_a_reach_disk_keeps_every_placement_inside_it():
    world = _world("blocksworld", 3, 1)
    reach = (-0.05, 0.34, 0.60)
    t = table_area(world, (0.505, 0.35), (0.185, 0.28), reach=reach)
    rng = np.random.default_rng(0)
    down = Pose(np.zeros(3), np.diag([1.0, -1.0, -1.0]))
    got = [sample_placement("red", (0.08, 0.08, 0.08), down.inverse(), 0.0, t, rng) for _ in range(400)]
    inside = [p for p in got if p is not None]
    assert 0 < len(inside) < len(got)  # the disk cuts off the rectangle's far side
    for p in inside:
        x, y = p.obj_pose.pos[:2]
        assert np.hypot(x - reach[0], y - reach[1]) <= reach[2] + 1e-9 and t.contains(x, y)


@given(st.integers(0, 10_000), st.integers(3, 10))
@settings(max_examples=30, deadline=None)
def test_generated_blocksworld_stacks_stand_where_a_six_block_tower_is_reachable(seed, n):
    from kinotamp.domains.blocksworld.scene import reachable

    scene = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(n, seed))
    assert all(reachable(o.pos[0], o.pos[1]) for o in scene.objects)


def test_spread_packing_prefers_room_then_spots_far_from_the_arm():
    from kinotamp.motion.placements import ROOM_ENOUGH, Placement, packing_order

    world = _world("blocksworld", 3, 1)
    t = table_area(world, (0.505, 0.35), (0.185, 0.28), reach=(-0.05, 0.34, 0.70))
    flat = dataclasses.replace(t, reach=None)

    def spot(x, y, target):
        pose = Pose(np.array([x, y, 0.75]), np.eye(3))
        return Placement("red", target, pose, pose, pose)

    other = (0.40, 0.15)
    for target in (t, flat):
        near, far, crowded = (
            spot(0.40, 0.50, target),
            spot(0.60, 0.45, target),
            spot(0.45, 0.15 + ROOM_ENOUGH / 2, target),
        )
        order = packing_order([crowded, near, far], [other])
        if target.reach is not None:  # both have room enough: the one farther from the arm first
            assert order == [far, near, crowded]
        else:  # no reach disk: simply the most room first
            assert order[-1] is crowded and order[0] is max(
                (near, far), key=lambda p: np.hypot(*(p.obj_pose.pos[:2] - other))
            )


def test_on_a_crowded_table_spread_still_keeps_the_band_in_front_of_the_arm_free():
    from kinotamp.motion.placements import ROOM_ENOUGH, ROOM_TIGHT, Placement, packing_order

    world = _world("blocksworld", 3, 1)
    t = table_area(world, (0.505, 0.35), (0.185, 0.28), reach=(-0.05, 0.34, 0.70))

    def spot(x, y):
        pose = Pose(np.array([x, y, 0.75]), np.eye(3))
        return Placement("red", t, pose, pose, pose)

    # no spot has ROOM_ENOUGH; one near the arm has more room than one far from it, both room to
    # grasp between: the far one first; a spot with less room than that comes last
    others = [(0.40, 0.30 - ROOM_TIGHT - 0.03), (0.60, 0.45 + ROOM_TIGHT + 0.005), (0.45, 0.05)]
    near, far = spot(0.40, 0.30), spot(0.60, 0.45)
    squeezed = spot(0.45, 0.05 + ROOM_TIGHT - 0.02)
    for p in (near, far):
        room = min(np.hypot(*(p.obj_pose.pos[:2] - np.array(o))) for o in others)
        assert ROOM_TIGHT <= room < ROOM_ENOUGH
    assert packing_order([squeezed, near, far], others) == [far, near, squeezed]


def test_reach_map_picks_a_tall_tower_inside_the_put_down_area_and_not_beyond_the_arm():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import reach_map
    finally:
        sys.path.pop(0)
    base = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, 0))
    assert reach_map.in_put_down_area(0.60, 0.45) and not reach_map.in_put_down_area(0.72, 0.60)
    assert reach_map.pick_top(0.60, 0.45, 6, 3, 1, base) == (True, "")
    ok, why = reach_map.pick_top(0.72, 0.60, 6, 2, 1, base)
    assert not ok and why in "icme"


def test_with_the_right_arm_at_its_side_the_left_arm_reaches_across_the_front_of_the_pr2():
    """The put-down area reaches in front of the torso (y < 0.10), where the tucked right arm
    refused the left arm: a tower of four there is picked, and put-down may place a block there."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import reach_map
    finally:
        sys.path.pop(0)
    base = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, 0))
    assert reach_map.in_put_down_area(0.50, -0.08)
    assert reach_map.pick_top(0.50, -0.08, 4, 3, 1, base, yaw=math.radians(45)) == (True, "")
    assert reach_map.pick_top(0.62, 0.04, 1, 3, 1, base) == (True, "")


@pytest.mark.parametrize("domain", ["blocksworld", "kitchen"])
def test_carried_object_checks_agree_with_moving_the_object_body(domain):
    """The checker moves a carried object's geom straight from the tool frame; the answer must
    be the one given by putting the object's body there and running MuJoCo's kinematics."""
    import mujoco

    from kinotamp.world.abstraction import rests_on_object

    world = _world(domain, 3, 0)
    refiner = Refiner(world)
    rng = np.random.default_rng(3)
    names = world.object_names
    obj = next(n for n in names if not any(rests_on_object(world, o, n) for o in names))
    under = [n for n in names if rests_on_object(world, obj, n)]
    for _ in range(5):
        if refiner.refine(Primitive(PrimitiveKind.PICK, obj, support=under[0] if under else "table"), rng).ok:
            break
    else:
        pytest.fail(f"could not pick {obj}")
    checker = refiner.checker
    checker.sync()
    carry = refiner.carried(obj)
    checker.set_query(carry)
    m = checker.model
    ref_data = mujoco.MjData(m)
    lo, hi = world.arm_limits[:, 0], world.arm_limits[:, 1]
    q0 = world.arm_q
    agree, hits = 0, 0
    for i in range(300):
        q = q0 + rng.normal(0, 0.25 + 0.5 * (i % 3), size=q0.shape)
        q = np.clip(q, lo, hi)
        got = checker.contact(q)
        ref_data.qpos[:] = checker.data.qpos
        ref_data.qpos[world.arm_qpos] = q
        mujoco.mj_kinematics(m, ref_data)
        tcp = Pose(ref_data.site_xpos[world.tcp].copy(), ref_data.site_xmat[world.tcp].reshape(3, 3).copy())
        pose = tcp @ carry.tcp_T_obj
        a = world.object_qpos[obj]
        ref_data.qpos[a : a + 3], ref_data.qpos[a + 3 : a + 7] = pose.pos, pose.quat
        mujoco.mj_kinematics(m, ref_data)
        mujoco.mj_collision(m, ref_data)
        expected = ref_data.ncon > 0
        agree += (got is not None) == expected
        hits += expected
    assert agree == 300 and 0 < hits < 300


# -- carry limits from the grasp ------------------------------------------------------------------


def _com_accel(world, tr, com_in_tcp):
    """The carried object's centre-of-mass acceleration along a timed trajectory (finite
    differences of its position through the model's forward kinematics), m/s^2."""
    import mujoco

    d = mujoco.MjData(world.model)
    pts = []
    for q in tr.q:
        d.qpos[world.arm_qpos] = q
        mujoco.mj_kinematics(world.model, d)
        p, r = d.site_xpos[world.tcp], d.site_xmat[world.tcp].reshape(3, 3)
        pts.append(p + r @ com_in_tcp)
    x = np.array(pts)
    return np.linalg.norm(np.diff(x, 2, axis=0), axis=1) / tr.dt**2


def test_carry_limits_follow_the_grasp_mass_and_lever_arm(world):
    from kinotamp.motion.carry import CARRY_SAFETY, carry_limits

    obj = world.object_names[0]
    m = world.model
    near = carry_limits(world, obj, Pose(np.zeros(3), np.eye(3)))
    far = carry_limits(world, obj, Pose(np.array([0.0, 0.0, 0.12]), np.eye(3)))
    assert far.lever == pytest.approx(0.12) and far.accel < near.accel  # a longer lever holds less
    assert near.accel == pytest.approx(near.grip_accel / CARRY_SAFETY)
    b = world.object_body[obj]
    m.body_mass[b] *= 2  # twice as heavy: half the acceleration
    try:
        heavy = carry_limits(world, obj, Pose(np.zeros(3), np.eye(3)))
    finally:
        m.body_mass[b] /= 2
    assert heavy.accel == pytest.approx(near.accel / 2, rel=1e-6)
    from kinotamp.config import MotionConfig

    with pytest.raises(ValueError, match="carry_safety must be at least 1"):
        MotionConfig(carry_safety=0.5)


@pytest.mark.parametrize("seed", range(3))
def test_a_carry_timed_under_the_grasp_limits_keeps_its_centre_of_mass_within_them(world, seed):
    import mujoco

    from kinotamp.motion.carry import carry_limits

    rng = np.random.default_rng(seed)
    lo, hi = world.arm_limits[:, 0], world.arm_limits[:, 1]
    mid = (lo + hi) / 2
    path = np.array([mid + rng.uniform(-0.8, 0.8, len(mid)) * (hi - lo) / 2 for _ in range(3)])
    lim = carry_limits(world, world.object_names[0], Pose(np.array([0.0, 0.0, 0.05]), np.eye(3)))
    vel, acc = np.array(world.robot.vel_limits), np.array(world.robot.acc_limits)
    free = time_parameterise(path, vel, acc, 0.004, 0.8)
    held = time_parameterise(path, vel, acc, 0.004, 0.8, lim.caps(world, mujoco.MjData(world.model)))
    assert np.allclose(held.q[-1], path[-1]) and held.duration > free.duration
    a_free = _com_accel(world, free, lim.com_in_tcp).max()
    a_held = _com_accel(world, held, lim.com_in_tcp).max()
    assert a_free > lim.accel  # the joint limits alone would shake the object harder than it can take
    assert a_held <= lim.accel * 1.1  # the carry keeps within the grasp's limit (sampling tolerance)


def test_a_grasp_and_a_placement_turned_half_a_turn_hold_the_object_alike():
    from kinotamp.motion.grasps import half_turn, sample_grasp
    from kinotamp.motion.placements import half_turn_placement

    world = _world("blocksworld", 3, 0)
    name = world.object_names[0]
    pos, quat = world.object_pose(name)
    obj = Pose.from_pos_quat(pos, quat)
    rng = np.random.default_rng(3)
    g = sample_grasp(name, obj, world.object_size(name), rng, 0.08)
    t = half_turn(g)
    assert np.allclose(t.tcp.pos, g.tcp.pos) and np.allclose(t.pregrasp.pos, g.pregrasp.pos)
    assert math.isclose(rotation_angle(t.tcp.rot, g.tcp.rot), math.pi, abs_tol=1e-6)
    assert np.allclose(t.tcp.rot[:, 2], g.tcp.rot[:, 2])  # the same approach axis
    assert np.allclose((obj @ t.obj_T_tcp).pos, t.tcp.pos) and np.allclose((obj @ t.obj_T_tcp).rot, t.tcp.rot)
    target = table_area(world, (0.55, 0.33), (0.15, 0.26))
    pl = sample_placement(name, world.object_size(name), g.obj_T_tcp.inverse(), 0.3, target, rng)
    tp = half_turn_placement(pl)
    assert np.allclose(tp.obj_pose.pos, pl.obj_pose.pos)
    assert math.isclose(rotation_angle(tp.obj_pose.rot, pl.obj_pose.rot), math.pi, abs_tol=1e-6)
    held = pl.tcp.inverse() @ pl.obj_pose  # the object in the hand is held the same way
    assert np.allclose((tp.tcp @ held).pos, tp.obj_pose.pos, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_of_a_grasp_and_its_half_turn_the_twin_is_taken_only_where_it_spares_the_long_way(seed):
    from kinotamp.motion.grasps import half_turn, sample_grasp
    from kinotamp.motion.refine.base import TWIN_GAIN

    # a Panda (its wrist turns 5.8 rad, not a whole turn) before a cube: one of each pair of twins
    # is reached in under half the time of the other
    top = 0.7
    cube = Box("cube", (0.05, 0.05, 0.05), (0.45, 0.1, top + 0.025))
    table = Box("table", (1.2, 1.2, top), (0.35, 0.0, top / 2))
    world = build_world(Scene(robot="panda", table=table, objects=(cube,), robot_base=(0.0, 0.0, top)))
    refiner = Refiner(world)
    start = world.arm_q.copy()
    pos, quat = world.object_pose("cube")
    g = sample_grasp(
        "cube", Pose.from_pos_quat(pos, quat), (0.05, 0.05, 0.05), np.random.default_rng(seed), 0.07
    )

    def twin(payload):
        t = half_turn(payload["grasp"])
        return t.tcp, t.pregrasp, {"grasp": t}

    def reach_time(grasp):  # the slowest joint's time from the start to the pre-grasp's IK solution
        r = refiner.ik.solve(grasp.pregrasp, start, np.random.default_rng(0), refiner.config.ik_restarts)
        assert r.converged
        return float(np.max(np.abs(r.q - start) / refiner.vel))

    swapped = 0
    for first, other in ((g, half_turn(g)), (half_turn(g), g)):
        kept = other if reach_time(other) < TWIN_GAIN * reach_time(first) else first
        swapped += kept is other
        *_, payload, r = refiner._pre_solution(
            (first.tcp, first.pregrasp, {"grasp": first}), start, np.random.default_rng(0), twin
        )
        assert r.converged and np.allclose(payload["grasp"].tcp.rot, kept.tcp.rot)
        took = float(np.max(np.abs(r.q - start) / refiner.vel))
        assert math.isclose(took, reach_time(kept), rel_tol=1e-3)
        # never the long way round: what is kept is reached in under 1 / TWIN_GAIN of the other
        assert took <= reach_time(other) / TWIN_GAIN + 1e-9
    assert swapped == 1  # sampled the long way round, the twin was taken; sampled the short, kept
