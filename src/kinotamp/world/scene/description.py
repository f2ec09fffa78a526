"""A :class:`Scene`: everything in a world (the table, fixtures, regions, containers, shelves, free
objects, the robot and the cameras), checked when it is made, and its scene file (JSON):
:meth:`Scene.to_dict` / :meth:`Scene.from_dict`, :func:`load_scene`."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol, TypeVar

from kinotamp.errors import RobotModelError, SceneError
from kinotamp.fileio import write_text_atomic
from kinotamp.world.meshes import mesh_parts, thinnest_top_part
from kinotamp.world.robot_registry import find_robot
from kinotamp.world.scene import fields
from kinotamp.world.scene.fields import SCENE_VERSION
from kinotamp.world.scene.layout import check_layout
from kinotamp.world.scene.parts import Box, Camera, Container, Drawer, Region, Shelf, default_cameras

__all__ = ["Scene", "load_scene"]

# A grasped object must be this much narrower than the hand's full opening (5 mm per pad).
GRIP_CLEARANCE = 0.01


@dataclass(frozen=True, slots=True)
class Scene:
    """Everything in a world. ``table`` is a box whose top face is the working surface."""

    robot: str
    table: Box
    objects: tuple[Box, ...]
    fixtures: tuple[Box, ...] = ()
    regions: tuple[Region, ...] = ()
    cameras: tuple[Camera, ...] = ()
    robot_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    domain: str = ""
    source: str = field(default="", compare=False)
    containers: tuple[Container, ...] = ()
    shelves: tuple[Shelf, ...] = ()
    drawers: tuple[Drawer, ...] = ()

    def __post_init__(self) -> None:
        try:
            robot = find_robot(self.robot)
        except RobotModelError as exc:
            raise SceneError(f"{self.where('robot')}: {exc}") from None
        widest = robot.open_width - GRIP_CLEARANCE
        for i, o in enumerate(self.objects):
            narrow = min(o.size[0], o.size[1])
            if narrow > widest and not _held_by_a_part(o, widest, self.where(f"objects[{i}]")):
                raise SceneError(
                    f"{self.where(f'objects[{i}]')}.size: '{o.name}' is {narrow:.3f} m "
                    f"across at its narrowest, wider than the hand of robot '{robot.name}' grasps "
                    f"({widest:.3f} m); "
                    f"make it at most {widest:.3f} m wide in x or y, give it as a mesh of convex parts "
                    "('o' groups of an OBJ file) with one near its top the hand can hold (a bowl's "
                    "rim), or use a robot with a wider hand"
                )
        names: set[str] = set()
        everything: tuple[Box | Region | Container | Shelf | Drawer, ...] = (
            *self.objects,
            *self.fixtures,
            *self.regions,
            *self.containers,
            *self.shelves,
            *self.drawers,
        )
        for b in (*everything, *self.fixture_parts(), *self.moving_parts()):
            if b.name in names:
                raise SceneError(f"{self.where('objects')}: name '{b.name}' is used twice")
            names.add(b.name)
        self.validate_layout()

    def where(self, key: str) -> str:
        """The field ``key`` as an error names it: after the scene file's path when there is one."""
        return f"{self.source}: {key}" if self.source else key

    @property
    def table_top(self) -> float:
        """The height of the table's top face, the working surface."""
        return self.table.pos[2] + self.table.size[2] / 2

    def fixture_parts(self) -> tuple[Box, ...]:
        """The fixed boxes the containers, shelves and drawers' cabinets are made of."""
        top = self.table_top
        holders: tuple[Container | Shelf | Drawer, ...] = (*self.containers, *self.shelves, *self.drawers)
        return tuple(p for f in holders for p in f.parts(top))

    def moving_parts(self) -> tuple[Box, ...]:
        """The boxes of the drawers themselves (each a body on its slide joint), where they start."""
        top = self.table_top
        return tuple(p for d in self.drawers for p in d.drawer_parts(top))

    @property
    def all_fixtures(self) -> tuple[Box, ...]:
        """Every fixed box of the world: the fixtures, then the containers' and shelves' parts."""
        return (*self.fixtures, *self.fixture_parts())

    def container(self, name: str) -> Container:
        """The container called ``name``; ``KeyError`` if there is none."""
        return _named(self.containers, name)

    def shelf(self, name: str) -> Shelf:
        """The shelf called ``name``; ``KeyError`` if there is none."""
        return _named(self.shelves, name)

    def drawer(self, name: str) -> Drawer:
        """The drawer called ``name``; ``KeyError`` if there is none."""
        return _named(self.drawers, name)

    def object(self, name: str) -> Box:
        """The free object called ``name``; ``KeyError`` if there is none."""
        return _named(self.objects, name)

    def region(self, name: str) -> Region:
        """The region called ``name``; ``KeyError`` if there is none."""
        return _named(self.regions, name)

    def validate_layout(self) -> None:
        """Upright, on the table, resting on a support, and no two boxes interpenetrating
        (:func:`~kinotamp.world.scene.layout.check_layout`)."""
        check_layout(self)

    # -- JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The scene as the JSON object :meth:`from_dict` reads (defaults of a plain box left out)."""

        def box(b: Box, full: bool) -> dict:
            d = asdict(b)
            if not full:
                d.pop("mass")
                d.pop("friction")
            if b.shape == "box":  # a box scene reads as it always did
                d.pop("shape")
            if b.shape != "mesh":
                d.pop("mesh")
                d.pop("scale")
            return d

        extra = {}
        if self.containers:
            extra["containers"] = [asdict(c) for c in self.containers]
        if self.shelves:
            extra["shelves"] = [asdict(c) for c in self.shelves]
        if self.drawers:
            extra["drawers"] = [asdict(c) for c in self.drawers]
        return {
            "version": SCENE_VERSION,
            "domain": self.domain,
            "robot": self.robot,
            "robot_base": list(self.robot_base),
            "table": box(self.table, False),
            "objects": [box(o, True) for o in self.objects],
            "fixtures": [box(f, False) for f in self.fixtures],
            "regions": [{k: v for k, v in asdict(r).items() if k != "thickness" or v} for r in self.regions],
            "cameras": [asdict(c) for c in self.cameras],
            **extra,
        }

    def to_json(self) -> str:
        """The scene file's text: :meth:`to_dict` as indented JSON."""
        return json.dumps(self.to_dict(), indent=1) + "\n"

    def write(self, path: str | Path) -> Path:
        """Write the scene file to ``path`` atomically (all or nothing); return the path."""
        return write_text_atomic(path, self.to_json())

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "") -> Scene:
        """The scene a JSON object describes (``source``: the file it came from, for messages and
        for paths relative to it); ``SceneError`` naming the field when it is not a valid scene."""
        pre = f"{source}: " if source else ""
        fields.check_header(data, pre)
        base_dir = Path(source).parent if source else Path(".")
        table, objects, fixtures = fields.boxes(data, pre, base_dir)
        containers, shelves = fields.holders(data, pre)
        drawers = fields.drawers(data, pre)
        regions = tuple(
            fields.region(r, f"{pre}regions[{i}]")
            for i, r in enumerate(fields.as_list(data.get("regions", []), f"{pre}regions"))
        )
        cameras = tuple(
            fields.camera(c, f"{pre}cameras[{i}]")
            for i, c in enumerate(fields.as_list(data.get("cameras", []), f"{pre}cameras"))
        )
        if "cameras" not in data:  # the four views around the table
            cameras = default_cameras(table)
        base = fields.vec(data.get("robot_base", [0, 0, 0]), 3, f"{pre}robot_base")
        return cls(
            robot=fields.robot(data["robot"], source),
            table=table,
            objects=objects,
            fixtures=fixtures,
            regions=regions,
            cameras=cameras,
            robot_base=base,  # type: ignore[arg-type]
            domain=fields.domain_ref(data.get("domain", ""), source),
            source=source,
            containers=containers,
            shelves=shelves,
            drawers=drawers,
        )


class _HasName(Protocol):
    @property
    def name(self) -> str: ...


_T = TypeVar("_T", bound=_HasName)


def _held_by_a_part(o: Box, widest: float, where: str) -> bool:
    """Whether a hand ``widest`` across can hold object ``o`` by one of its parts from above: a
    mesh of several parts with one near its top no wider than that (a bowl's rim)."""
    if o.shape != "mesh":
        return False
    parts = mesh_parts(o.mesh, f"{where}.mesh")
    return len(parts) > 1 and thinnest_top_part([p * o.scale for p in parts]) <= widest


def _named(items: Iterable[_T], name: str) -> _T:
    """The first of ``items`` called ``name``; ``KeyError`` if none is."""
    for item in items:
        if item.name == name:
            return item
    raise KeyError(name)


def load_scene(path: str | Path) -> Scene:
    """The scene in the JSON file ``path``; ``SceneError`` naming the file (and the line, or the
    field) when it cannot be read or is not a valid scene."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read a JSON scene: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    except RecursionError:
        raise SceneError(f"{path}: invalid JSON: nested too deeply") from None
    return Scene.from_dict(data, source=str(path))
