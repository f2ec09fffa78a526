"""Putting a world into a state read back from ``tree.json`` (object poses, arm, fingers)."""

from __future__ import annotations

import mujoco
import numpy as np

from kinotamp.world.mujoco_world import World

__all__ = ["pose_world"]


def pose_world(world: World, continuous_state: dict) -> None:
    """Set ``world`` to a node's continuous state (as in ``tree.json``), at rest."""
    d = world.data
    for name, pose in continuous_state["objects"].items():
        a = world.object_qpos[name]
        d.qpos[a : a + 7] = pose
    world.set_arm(np.asarray(continuous_state["robot"], float))
    d.qpos[world.finger_qpos] = float(continuous_state["gripper"])
    for name, q in continuous_state.get("fixtures", {}).items():  # the drawers' joints
        if name in world.drawer_qpos:
            d.qpos[world.drawer_qpos[name]] = float(q)
    d.qvel[:] = 0
    mujoco.mj_forward(world.model, d)
