"""Reading a scene file's JSON: each field checked, the error naming it (``objects[2].size: ...``)
and what would be valid.

:meth:`Scene.from_dict <kinotamp.world.scene.description.Scene.from_dict>` reads a file's top level
with :func:`check_header`, its boxes with :func:`boxes`, its containers and shelves with
:func:`holders`, its regions and cameras with :func:`region` and :func:`camera`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import cast

from kinotamp.errors import SceneError
from kinotamp.world.meshes import mesh_bounds
from kinotamp.world.robot_registry import is_robot_path, robot_names
from kinotamp.world.scene.parts import DIRECTIONS, SHAPES, Box, Camera, Container, Drawer, Region, Shelf

__all__ = [
    "SCENE_VERSION",
    "check_header",
    "boxes",
    "holders",
    "region",
    "camera",
    "vec",
    "as_list",
    "robot",
    "domain_ref",
]

SCENE_VERSION = 1


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def vec(value: object, n: int, where: str) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats; ``SceneError`` at ``where`` when it is not a list of ``n``
    finite numbers."""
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
    rgba = vec(d.get("rgba", default), 4, f"{where}.rgba")
    if not all(0 <= c <= 1 for c in rgba):
        raise SceneError(f"{where}.rgba: each value must be from 0 to 1, got {_show(d.get('rgba'))}")
    return rgba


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
        "drawers",
    }
)


def check_header(data: object, pre: str) -> None:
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


def boxes(data: Mapping, pre: str, base_dir: Path) -> tuple[Box, tuple[Box, ...], tuple[Box, ...]]:
    """The scene's table, objects and fixtures (mesh files relative to ``base_dir``)."""
    table = _box(data["table"], f"{pre}table", full=False, name_default="table", shapes=False)
    objects = tuple(
        _box(o, f"{pre}objects[{i}]", full=True, base_dir=base_dir)
        for i, o in enumerate(as_list(data["objects"], f"{pre}objects"))
    )
    fixture_list = as_list(data.get("fixtures", []), f"{pre}fixtures")
    fixtures = tuple(
        _box(o, f"{pre}fixtures[{i}]", full=False, base_dir=base_dir) for i, o in enumerate(fixture_list)
    )
    return table, objects, fixtures


def holders(data: Mapping, pre: str) -> tuple[tuple[Container, ...], tuple[Shelf, ...]]:
    """The scene's containers and shelves."""
    container_list = as_list(data.get("containers", []), f"{pre}containers")
    containers = tuple(_container(c, f"{pre}containers[{i}]") for i, c in enumerate(container_list))
    shelves = tuple(
        _shelf(c, f"{pre}shelves[{i}]")
        for i, c in enumerate(as_list(data.get("shelves", []), f"{pre}shelves"))
    )
    return containers, shelves


def drawers(data: Mapping, pre: str) -> tuple[Drawer, ...]:
    """The scene's drawers (each a cabinet with one drawer on a slide joint)."""
    return tuple(
        _drawer(c, f"{pre}drawers[{i}]")
        for i, c in enumerate(as_list(data.get("drawers", []), f"{pre}drawers"))
    )


# a drawer's numeric fields and their defaults, as the Drawer class has them (open_at < 0: 0.75 of
# the travel)
_DRAWER_NUMBERS: dict[str, float] = {
    f.name: cast(float, f.default)
    for f in dataclasses.fields(Drawer)
    if f.name in ("travel", "opening", "open_at", "closed_at", "board", "wall", "handle")
}


def _drawer(d, where: str) -> Drawer:
    size = _holder_size(d, {"name", "center", "size", "front", "rgba", *_DRAWER_NUMBERS}, where)
    front = d.get("front", "-x")
    if front not in DIRECTIONS:
        raise SceneError(
            f"{where}.front: expected one of {', '.join(map(repr, DIRECTIONS))}, got {_show(front)}"
        )
    center = vec(d["center"], 2, f"{where}.center")
    nums = {k: _number(d, k, v, where, -math.inf) for k, v in _DRAWER_NUMBERS.items()}
    rgba = _rgba(d, [0.62, 0.5, 0.38, 1], where)
    name = _name(d, where)
    try:
        drawer = Drawer(name, center, size, front, rgba=rgba, **nums)  # type: ignore[arg-type]
    except SceneError as exc:  # "drawer 'NAME'.FIELD: ..." -> "WHERE.FIELD: ..."
        raise SceneError(str(exc).replace(f"drawer '{name}'", where, 1)) from None
    try:
        drawer.parts(0.0), drawer.drawer_parts(0.0)
    except SceneError as exc:  # a part its numbers cannot make
        raise SceneError(f"{where}: {exc}") from None
    return drawer


def domain_ref(domain: str, source: str) -> str:
    """The scene's domain: a domain folder's path (anything with a ``/`` or starting with ``.``, or
    the name of a folder with a ``binding.toml`` beside the scene file), made absolute relative to
    the scene file ``source``; else a catalogue name, as written."""
    if not domain or not source or Path(domain).is_absolute():
        return domain
    beside = Path(source).parent / domain
    if "/" in domain or domain.startswith(".") or (beside / "binding.toml").is_file():
        return str(beside.resolve())
    return domain


def robot(robot: str, source: str) -> str:
    """The scene's robot: a registered name, or a robot file's path (made absolute, relative to the
    scene file ``source``)."""
    if is_robot_path(robot) and source and not Path(robot).is_absolute():
        return str((Path(source).parent / robot).resolve())
    return robot


