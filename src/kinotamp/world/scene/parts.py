"""The things a scene holds, as values: boxes (objects and fixtures), regions, containers, shelves,
the flat areas inside them things are put on, and cameras.

Sizes are full extents in metres (a cylinder's are its bounding box: diameter, diameter, height; a
mesh's are its file's bounding box, scaled); quaternions are (w, x, y, z) as in MuJoCo. Each value
checks itself in ``__post_init__`` (a :class:`~kinotamp.errors.SceneError` naming it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kinotamp.errors import SceneError

__all__ = [
    "Box",
    "SceneObject",
    "SHAPES",
    "Region",
    "Container",
    "Shelf",
    "Drawer",
    "DIRECTIONS",
    "SupportArea",
    "Camera",
    "default_cameras",
    "yaw_quat",
]

SHAPES = ("box", "cylinder", "mesh")
DIRECTIONS = ("+x", "-x", "+y", "-y")  # the sides a shelf's back or a drawer's front may face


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
    """A flat area on the table (a sink, a stove): a thin coloured slab, or with ``height`` 0 a
    marking on the table top itself (nothing to collide with: objects can be pushed onto it)."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float]
    rgba: tuple[float, float, float, float] = (0.8, 0.2, 0.2, 1.0)
    height: float = 0.01
    gap: float = 0.01  # m of free room kept between things put on it
    # m: how thick the slab is under its top; 0: down to the table (a shelf-like ledge of a
    # fixture, a cabinet's top, is thin, with room under it)
    thickness: float = 0.0

    def __post_init__(self) -> None:
        for f in ("center", "size", "rgba"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "gap", float(self.gap))
        object.__setattr__(self, "thickness", float(self.thickness))
        if self.thickness < 0:
            raise SceneError(f"region '{self.name}': thickness must be 0 (down to the table) or positive")

    @property
    def slab(self) -> float:
        """How thick its slab is: ``thickness``, or its ``height`` (down to the table)."""
        return min(self.thickness, self.height) if self.thickness > 0 else self.height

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
class Drawer:
    """A cabinet standing on the table with one drawer that slides out of its front on a slide
    joint (``{name}_slide``, 0 closed, ``travel`` fully out). The cabinet (bottom, top, sides,
    back) is fixed; the drawer (floor, front panel, low walls and a bar handle in front of the
    panel) moves. ``open_at`` and ``closed_at`` are the joint values past which the drawer counts as
    open and below which as closed (the ``open`` and ``closed`` tests); ``opening``, where it starts.

    Directions in the cabinet's frame: ``u`` points out of the front (the side ``front`` names),
    ``v`` across it (``u`` turned +90 degrees about z)."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float, float]  # outer extents: depth along u, width along v, height
    front: str = "-x"
    travel: float = 0.2
    opening: float = 0.0
    open_at: float = -1.0  # < 0: 0.75 of the travel
    closed_at: float = 0.01
    board: float = 0.012  # panel thickness
    wall: float = 0.05  # how high the drawer's own walls stand above its floor
    handle: float = 0.8  # the handle's height on the front panel, as a fraction of the panel's
    rgba: tuple[float, float, float, float] = (0.62, 0.5, 0.38, 1.0)

    GAP = 0.003  # m between the drawer and the cabinet, each side
    STANDOFF = 0.035  # m from the front panel to the handle bar's axis
    BAR = 0.012  # m, the handle bar's square section

    def __post_init__(self) -> None:
        for f in ("center", "size", "rgba"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        for f in ("travel", "opening", "open_at", "closed_at", "board", "wall", "handle"):
            object.__setattr__(self, f, float(getattr(self, f)))
        if self.open_at < 0:
            object.__setattr__(self, "open_at", round(0.75 * self.travel, 6))
        where = f"drawer '{self.name}'"
        if self.front not in DIRECTIONS:
            raise SceneError(f"{where}.front: must be one of {', '.join(DIRECTIONS)}, got {self.front!r}")
        d, w, h = self.size
        b = self.board
        if not b > 0:
            raise SceneError(f"{where}.board: must be positive, got {b:g}")
        if min(d, w, h) <= 4 * b + 2 * self.GAP:
            raise SceneError(f"{where}.size: {list(self.size)} leaves no room inside panels of {b:g}")
        if not 0 < self.travel <= d - 2 * b:
            raise SceneError(
                f"{where}.travel: must be in (0, {d - 2 * b:.3f}] (the cabinet's inner depth), "
                f"got {self.travel:g}"
            )
        for f in ("opening", "open_at", "closed_at"):
            v = getattr(self, f)
            if not 0 <= v <= self.travel:
                raise SceneError(
                    f"{where}.{f}: {v:g} is outside the slide joint's range [0, {self.travel:g}]"
                )
        if self.closed_at >= self.open_at:
            raise SceneError(
                f"{where}.closed_at: {self.closed_at:g} must be below open_at ({self.open_at:g})"
            )
        if not 0 < self.wall <= self.inner_height:
            raise SceneError(f"{where}.wall: must be in (0, {self.inner_height:.3f}], got {self.wall:g}")
        if not 0.2 <= self.handle <= 0.9:
            raise SceneError(f"{where}.handle: must be between 0.2 and 0.9 of the panel, got {self.handle:g}")

    # -- the frame ----------------------------------------------------------------------------

    @property
    def u(self) -> tuple[float, float]:
        """The unit vector out of the front, in the table plane."""
        s = 1.0 if self.front[0] == "+" else -1.0
        return (s, 0.0) if self.front[1] == "x" else (0.0, s)

    @property
    def v(self) -> tuple[float, float]:
        """The unit vector across the front."""
        ux, uy = self.u
        return (-uy, ux)

    def at(self, along: float, across: float) -> tuple[float, float]:
        """The table point ``along`` u and ``across`` v from the cabinet's centre."""
        (ux, uy), (vx, vy) = self.u, self.v
        return (self.center[0] + along * ux + across * vx, self.center[1] + along * uy + across * vy)

    def _box(self, name: str, along: float, across: float, du: float, dv: float, z: float, h: float) -> Box:
        x, y = self.at(along, across)
        sx, sy = (du, dv) if self.front[1] == "x" else (dv, du)
        return Box(f"{self.name}_{name}", (sx, sy, h), (x, y, z), rgba=self.rgba)

    @property
    def handle_length(self) -> float:
        """The handle bar's length along v: 12 cm, or 0.6 of the drawer's width if that is less."""
        return min(0.12, 0.6 * (self.size[1] - 2 * self.board - 2 * self.GAP))

    @property
    def inner_height(self) -> float:
        """The height of the drawer's front panel (the cabinet's opening less the gaps)."""
        return self.size[2] - 2 * self.board - 2 * self.GAP

    # -- the parts ----------------------------------------------------------------------------

    def parts(self, table_top: float) -> tuple[Box, ...]:
        """The cabinet's fixed panels: bottom, top, the two sides and the back."""
        d, w, h = self.size
        b = self.board
        inner = h - 2 * b
        return (
            self._box("bottom", 0.0, 0.0, d, w, table_top + b / 2, b),
            self._box("top", 0.0, 0.0, d, w, table_top + h - b / 2, b),
            self._box("side_l", 0.0, w / 2 - b / 2, d, b, table_top + b + inner / 2, inner),
            self._box("side_r", 0.0, -(w / 2 - b / 2), d, b, table_top + b + inner / 2, inner),
            self._box("back", -(d / 2 - b / 2), 0.0, b, w - 2 * b, table_top + b + inner / 2, inner),
        )

    def drawer_parts(self, table_top: float, q: float | None = None) -> tuple[Box, ...]:
        """The drawer's boxes at joint value ``q`` (default: ``opening``): the floor (``_floor``, what
        things stand on), the front panel, the two side walls, the back wall, the handle bar and
        its two posts."""
        q = self.opening if q is None else q
        d, w, _ = self.size
        b, g = self.board, self.GAP
        dw = w - 2 * b - 2 * g  # the drawer's width
        front = d / 2 - b / 2 + q  # the front panel's centre along u
        back = -(d / 2 - b - g) + q  # the drawer's back face along u
        length = (front - b / 2) - back  # the floor behind the panel
        z0 = table_top + b + g  # the drawer's underside
        ph = self.inner_height
        bar_z = z0 + self.handle * ph
        bar_len = self.handle_length
        stand = front + b / 2 + self.STANDOFF
        post = self.STANDOFF - self.BAR / 2
        return (
            self._box("floor", back + length / 2, 0.0, length, dw, z0 + b / 2, b),
            self._box("front", front, 0.0, b, dw, z0 + ph / 2, ph),
            self._box(
                "wall_l", back + length / 2, dw / 2 - b / 2, length, b, z0 + b + self.wall / 2, self.wall
            ),
            self._box(
                "wall_r", back + length / 2, -(dw / 2 - b / 2), length, b, z0 + b + self.wall / 2, self.wall
            ),
            self._box("wall_b", back + b / 2, 0.0, b, dw - 2 * b, z0 + b + self.wall / 2, self.wall),
            self._box("handle", stand, 0.0, self.BAR, bar_len, bar_z, self.BAR),
            self._box(
                "post_l",
                front + b / 2 + post / 2,
                bar_len / 2 - self.BAR / 2,
                post,
                self.BAR,
                bar_z,
                self.BAR,
            ),
            self._box(
                "post_r",
                front + b / 2 + post / 2,
                -(bar_len / 2 - self.BAR / 2),
                post,
                self.BAR,
                bar_z,
                self.BAR,
            ),
        )

    def area(self, table_top: float, q: float | None = None, exposed: bool = False) -> SupportArea:
        """The free floor inside the drawer's walls at joint value ``q``; with ``exposed``, only the
        part of it outside the cabinet (where a hand from above can reach)."""
        q = self.opening if q is None else q
        d, w, _ = self.size
        b, g = self.board, self.GAP
        lo = -(d / 2 - b - g) + q + b  # inside the back wall
        hi = d / 2 - b + q  # behind the front panel
        if exposed:
            lo = max(lo, d / 2)
        half_v = (w - 2 * b - 2 * g) / 2 - b
        mid = (lo + hi) / 2
        half = (max(0.0, hi - lo) / 2, half_v)
        if self.front[1] == "y":
            half = (half[1], half[0])
        return SupportArea(f"{self.name}_floor", self.at(mid, 0.0), half, table_top + b + g + b)

    def contains(self, x: float, y: float, q: float | None = None, margin: float = 0.0) -> bool:
        """Whether (x, y) is over the drawer's floor inside its walls at joint value ``q``."""
        a = self.area(0.0, q)
        return abs(x - a.center[0]) <= a.half[0] - margin and abs(y - a.center[1]) <= a.half[1] - margin

    def handle_axis(self) -> tuple[float, float, float]:
        """The handle bar's long axis (v, horizontal)."""
        return (*self.v, 0.0)
