"""The robots kinotamp knows: shipped robot files, installed packages' robots and robot-file paths.

- *Shipped*: every ``*.toml`` in ``kinotamp/world/robot_files/`` (PR2, iiwa, UR5, Panda).
- *Installed*: entry points in the group ``kinotamp.robots``; each entry point's name is the
  robot's name and it loads a path to a robot file (``str`` or ``Path``), or a callable that
  returns one, or a :class:`~kinotamp.world.robot_file.RobotFile`::

      [project.entry-points."kinotamp.robots"]
      my_arm = "my_package.robots:MY_ARM_TOML"

- *A path*: a scene may name a robot file instead of a robot (any string ending in ``.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata, resources
from pathlib import Path

from kinotamp.errors import RobotModelError
from kinotamp.world.robot_file import RobotFile, load_robot_file

__all__ = ["RobotEntry", "ENTRY_POINT_GROUP", "robot_names", "find_robot", "robot_catalogue", "is_robot_path"]

ENTRY_POINT_GROUP = "kinotamp.robots"
_CACHE: dict[str, RobotFile] = {}


@dataclass(frozen=True, slots=True)
class RobotEntry:
    """One line of the robot catalogue."""

    name: str
    source: str  # 'shipped', or 'installed (DIST)'
    summary: str


def is_robot_path(key: str) -> bool:
    """Whether a scene's ``robot`` names a robot file rather than a registered robot."""
    return key.endswith(".toml")


def _shipped() -> dict[str, Path]:
    folder = resources.files("kinotamp.world") / "robot_files"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def robot_names() -> tuple[str, ...]:
    """Every registered robot's name, shipped first (sorted), then installed ones (sorted)."""
    shipped = sorted(_shipped())
    return (*shipped, *sorted(n for n in _entry_points() if n not in shipped))


def _from_entry_point(ep: metadata.EntryPoint) -> RobotFile:
    try:
        obj = ep.load()
        if callable(obj):
            obj = obj()
    except Exception as exc:  # noqa: BLE001 - a third-party package's import failure, reported
        raise RobotModelError(
            f"entry point '{ep.name}' ({ep.value}) of group {ENTRY_POINT_GROUP} failed: {exc}"
        ) from None
    if isinstance(obj, RobotFile):
        return obj
    if isinstance(obj, (str, Path)):
        return load_robot_file(obj)
    raise RobotModelError(
        f"entry point '{ep.name}' ({ep.value}) of group {ENTRY_POINT_GROUP}: expected a robot file path or a "
        f"RobotFile, got {type(obj).__name__}"
    )


def find_robot(key: str) -> RobotFile:
    """The robot file of a registered robot's name or of a robot-file path (cached per process)."""
    if key in _CACHE:
        return _CACHE[key]
    if is_robot_path(key):
        robot = load_robot_file(key)
    else:
        shipped = _shipped()
        if key in shipped:
            robot = load_robot_file(shipped[key])
        else:
            eps = _entry_points()
            if key not in eps:
                raise RobotModelError(
                    f"unknown robot '{key}'; valid: {', '.join(robot_names())}, "
                    "or the path of a robot file (.toml)"
                )
            robot = _from_entry_point(eps[key])
        if robot.name != key:
            raise RobotModelError(
                f"{robot.source}: name: '{robot.name}' is registered as '{key}'; make them equal"
            )
    _CACHE[key] = robot
    return robot


def robot_catalogue() -> list[RobotEntry]:
    """One entry per registered robot: name, where it comes from, and its summary."""
    out = []
    shipped = _shipped()
    eps = _entry_points()
    for name in robot_names():
        if name in shipped:
            out.append(RobotEntry(name, "shipped", find_robot(name).summary))
        else:
            ep = eps[name]
            dist = ep.dist.name if ep.dist is not None else "?"
            try:
                summary = find_robot(name).summary
            except RobotModelError as exc:
                summary = f"(does not load: {exc})"
            out.append(RobotEntry(name, f"installed ({dist})", summary))
    return out
