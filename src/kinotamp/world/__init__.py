"""The simulated worlds: scenes, robots, the MuJoCo world, abstraction and rendering.

Headless rendering: ``MUJOCO_GL`` must be chosen before MuJoCo is first imported, so this package
sets it to ``egl`` when nothing else is set (an explicit ``MUJOCO_GL`` always wins).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")


from kinotamp.world.mujoco_world import Snapshot, World, build_world
from kinotamp.world.robot_file import RobotFile, load_robot_file
from kinotamp.world.robot_registry import RobotEntry, find_robot, robot_catalogue, robot_names
from kinotamp.world.robots import RobotSpec, build_robot, robot_spec
from kinotamp.world.scene import Box, Camera, Region, Scene, load_scene

__all__ = [
    "Box",
    "Camera",
    "Region",
    "Scene",
    "Snapshot",
    "World",
    "build_world",
    "load_scene",
    "RobotFile",
    "load_robot_file",
    "RobotEntry",
    "find_robot",
    "robot_catalogue",
    "robot_names",
    "RobotSpec",
    "build_robot",
    "robot_spec",
]