def _no_unknown(d: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SceneError(f"{where}: unknown field '{unknown[0]}'; valid fields: {', '.join(sorted(allowed))}")


def as_list(v: object, where: str) -> list:
    """``v``, which must be a list (``SceneError`` at ``where`` otherwise)."""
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
    given = vec(d["size"], 3, f"{where}.size") if "size" in d else computed
    if any(abs(a - b) > 5e-4 for a, b in zip(given, computed)):
        raise SceneError(
            f"{where}.size: {_show(d['size'])} is not the mesh's bounding box {computed}; leave it out"
        )
    return {**d, "size": computed}, str(mesh), scale


def _box_size(d: Mapping, where: str, shape: str) -> tuple[float, ...]:
    """``d["size"]``: three positive extents, the first two equal for a cylinder."""
    size = vec(d["size"], 3, f"{where}.size")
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
            pos=vec(d["pos"], 3, f"{where}.pos"),  # type: ignore[arg-type]
            quat=vec(d.get("quat", [1, 0, 0, 0]), 4, f"{where}.quat"),  # type: ignore[arg-type]
            rgba=_rgba(d, [0.6, 0.6, 0.6, 1], where),  # type: ignore[arg-type]
            **kw,
        )
    except SceneError as exc:
        if str(exc).startswith(where):
            raise
        raise SceneError(f"{where}: {exc}") from None


_REGION_GAP = next(cast(float, f.default) for f in dataclasses.fields(Region) if f.name == "gap")


def region(d: object, where: str) -> Region:
    """The region ``d`` describes at ``where`` (name, center, size, rgba, height, gap, thickness)."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, center, size")
    _no_unknown(d, {"name", "center", "size", "rgba", "height", "gap", "thickness"}, where)
    for req in ("name", "center", "size"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    size = vec(d["size"], 2, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    height = _number(d, "height", 0.01, where, -math.inf)
    if height < 0:
        raise SceneError(
            f"{where}.height: must be 0 (a flat marking on the table) or positive, got {height:g}"
        )
    gap = _number(d, "gap", _REGION_GAP, where)
    thickness = _number(d, "thickness", 0.0, where, -math.inf)
    if thickness < 0:
        raise SceneError(f"{where}.thickness: must be 0 (down to the table) or positive, got {thickness:g}")
    return Region(
        _name(d, where),
        vec(d["center"], 2, f"{where}.center"),  # type: ignore[arg-type]
        size,  # type: ignore[arg-type]
        _rgba(d, [0.8, 0.2, 0.2, 1], where),  # type: ignore[arg-type]
        height,
        gap,
        thickness,
    )


def _holder_size(d: object, allowed: set[str], where: str) -> tuple[float, ...]:
    """The outer ``size`` of a container, shelf or drawer ``d``: an object of the ``allowed``
    fields with a name, a centre and three positive extents."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, center, size")
    _no_unknown(d, allowed, where)
    for req in ("name", "center", "size"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    size = vec(d["size"], 3, f"{where}.size")
    if not all(v > 0 for v in size):
        raise SceneError(f"{where}.size: must be positive, got {size}")
    return size


def _container(d, where: str) -> Container:
    size = _holder_size(d, {"name", "center", "size", "wall", "floor", "rgba"}, where)
    try:
        center = vec(d["center"], 2, f"{where}.center")
        wall, floor = _number(d, "wall", 0.01, where), _number(d, "floor", 0.01, where)
        rgba = _rgba(d, [0.35, 0.45, 0.6, 1], where)
        return Container(_name(d, where), center, size, wall, floor, rgba)  # type: ignore[arg-type]
    except SceneError as exc:
        raise SceneError(f"{where}.size: {exc}") from None


def _shelf(d, where: str) -> Shelf:
    size = _holder_size(d, {"name", "center", "size", "levels", "board", "back", "rgba"}, where)
    levels = d.get("levels", 2)
    if not isinstance(levels, int) or isinstance(levels, bool) or levels < 1:
        raise SceneError(f"{where}.levels: expected a whole number of at least 1, got {_show(levels)}")
    back = d.get("back", "+x")
    if back not in ("+x", "-x", "+y", "-y"):
        raise SceneError(f"{where}.back: expected '+x', '-x', '+y' or '-y', got {_show(back)}")
    try:
        center = vec(d["center"], 2, f"{where}.center")
        board, rgba = _number(d, "board", 0.02, where), _rgba(d, [0.55, 0.42, 0.3, 1], where)
        return Shelf(_name(d, where), center, size, levels, board, back, rgba)  # type: ignore[arg-type]
    except SceneError as exc:
        raise SceneError(f"{where}: {exc}") from None


def camera(d: object, where: str) -> Camera:
    """The camera ``d`` describes at ``where`` (name, pos, lookat, fovy)."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: expected an object with name, pos, lookat")
    _no_unknown(d, {"name", "pos", "lookat", "fovy"}, where)
    for req in ("name", "pos", "lookat"):
        if req not in d:
            raise SceneError(f"{where}: missing field '{req}'")
    pos, lookat = vec(d["pos"], 3, f"{where}.pos"), vec(d["lookat"], 3, f"{where}.lookat")
    if pos == lookat:
        raise SceneError(f"{where}.lookat: must differ from pos, got {lookat}")
    fovy = _number(d, "fovy", 50.0, where, 0.0, 180.0)
    return Camera(_name(d, where), pos, lookat, fovy)  # type: ignore[arg-type]
