"""Friction grasps with each robot's hand: close, lift 10 cm, the object follows; open, it stays.

Any IK will do for this test: a damped least-squares solver on the arm's joints, written here. The
robot is a physical body in the simulation, so a configuration that puts the arm into the robot's
own fixed parts is refused (by the planner's collision checker) and the IK restarts elsewhere.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for
from kinotamp.world import build_world
from kinotamp.world.abstraction import rests_on_object, rests_on_table


def ik(world, pos, rot, q0, restarts=20):
    """A collision-free IK solution for the pose, the closest to ``q0`` of those found from ``q0``
    and from random restarts (a straight joint move from q0 to it must not sweep the scene)."""
    from kinotamp.motion.collision import CollisionChecker

    checker = CollisionChecker(world)
    m = checker.model
    for g in np.concatenate(list(checker.object_geoms.values())):  # the hand reaches around them here
        m.geom_contype[g] = m.geom_conaffinity[g] = 0
        m.body_contype[m.geom_bodyid[g]] = m.body_conaffinity[m.geom_bodyid[g]] = 0
    rng = np.random.default_rng(0)
    lo, hi = world.arm_limits[:, 0], world.arm_limits[:, 1]
    q0 = np.asarray(q0, float)
    found = []
    for k in range(restarts):
        seed = q0 if k == 0 else rng.uniform(lo, hi)
        try:
            sol = _ik(world, pos, rot, seed)
        except AssertionError:
            continue
        if checker.valid(sol):
            found.append(sol)
            if k == 0:
                break
    assert found, "no collision-free IK solution"
    return min(found, key=lambda q: float(np.abs(q - q0).max()))


def _ik(world, pos, rot, q0, iters=400):
    m, d = world.model, mujoco.MjData(world.model)
    d.qpos[:] = world.data.qpos
    q = np.array(q0, float)
    lo, hi = world.arm_limits[:, 0], world.arm_limits[:, 1]
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for _ in range(iters):
        d.qpos[world.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        p = d.site_xpos[world.tcp]
        r = d.site_xmat[world.tcp].reshape(3, 3)
        ep = pos - p
        er = 0.5 * sum(np.cross(r[:, i], rot[:, i]) for i in range(3))
        err = np.concatenate([ep, er])
        if np.linalg.norm(ep) < 1e-4 and np.linalg.norm(er) < 1e-3:
            return q
        mujoco.mj_jacSite(m, d, jp, jr, world.tcp)
        jac = np.vstack([jp, jr])[:, world.arm_dof]
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), err)
        dq *= min(1.0, 0.3 / max(1e-9, np.abs(dq).max()))
        q = np.clip(q + dq, lo, hi)
    raise AssertionError(f"IK did not converge: position error {np.linalg.norm(ep):.4f} m")


def top_down(close_axis):
    z = np.array([0.0, 0.0, -1.0])
    y = np.asarray(close_axis, float)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def move(world, q_from, q_to, seconds):
    steps = int(seconds / world.model.opt.timestep)
    for i in range(1, steps + 1):
        s = i / steps
        s = 3 * s * s - 2 * s * s * s  # smooth ramp
        world.command_arm((1 - s) * q_from + s * q_to)
        world.step()


def grasp_lift_release(domain, n, seed, pick, close_axis):
    world = build_world(build_scene_for(domain, DOMAINS[domain].generate(n, seed)))
    name = pick(world)
    pos, _ = world.object_pose(name)
    size = world.object_size(name)
    top = pos[2] + size[2] / 2
    rot = top_down(close_axis(world, name))
    grasp = np.array([pos[0], pos[1], top - 0.025])
    q_pre = ik(world, grasp + [0, 0, 0.10], rot, world.robot.home)
    q_grasp = ik(world, grasp, rot, q_pre)
    q_lift = ik(world, grasp + [0, 0, 0.10], rot, q_grasp)
    world.set_arm(q_pre)
    world.command_arm(q_pre)
    mujoco.mj_forward(world.model, world.data)
    world.simulate(0.3)
    move(world, q_pre, q_grasp, 1.0)
    world.command_gripper(0.0)
    world.simulate(0.6)
    assert world.held_objects() == [name]
    tcp0, _ = world.tcp_pose()
    rel0 = world.object_pose(name)[0] - tcp0
    move(world, q_grasp, q_lift, 1.0)
    world.simulate(0.5)
    tcp1, _ = world.tcp_pose()
    rel1 = world.object_pose(name)[0] - tcp1
    lifted = world.object_pose(name)[0][2] - pos[2]
    slip = float(np.linalg.norm(rel1 - rel0))
    # put it back down and open the hand
    move(world, q_lift, q_grasp, 1.0)
    world.command_gripper(world.model.actuator_ctrlrange[world.grip_act][1])
    world.simulate(0.6)
    move(world, q_grasp, q_pre, 0.8)
    world.simulate(0.5)
    return world, name, lifted, slip


def _top_block(world):
    tops = [
        n for n in world.object_names if not any(rests_on_object(world, o, n) for o in world.object_names)
    ]
    return max(tops, key=lambda n: world.object_pose(n)[0][2])


def _block_axis(world, name):
    from kinotamp.world.abstraction import world_yaw

    yaw = world_yaw(world, name)
    return [np.cos(yaw), np.sin(yaw), 0.0]


@pytest.mark.parametrize("seed", [0, 1])
def test_pr2_grasps_lifts_and_releases_a_block(seed):
    world, name, lifted, slip = grasp_lift_release("blocksworld", 3, seed, _top_block, _block_axis)
    assert lifted > 0.09, lifted
    assert slip < 0.005, slip
    assert world.held_objects() == []
    below = [o for o in world.object_names if rests_on_object(world, name, o)]
    assert below or rests_on_table(world, name)


@pytest.mark.parametrize("food", ["egg", "apple"])
def test_iiwa_grasps_lifts_and_releases_a_food(food):
    world, name, lifted, slip = grasp_lift_release(
        "kitchen", 3, 0, lambda w: food, lambda w, n: [0.0, 1.0, 0.0]
    )
    assert lifted > 0.09, lifted
    assert slip < 0.005, slip
    assert world.held_objects() == []
    assert rests_on_table(world, name)
