"""Scene descriptions: what a world contains, independent of MuJoCo, readable from and writable to JSON.

A scene is what a perception system would report: a table, fixed fixtures, flat regions on the
table (sink, stove), walled containers (bins, trays) and shelves, free objects (shape, size, pose,
colour, mass, friction), the robot and the cameras. Sizes are full extents in metres (a cylinder's
are its bounding box: diameter, diameter, height; a mesh's are its file's bounding box, scaled);
quaternions are (w, x, y, z) as in MuJoCo. An object's ``pos`` is the centre of its bounding box.

Object shapes: ``box`` (default), ``cylinder`` (upright, along z) and ``mesh`` (an OBJ or STL
file, relative to the scene file or absolute; MuJoCo collides it through its convex hull).
Containers and shelves are fixtures made of boxes (floor and walls; side panels, back and boards)
whose parts are named ``NAME_floor``, ``NAME_wall_{n,s,e,w}``, ``NAME_side_{l,r}``, ``NAME_back``,
``NAME_board_K``; both stand axis-aligned on the table.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol, TypeVar

from kinotamp.errors import RobotModelError, SceneError
from kinotamp.fileio import write_text_atomic
from kinotamp.world.meshes import mesh_bounds
from kinotamp.world.robot_registry import find_robot, is_robot_path, robot_names

__all__ = [
    "Box",
    "SceneObject",
    "SHAPES",
    "Region",
    "Container",
    "Shelf",
    "SupportArea",
    "Camera",
    "Scene",
    "SCENE_VERSION",
    "load_scene",
    "yaw_quat",
]

SHAPES = ("box", "cylinder", "mesh")

SCENE_VERSION = 1
# Objects may touch (a stack) but not interpenetrate by more than this.
OVERLAP_TOL = 0.002
# A grasped object must be this much narrower than the hand's full opening (5 mm per pad).
GRIP_CLEARANCE = 0.01
# An object's bottom must be within this of a support (table or another object).
SUPPORT_TOL = 0.005


def default_cameras(table: Box) -> tuple[Camera, ...]:
    """The four views (front, top, left, right) of a scene that names no cameras, framing its table."""
    tx, ty, top = table.pos[0], table.pos[1], table.pos[2] + table.size[2] / 2
    d = max(table.size[0], table.size[1]) * 1.2
    look = (tx, ty, top + 0.05)
    return (
        Camera("front", (tx + d, ty, top + 0.75 * d), look),
        Camera("top", (tx, ty, top + 1.6 * d), (tx, ty, top), 45.0),
        Camera("left", (tx, ty + d, top + 0.75 * d), look),
        Camera("right", (tx, ty - d, top + 0.75 * d), look),
    )


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a rotation by ``yaw`` radians about z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _vec(value, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SceneError(f"{where}: expected a list of {n} numbers, got {_show(value)}")
    if not all(_is_number(v) for v in value):
        raise SceneError(f"{where}: expected numbers, got {_show(value)}")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise SceneError(f"{where}: expected finite numbers, got {_show(value)}")
    return out


def _number(
    d: Mapping, key: str, default: float, where: str, low: float = 0.0, high: float = math.inf
) -> float:
    """``d[key]`` (or ``default``): a finite number in (low, high)."""
    v = d.get(key, default)
    if not _is_number(v):
        raise SceneError(f"{where}.{key}: expected a number, got {_show(v)}")
    v = float(v)
    if not math.isfinite(v):
        raise SceneError(f"{where}.{key}: expected a finite number, got {v}")
    if not low < v < high:
        bound = "positive" if (low, high) == (0.0, math.inf) else f"between {low:g} and {high:g} (exclusive)"
        raise SceneError(f"{where}: {key} must be {bound}, got {v:g}")
    return v


def _name(d: Mapping, where: str, default: str | None = None) -> str:
    name = d.get("name", default)
    if name is None:
        raise SceneError(f"{where}: missing field 'name'")
    if not isinstance(name, str):
        raise SceneError(
            f"{where}.name: expected a string of letters, digits, '-' and '_', got {_show(name)}"
        )
    return name


def _rgba(d: Mapping, default: list[float], where: str) -> tuple[float, ...]:
    rgba = _vec(d.get("rgba", default), 4, f"{where}.rgba")
    if not all(0 <= c <= 1 for c in rgba):
        raise SceneError(f"{where}.rgba: each value must be from 0 to 1, got {_show(d.get('rgba'))}")
    return rgba


@dataclass(frozen=True, slots=True)
class Box:
    """An object or fixture: a box, an upright cylinder or a mesh; ``pos`` is the centre of its
    bounding box ``size``."""

    name: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    mass: float = 0.1
    friction: float = 1.0
    shape: str = "box"
    mesh: str = ""  # the OBJ or STL file of a mesh object
    scale: float = 1.0  # of the mesh file's coordinates (0.001: a file in millimetres)

    def __post_init__(self) -> None:
        for f in ("size", "pos", "quat", "rgba"):  # plain floats, so JSON round-trips exactly
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "friction", float(self.friction))
        object.__setattr__(self, "scale", float(self.scale))
        if self.shape not in SHAPES:
            raise SceneError(
                f"object '{self.name}': shape must be one of {', '.join(SHAPES)}, got {self.shape!r}"
            )
        if self.shape == "cylinder" and abs(self.size[0] - self.size[1]) > 1e-9:
            raise SceneError(
                f"object '{self.name}': a cylinder's size is [diameter, diameter, height], "
                f"got {list(self.size)}"
            )
        if (self.shape == "mesh") != bool(self.mesh):
            raise SceneError(f"object '{self.name}': a mesh file is given with shape 'mesh' (and only then)")
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise SceneError(f"object name {self.name!r}: use letters, digits, '-' and '_'")
        if any(s <= 0 for s in self.size):
            raise SceneError(f"object '{self.name}': size must be positive, got {self.size}")
        if self.mass <= 0:
            raise SceneError(f"object '{self.name}': mass must be positive, got {self.mass}")
        if self.friction <= 0:
            raise SceneError(f"object '{self.name}': friction must be positive, got {self.friction}")
        norm = math.sqrt(sum(q * q for q in self.quat))
        if abs(norm - 1) > 1e-3:
            raise SceneError(
                f"object '{self.name}': quat must be a unit quaternion (w, x, y, z), got {self.quat}"
            )

    @property
    def yaw(self) -> float:
        """The rotation about z, in radians (of an upright box: its heading)."""
        w, x, y, z = self.quat
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    @property
    def upright(self) -> bool:
        """Whether the box's z axis is the world's (it is rotated about z only)."""
        w, x, y, z = self.quat
        return abs(1 - 2 * (x * x + y * y) - 1) < 1e-3  # the box's z axis is the world's

    def footprint(self) -> tuple[float, float]:
        """Half-extents of the axis-aligned footprint of an upright box."""
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        hx, hy = self.size[0] / 2, self.size[1] / 2
        return (c * hx + s * hy, s * hx + c * hy)


@dataclass(frozen=True, slots=True)
class Region:
    """A flat area on the table (a sink, a stove): a thin coloured slab."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float]
    rgba: tuple[float, float, float, float] = (0.8, 0.2, 0.2, 1.0)
    height: float = 0.01

    def __post_init__(self) -> None:
        for f in ("center", "size", "rgba"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        object.__setattr__(self, "height", float(self.height))

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) is on the region (``margin`` in from its edges)."""
        return (
            abs(x - self.center[0]) <= self.size[0] / 2 - margin
            and abs(y - self.center[1]) <= self.size[1] / 2 - margin
        )


SceneObject = Box  # the same class: boxes, cylinders and meshes


@dataclass(frozen=True, slots=True)
class SupportArea:
    """A flat rectangle things can be put on: inside a container, on a shelf board."""

    support: str  # the geom the placed object stands on
    center: tuple[float, float]
    half: tuple[float, float]  # half-extents of the free floor
    top: float  # height of the surface


@dataclass(frozen=True, slots=True)
class Container:
    """A walled container (a bin, a tray) standing on the table: a floor and four walls."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float, float]  # outer extents; size[2] is the walls' height
    wall: float = 0.01  # wall thickness
    floor: float = 0.01  # floor thickness
    rgba: tuple[float, float, float, float] = (0.35, 0.45, 0.6, 1.0)

    def __post_init__(self) -> None:
        for f in ("center", "size", "rgba"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        if min(self.size[0], self.size[1]) <= 2 * self.wall or self.size[2] <= self.floor:
            raise SceneError(
                f"container '{self.name}': size {list(self.size)} leaves no room inside walls of "
                f"{self.wall:g}"
            )

    def parts(self, table_top: float) -> tuple[Box, ...]:
        """The floor and the four walls as boxes, standing on a table whose top is ``table_top``."""
        (cx, cy), (sx, sy, sz), w = self.center, self.size, self.wall
        z = table_top + sz / 2
        return (
            Box(
                f"{self.name}_floor",
                (sx - 2 * w, sy - 2 * w, self.floor),
                (cx, cy, table_top + self.floor / 2),
                rgba=self.rgba,
            ),
            Box(f"{self.name}_wall_n", (sx, w, sz), (cx, cy + sy / 2 - w / 2, z), rgba=self.rgba),
            Box(f"{self.name}_wall_s", (sx, w, sz), (cx, cy - sy / 2 + w / 2, z), rgba=self.rgba),
            Box(f"{self.name}_wall_e", (w, sy - 2 * w, sz), (cx + sx / 2 - w / 2, cy, z), rgba=self.rgba),
            Box(f"{self.name}_wall_w", (w, sy - 2 * w, sz), (cx - sx / 2 + w / 2, cy, z), rgba=self.rgba),
        )

    def area(self, table_top: float) -> SupportArea:
        """The free floor inside the walls."""
        w = self.wall
        half = (self.size[0] / 2 - w, self.size[1] / 2 - w)
        return SupportArea(f"{self.name}_floor", self.center, half, table_top + self.floor)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) is inside the walls (``margin`` further in)."""
        hx, hy = self.size[0] / 2 - self.wall - margin, self.size[1] / 2 - self.wall - margin
        return abs(x - self.center[0]) <= hx and abs(y - self.center[1]) <= hy


@dataclass(frozen=True, slots=True)
class Shelf:
    """A shelf standing on the table: two side panels, a back panel (on the side ``back`` names; the
    shelf opens towards the other) and ``levels`` boards evenly spaced up to its top. Level 0 is the
    table between the sides; level k >= 1 is the top of board k."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float, float]  # outer extents
    levels: int = 2
    board: float = 0.02  # board and panel thickness
    back: str = "+x"  # the side the back panel is on: +x, -x, +y or -y (open towards the opposite side)
    rgba: tuple[float, float, float, float] = (0.55, 0.42, 0.3, 1.0)

    def __post_init__(self) -> None:
        for f in ("center", "size", "rgba"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        if self.back not in ("+x", "-x", "+y", "-y"):
            raise SceneError(f"shelf '{self.name}': back must be +x, -x, +y or -y, got {self.back!r}")
        if self.levels < 1 or self.size[2] / self.levels <= self.board:
            raise SceneError(
                f"shelf '{self.name}': {self.levels} levels do not fit a height of {self.size[2]:g}"
            )

    def _frame(self):
        """Unit vector towards the back, and the shelf's depth and width along it and across it."""
        axis = 0 if self.back[1] == "x" else 1
        sign = 1.0 if self.back[0] == "+" else -1.0
        return axis, sign, self.size[axis], self.size[1 - axis]

    def _box(
        self, name: str, along: float, across: float, d_along: float, d_across: float, z: float, h: float
    ) -> Box:
        axis, _, _, _ = self._frame()
        c = [0.0, 0.0]
        c[axis], c[1 - axis] = self.center[axis] + along, self.center[1 - axis] + across
        s = [0.0, 0.0]
        s[axis], s[1 - axis] = d_along, d_across
        return Box(f"{self.name}_{name}", (s[0], s[1], h), (c[0], c[1], z), rgba=self.rgba)

    def parts(self, table_top: float) -> tuple[Box, ...]:
        """The side panels, the back and the boards as boxes, standing on a table whose top is
        ``table_top``."""
        _, sign, depth, width = self._frame()
        b, h = self.board, self.size[2]
        inner = width - 2 * b
        out = [
            self._box("side_l", 0.0, -(width / 2 - b / 2), depth, b, table_top + h / 2, h),
            self._box("side_r", 0.0, width / 2 - b / 2, depth, b, table_top + h / 2, h),
            self._box("back", sign * (depth / 2 - b / 2), 0.0, b, inner, table_top + h / 2, h),
        ]
        for k in range(1, self.levels + 1):
            top = table_top + k * h / self.levels
            out.append(self._box(f"board_{k}", -sign * b / 2, 0.0, depth - b, inner, top - b / 2, b))
        return tuple(out)

    def area(self, table_top: float, level: int) -> SupportArea:
        """The free surface of level ``level`` (0: the table under the lowest board)."""
        if not 0 <= level <= self.levels:
            raise SceneError(f"shelf '{self.name}': level {level} does not exist; use 0..{self.levels}")
        axis, sign, depth, width = self._frame()
        c = list(self.center)
        c[axis] -= sign * self.board / 2
        half = [0.0, 0.0]
        half[axis], half[1 - axis] = (depth - self.board) / 2, width / 2 - self.board
        top = table_top + level * self.size[2] / self.levels
        support = "table" if level == 0 else f"{self.name}_board_{level}"
        return SupportArea(support, (c[0], c[1]), (half[0], half[1]), top)


@dataclass(frozen=True, slots=True)
class Camera:
    """A view of the scene: the camera's position, the point it looks at, its vertical field of view
    in degrees."""

    name: str
    pos: tuple[float, float, float]
    lookat: tuple[float, float, float]
    fovy: float = 50.0

    def __post_init__(self) -> None:
        for f in ("pos", "lookat"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        object.__setattr__(self, "fovy", float(self.fovy))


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

    def __post_init__(self) -> None:
        try:
            robot = find_robot(self.robot)
        except RobotModelError as exc:
            raise SceneError(f"{self._where('robot')}: {exc}") from None
        widest = robot.open_width - GRIP_CLEARANCE
        for i, o in enumerate(self.objects):
            if min(o.size[0], o.size[1]) > widest:
                raise SceneError(
                    f"{self._where(f'objects[{i}]')}.size: '{o.name}' is {min(o.size[0], o.size[1]):.3f} m "
                    f"across at its narrowest, wider than the hand of robot '{robot.name}' grasps "
                    f"({widest:.3f} m); "
                    f"make it at most {widest:.3f} m wide in x or y, or use a robot with a wider hand"
                )
        names: set[str] = set()
        everything: tuple[Box | Region | Container | Shelf, ...] = (
            *self.objects,
            *self.fixtures,
            *self.regions,
            *self.containers,
            *self.shelves,
        )
        for b in (*everything, *self.fixture_parts()):
            if b.name in names:
                raise SceneError(f"{self._where('objects')}: name '{b.name}' is used twice")
            names.add(b.name)
        self.validate_layout()

    def _where(self, key: str) -> str:
        return f"{self.source}: {key}" if self.source else key

    @property
    def table_top(self) -> float:
        """The height of the table's top face, the working surface."""
        return self.table.pos[2] + self.table.size[2] / 2

    def fixture_parts(self) -> tuple[Box, ...]:
        """The boxes the containers and shelves are made of."""
        top = self.table_top
        holders: tuple[Container | Shelf, ...] = (*self.containers, *self.shelves)
        return tuple(p for f in holders for p in f.parts(top))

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

    def object(self, name: str) -> Box:
        """The free object called ``name``; ``KeyError`` if there is none."""
        return _named(self.objects, name)

    def region(self, name: str) -> Region:
        """The region called ``name``; ``KeyError`` if there is none."""
        return _named(self.regions, name)

    def validate_layout(self) -> None:
        """Upright, on the table, resting on a support, and no two boxes interpenetrating."""
        tx, ty = self.table.pos[0], self.table.pos[1]
        hx, hy = self.table.size[0] / 2, self.table.size[1] / 2
        top = self.table_top
        top_z = self.table_top
        holders: tuple[Container | Shelf, ...] = (*self.containers, *self.shelves)
        owner = {p.name: f.name for f in holders for p in f.parts(top_z)}
        boxes = [*self.objects, *self.fixtures, *self.fixture_parts()]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1 :]:
                if a.name in owner and owner[a.name] == owner.get(b.name):
                    continue  # the parts of one container or shelf meet by construction
                if _penetration(a, b) > OVERLAP_TOL:
                    raise SceneError(f"{self._where('objects')}: '{a.name}' and '{b.name}' overlap")
        for i, b in enumerate(boxes):
            n_obj, n_fix = len(self.objects), len(self.fixtures)
            kind = "objects" if i < n_obj else "fixtures" if i < n_obj + n_fix else "parts"
            where = self._where(f"{kind}[{b.name}]")
            if kind == "parts":  # name the container or shelf, which the scene file holds
                group = "containers" if any(c.name == owner[b.name] for c in self.containers) else "shelves"
                where = self._where(f"{group}[{owner[b.name]}]")
            if not b.upright:
                raise SceneError(
                    f"{where}.quat: only upright boxes (a rotation about z) are supported, got {b.quat}"
                )
            fx, fy = b.footprint()
            if abs(b.pos[0] - tx) + fx > hx + 1e-9 or abs(b.pos[1] - ty) + fy > hy + 1e-9:
                raise SceneError(
                    f"{where}.pos: ({b.pos[0]:.3f}, {b.pos[1]:.3f}) is outside the table "
                    f"(x {tx - hx:.3f}..{tx + hx:.3f}, y {ty - hy:.3f}..{ty + hy:.3f})"
                )
            bottom = b.pos[2] - b.size[2] / 2
            if bottom < top - OVERLAP_TOL:
                raise SceneError(f"{where}.pos: bottom z={bottom:.4f} is below the table top z={top:.4f}")
            supported = (
                kind == "parts"
                or abs(bottom - top) <= SUPPORT_TOL
                or any(
                    o is not b
                    and abs(bottom - (o.pos[2] + o.size[2] / 2)) <= SUPPORT_TOL
                    and _overlap_xy(b, o) > 0
                    for o in boxes
                )
                or any(
                    abs(bottom - (top + r.height)) <= SUPPORT_TOL and r.contains(b.pos[0], b.pos[1])
                    for r in self.regions
                )
            )  # on a region's slab
            if not supported:
                raise SceneError(
                    f"{where}.pos: the object floats (bottom z={bottom:.4f}); it must rest on the table "
                    f"top z={top:.4f} or on another object"
                )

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
        return {
            "version": SCENE_VERSION,
            "domain": self.domain,
            "robot": self.robot,
            "robot_base": list(self.robot_base),
            "table": box(self.table, False),
            "objects": [box(o, True) for o in self.objects],
            "fixtures": [box(f, False) for f in self.fixtures],
            "regions": [asdict(r) for r in self.regions],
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
        _check_header(data, pre)
        base_dir = Path(source).parent if source else Path(".")
        table, objects, fixtures = _boxes(data, pre, base_dir)
        containers, shelves = _holders(data, pre)
        regions = tuple(
            _region(r, f"{pre}regions[{i}]")
            for i, r in enumerate(_list(data.get("regions", []), f"{pre}regions"))
        )
        cameras = tuple(
            _camera(c, f"{pre}cameras[{i}]")
            for i, c in enumerate(_list(data.get("cameras", []), f"{pre}cameras"))
        )
        if "cameras" not in data:  # the four views around the table
            cameras = default_cameras(table)
        base = _vec(data.get("robot_base", [0, 0, 0]), 3, f"{pre}robot_base")
        return cls(
            robot=_robot(data["robot"], source),
            table=table,
            objects=objects,
            fixtures=fixtures,
            regions=regions,
            cameras=cameras,
            robot_base=base,  # type: ignore[arg-type]
            domain=_domain_ref(data.get("domain", ""), source),
            source=source,
            containers=containers,
            shelves=shelves,
        )


# the top-level fields of a scene file
_SCENE_FIELDS = frozenset(
    {
        "version",
        "domain",
        "robot",
        "robot_base",
        "table",
        "objects",
        "fixtures",
        "regions",
        "cameras",
        "containers",
        "shelves",
    }
)


def _check_header(data: object, pre: str) -> None:
    """A scene file's top level: an object of known fields, of this version, naming a robot (a
    string), a table and objects, and a string domain if any."""
    if not isinstance(data, Mapping):
        raise SceneError(f"{pre}expected a JSON object at the top level")
    _no_unknown(data, set(_SCENE_FIELDS), f"{pre}scene")
    version = data.get("version", SCENE_VERSION)
    if not _is_number(version) or version != SCENE_VERSION:
        raise SceneError(f"{pre}version: {_show(version)} is not supported; expected {SCENE_VERSION}")
    for req in ("robot", "table", "objects"):
        if req not in data:
            raise SceneError(f"{pre}missing field '{req}'")
    if not isinstance(data["robot"], str):
        valid = ", ".join(robot_names())
        raise SceneError(
            f"{pre}robot: expected a string, one of {valid} or a robot file's path; "
            f"got {_show(data['robot'])}"
        )
    if not isinstance(data.get("domain", ""), str):
        got = _show(data["domain"])
        raise SceneError(f"{pre}domain: expected a string (a shipped domain's name or ''), got {got}")


def _boxes(data: Mapping, pre: str, base_dir: Path) -> tuple[Box, tuple[Box, ...], tuple[Box, ...]]:
    """The scene's table, objects and fixtures (mesh files relative to ``base_dir``)."""
    table = _box(data["table"], f"{pre}table", full=False, name_default="table", shapes=False)
    objects = tuple(
        _box(o, f"{pre}objects[{i}]", full=True, base_dir=base_dir)
        for i, o in enumerate(_list(data["objects"], f"{pre}objects"))
    )
    fixture_list = _list(data.get("fixtures", []), f"{pre}fixtures")
    fixtures = tuple(
        _box(o, f"{pre}fixtures[{i}]", full=False, base_dir=base_dir) for i, o in enumerate(fixture_list)
    )
    return table, objects, fixtures


def _holders(data: Mapping, pre: str) -> tuple[tuple[Container, ...], tuple[Shelf, ...]]:
    """The scene's containers and shelves."""
    container_list = _list(data.get("containers", []), f"{pre}containers")
    containers = tuple(_container(c, f"{pre}containers[{i}]") for i, c in enumerate(container_list))
    shelves = tuple(
        _shelf(c, f"{pre}shelves[{i}]") for i, c in enumerate(_list(data.get("shelves", []), f"{pre}shelves"))
    )
    return containers, shelves


def _domain_ref(domain: str, source: str) -> str:
    """The scene's domain: a catalogue name as written, or a domain folder's path (anything with a
    ``/`` or starting with ``.``), made absolute relative to the scene file ``source``."""
    is_path = "/" in domain or domain.startswith(".")
    if is_path and source and not Path(domain).is_absolute():
        return str((Path(source).parent / domain).resolve())
    return domain


def _robot(robot: str, source: str) -> str:
    """The scene's robot: a registered name, or a robot file's path (made absolute, relative to the
    scene file ``source``)."""
    if is_robot_path(robot) and source and not Path(robot).is_absolute():
        return str((Path(source).parent / robot).resolve())
    return robot


def _no_unknown(d: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SceneError(f"{where}: unknown field '{unknown[0]}'; valid fields: {', '.join(sorted(allowed))}")


def _list(v, where: str) -> list:
    if not isinstance(v, list):
        raise SceneError(f"{where}: expected a list, got {type(v).__name__}")
    return v


def _box(
    d: object,
    where: str,
    full: bool,
    name_default: str | None = None,
    shapes: bool = True,
    base_dir: Path = Path("."),
) -> Box:
    """The box ``d`` describes at ``where``; ``full``: it has a mass and a friction (a free object);
    ``shapes``: it may be a cylinder or a mesh (file relative to ``base_dir``)."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, size, pos, ...")
    allowed = {"name", "size", "pos", "quat", "rgba"} | ({"mass", "friction"} if full else set())
    if shapes:
        allowed |= {"shape", "mesh", "scale"}
    _no_unknown(d, allowed, where)
    name = _name(d, where, name_default)
    shape = d.get("shape", "box")
    if shape not in SHAPES:
        raise SceneError(f"{where}.shape: expected one of {', '.join(SHAPES)}, got {_show(shape)}")
    kw: dict = {"shape": shape}
    if shape == "mesh":
        d, mesh, scale = _mesh(d, where, base_dir)
        kw.update(mesh=mesh, scale=scale)
    elif "mesh" in d or "scale" in d:
        raise SceneError(
            f"{where}.mesh: only an object with shape 'mesh' has a mesh file (this one is a {shape})"
        )
    for req in ("size", "pos"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    if full:
        kw["mass"] = _number(d, "mass", 0.1, where)
        kw["friction"] = _number(d, "friction", 1.0, where)
    return _made_box(d, where, name, _box_size(d, where, shape), kw)


def _mesh(d: Mapping, where: str, base_dir: Path) -> tuple[Mapping, str, float]:
    """A mesh object's fields with its size set to the mesh file's bounding box (a given size must
    match it), the file's resolved path and the scale."""
    if not isinstance(d.get("mesh"), str) or not d["mesh"]:
        got = _show(d.get("mesh"))
        raise SceneError(f"{where}.mesh: expected the path of an OBJ or STL file, got {got}")
    mesh = Path(d["mesh"])
    mesh = mesh if mesh.is_absolute() else (base_dir / mesh).resolve()
    scale = _number(d, "scale", 1.0, where)
    lo, hi = mesh_bounds(mesh, scale, f"{where}.mesh")
    computed = [float(v) for v in hi - lo]
    given = _vec(d["size"], 3, f"{where}.size") if "size" in d else computed
    if any(abs(a - b) > 5e-4 for a, b in zip(given, computed)):
        raise SceneError(
            f"{where}.size: {_show(d['size'])} is not the mesh's bounding box {computed}; leave it out"
        )
    return {**d, "size": computed}, str(mesh), scale


def _box_size(d: Mapping, where: str, shape: str) -> tuple[float, ...]:
    """``d["size"]``: three positive extents, the first two equal for a cylinder."""
    size = _vec(d["size"], 3, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    if shape == "cylinder" and size[0] != size[1]:
        raise SceneError(f"{where}.size: a cylinder's size is [diameter, diameter, height], got {list(size)}")
    return size


def _made_box(d: Mapping, where: str, name: str, size: tuple[float, ...], kw: dict) -> Box:
    """The box ``name`` of ``size`` at ``d``'s pose and colour; a failing check of the box itself
    is reported at ``where``."""
    try:
        return Box(
            name=name,
            size=size,  # type: ignore[arg-type]
            pos=_vec(d["pos"], 3, f"{where}.pos"),  # type: ignore[arg-type]
            quat=_vec(d.get("quat", [1, 0, 0, 0]), 4, f"{where}.quat"),  # type: ignore[arg-type]
            rgba=_rgba(d, [0.6, 0.6, 0.6, 1], where),  # type: ignore[arg-type]
            **kw,
        )
    except SceneError as exc:
        if str(exc).startswith(where):
            raise
        raise SceneError(f"{where}: {exc}") from None


def _region(d, where: str) -> Region:
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, center, size")
    _no_unknown(d, {"name", "center", "size", "rgba", "height"}, where)
    for req in ("name", "center", "size"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    size = _vec(d["size"], 2, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    return Region(
        _name(d, where),
        _vec(d["center"], 2, f"{where}.center"),  # type: ignore[arg-type]
        size,  # type: ignore[arg-type]
        _rgba(d, [0.8, 0.2, 0.2, 1], where),  # type: ignore[arg-type]
        _number(d, "height", 0.01, where),
    )


def _container(d, where: str) -> Container:
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, center, size")
    _no_unknown(d, {"name", "center", "size", "wall", "floor", "rgba"}, where)
    for req in ("name", "center", "size"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    size = _vec(d["size"], 3, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    try:
        center = _vec(d["center"], 2, f"{where}.center")
        wall, floor = _number(d, "wall", 0.01, where), _number(d, "floor", 0.01, where)
        rgba = _rgba(d, [0.35, 0.45, 0.6, 1], where)
        return Container(_name(d, where), center, size, wall, floor, rgba)  # type: ignore[arg-type]
    except SceneError as exc:
        raise SceneError(f"{where}.size: {exc}") from None


def _shelf(d, where: str) -> Shelf:
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, center, size")
    _no_unknown(d, {"name", "center", "size", "levels", "board", "back", "rgba"}, where)
    for req in ("name", "center", "size"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    size = _vec(d["size"], 3, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    levels = d.get("levels", 2)
    if not isinstance(levels, int) or isinstance(levels, bool) or levels < 1:
        raise SceneError(f"{where}.levels: expected a whole number of at least 1, got {_show(levels)}")
    back = d.get("back", "+x")
    if back not in ("+x", "-x", "+y", "-y"):
        raise SceneError(f"{where}.back: expected '+x', '-x', '+y' or '-y', got {_show(back)}")
    try:
        center = _vec(d["center"], 2, f"{where}.center")
        board, rgba = _number(d, "board", 0.02, where), _rgba(d, [0.55, 0.42, 0.3, 1], where)
        return Shelf(_name(d, where), center, size, levels, board, back, rgba)  # type: ignore[arg-type]
    except SceneError as exc:
        raise SceneError(f"{where}: {exc}") from None


def _camera(d, where: str) -> Camera:
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, pos, lookat")
    _no_unknown(d, {"name", "pos", "lookat", "fovy"}, where)
    for req in ("name", "pos", "lookat"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    pos, lookat = _vec(d["pos"], 3, f"{where}.pos"), _vec(d["lookat"], 3, f"{where}.lookat")
    if pos == lookat:
        raise SceneError(f"{where}.lookat: must differ from pos, got {lookat}")
    fovy = _number(d, "fovy", 50.0, where, 0.0, 180.0)
    return Camera(_name(d, where), pos, lookat, fovy)  # type: ignore[arg-type]


def _overlap_xy(a: Box, b: Box) -> float:
    ax, ay = a.footprint()
    bx, by = b.footprint()
    ox = min(a.pos[0] + ax, b.pos[0] + bx) - max(a.pos[0] - ax, b.pos[0] - bx)
    oy = min(a.pos[1] + ay, b.pos[1] + by) - max(a.pos[1] - ay, b.pos[1] - by)
    return min(ox, oy)


def _penetration(a: Box, b: Box) -> float:
    """Depth of overlap of the two boxes' axis-aligned bounds (<= 0: apart or touching)."""
    oz = min(a.pos[2] + a.size[2] / 2, b.pos[2] + b.size[2] / 2) - max(
        a.pos[2] - a.size[2] / 2, b.pos[2] - b.size[2] / 2
    )
    return min(_overlap_xy(a, b), oz)


class _HasName(Protocol):
    @property
    def name(self) -> str: ...


_T = TypeVar("_T", bound=_HasName)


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
