"""kinotamp's own copy of a LIBERO task's scene: the planner's :class:`~kinotamp.world.scene.Scene`
read off the task's compiled MJCF in its initial state (what :mod:`kinotamp.libero.worker`
exports), so that kinotamp plans in the scene LIBERO simulates.

- The robot: kinotamp's ``panda-robosuite`` (the same arm kinematics as robosuite's Panda, checked
  by :func:`arm_frame_error`, and its fingers mounted where robosuite's gripper has them) with its
  base where LIBERO's ``robot0_link0`` is.
- The table: the static geom the objects stand on, by vote (the highest support under each):
  LIBERO's table collision box, the living room's table fixture (its bounding box), or the floor
  (a slab whose top is the floor plane's) for the floor scenes.
- Each movable object: the convex hull of its own collision geoms (LIBERO builds its objects of
  many boxes), written as a point-cloud OBJ file, in a frame with the world's z axis and the
  object's heading; its mass is the body's.
- A goal container (an object whose contain region an ``In`` goal names, LIBERO's basket): planned
  as a drop. kinotamp's copy is a static block with the container's footprint whose top is its
  walls' top (the hand never goes lower there), and on it a region with the footprint of LIBERO's
  contain region, 2 cm higher: an object put "in" the container is released standing on that
  region, above the walls, and falls in. LIBERO's In asks that it touch the container and that
  its centre be inside the contain region.
- The fixtures: every other static collision geom within 1.5 m of the robot's base (cabinets, a
  stove, a table's other parts) as a static box: a box as itself, any other shape as its
  bounding box.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import mujoco
import numpy as np

from kinotamp.libero.bddl_task import LiberoError
from kinotamp.motion.placements import turned_extents
from kinotamp.world.robot_registry import find_robot
from kinotamp.world.scene import Box, Region, Scene, default_cameras
from kinotamp.world.scene.description import GRIP_CLEARANCE

__all__ = ["LiberoScene", "scene_from_export", "collision_points", "arm_frame_error", "ROBOT"]

ROBOT = "panda-robosuite"  # the Panda with robosuite's finger mount (robot_files/panda-robosuite.toml)
_FLOOR_TOP = 0.0
# m: the drop region's top above the container block's (more than a placement's 1 cm clearance)
_DROP_ABOVE = 0.02
# m of free room between things dropped into a container (they fall in and may touch there; a
# region's default is 1 cm, and two of LIBERO's 6.3 cm cans then do not fit its basket's 13.5 cm)
_DROP_GAP = 0.003
# m a dropped object's footprint may reach over a container's inner wall face: about half the
# basket's 1.3 cm walls, so it tips in (on libero_object task 8, tuning state 1, the pudding was let
# go 1.3 cm over the wall and rested on it); none, and two of the cans no longer fit
_OVERHANG = 0.006


@dataclass(frozen=True, slots=True)
class LiberoScene:
    """The planner's scene and what ties it to LIBERO's: each scene object's LIBERO body, the
    containers' LIBERO objects, the arm joints' names in LIBERO's model."""

    scene: Scene
    bodies: dict[str, str]  # scene object -> LIBERO body
    containers: dict[str, str] = field(default_factory=dict)  # scene container -> LIBERO object
    libero_arm: tuple[str, ...] = ()


def _model(export: dict) -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(export["mjcf"])
    d = mujoco.MjData(m)
    d.qpos[:] = export["qpos"]
    mujoco.mj_forward(m, d)
    return m, d


def _collides(m: mujoco.MjModel, g: int) -> bool:
    return bool(m.geom_contype[g] or m.geom_conaffinity[g])


def _subtree(m: mujoco.MjModel, root: int) -> list[int]:
    out = []
    for b in range(m.nbody):
        i = b
        while i > 0 and i != root:
            i = int(m.body_parentid[i])
        if i == root:
            out.append(b)
    return out


def collision_points(m: mujoco.MjModel, d: mujoco.MjData, geoms: list[int]) -> np.ndarray:
    """(N, 3) world points whose convex hull is that of the geoms: a box's eight corners, a
    mesh's vertices, the corners of any other geom's bounding box."""
    pts = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    for g in geoms:
        r, p = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            k = int(m.geom_dataid[g])
            a, n = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            local = m.mesh_vert[a : a + n]
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            local = signs * m.geom_size[g]
        else:
            local = m.geom_aabb[g, :3] + signs * m.geom_aabb[g, 3:]
        pts.append(p + local @ r.T)
    return np.concatenate(pts)


def _yaw_of(mat: np.ndarray) -> float:
    """The heading of a rotation: the angle of its x axis (or y, when x points up) in the plane."""
    ax = mat[:, 0] if abs(mat[2, 0]) < 0.9 else mat[:, 1]
    return math.atan2(ax[1], ax[0])


def _heading_frame(pts: np.ndarray, yaw: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """World points in a frame with the world's z axis turned by ``yaw`` and centred on their
    bounding box: (yaw, the points in that frame, the box's centre in the world, its extents)."""
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    local = pts @ rz  # R^T p for each row
    lo, hi = local.min(0), local.max(0)
    return yaw, local - (lo + hi) / 2, rz @ ((lo + hi) / 2), hi - lo


def lo_z(centre: np.ndarray, size: np.ndarray) -> float:
    """The bottom of a box of extents ``size`` centred at ``centre``."""
    return float(centre[2] - size[2] / 2)


def _collision_geoms(m: mujoco.MjModel, root: int) -> list[int]:
    """The geoms that collide of body ``root`` and the bodies below it."""
    subtree = _subtree(m, root)
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] in subtree and _collides(m, g)]


def _inner_half(m: mujoco.MjModel, d: mujoco.MjData, root: int, at: np.ndarray) -> np.ndarray:
    """The half-extents, in x and y about ``at``, of the opening inside a container's walls: each
    of the container's collision geoms that lies wholly to one side of ``at`` (a wall; the floor
    spans it) bounds the opening on that side. inf where nothing does."""
    half = np.full(2, np.inf)
    for g in _collision_geoms(m, root):
        pts = collision_points(m, d, [g])[:, :2] - at[:2]
        lo, hi = pts.min(0), pts.max(0)
        for k in range(2):
            if lo[k] > 0:
                half[k] = min(half[k], lo[k])
            elif hi[k] < 0:
                half[k] = min(half[k], -hi[k])
    return half


def _drop_target(
    name: str,
    export: dict,
    centre: np.ndarray,
    size: np.ndarray,
    yaw: float,
    bottom: float,
    support: float,
    slack: float,
    inner: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[Box, Region]:
    """The block standing for container ``name`` (its footprint, from the table's top ``support``
    up to its walls' top) and the region on it where things are released: LIBERO's contain region
    of it widened by ``slack`` on every side (the least half-width of the objects, so that an
    object whose footprint is on the region has its centre in LIBERO's contain region, which is
    all LIBERO's ``In`` asks), within the opening inside its walls (``inner(site position)``, the
    half-extents) and :data:`_OVERHANG` (an object let go with its edge well over a wall rests on
    the rim, not in the container); things dropped there keep :data:`_DROP_GAP` apart. Without
    ``inner`` (a container the goal puts several things into) the region is not kept inside the
    walls: in kinotamp's copy things stand side by side on the block, where in LIBERO they fall in
    and lean together, so two of its 6.3 cm cans need more room than the basket's 13 cm opening."""
    top = bottom + float(size[2])
    h = top - support
    block = Box(
        name=f"{name}_block",
        size=(float(size[0]), float(size[1]), h),
        pos=(float(centre[0]), float(centre[1]), support + h / 2),
        quat=(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)),
        rgba=(0.55, 0.42, 0.3, 0.5),
    )
    site = export["sites"].get(f"{name}_contain_region")
    if site is None:
        raise LiberoError(f"container '{name}' has no site '{name}_contain_region' in LIBERO's scene")
    mat = np.array(site["mat"]).reshape(3, 3)
    half = np.abs(mat[:2, :2]) @ np.array(site["size"][:2])  # its footprint's half-extents in x, y
    outer = np.array(turned_extents(float(size[0]), float(size[1]), yaw)) / 2  # the block's, in x, y
    half = np.minimum(half + slack, outer)
    if inner is not None:
        half = np.minimum(half, inner(np.asarray(site["pos"], float)) + _OVERHANG)
    region = Region(
        name=name,
        center=(float(site["pos"][0]), float(site["pos"][1])),
        size=(float(2 * half[0]), float(2 * half[1])),
        rgba=(0.3, 0.7, 0.3, 0.6),
        height=h + _DROP_ABOVE,
        gap=_DROP_GAP,
    )
    return block, region


def _write_obj(path: Path, pts: np.ndarray, counts: list[int] | None = None) -> None:
    """The points as an OBJ file of vertices; with ``counts``, one ``o`` group (a convex part, see
    :mod:`kinotamp.world.meshes`) of each so many points in turn."""
    rows = [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in pts]
    if counts:
        starts = np.cumsum([0, *counts[:-1]])
        for k, i in reversed(list(enumerate(starts))):
            rows.insert(int(i), f"o part{k}\n")
    path.write_text("".join(rows), encoding="utf-8")


def _object_shapes(m: mujoco.MjModel, d: mujoco.MjData, export: dict) -> tuple[dict, set[int], dict]:
    """Each movable object's root body and its collision points in its heading frame
    (:func:`_heading_frame`), every body of the movable objects, and how many of each object's
    points each of its collision geoms gave, in turn."""
    owned: set[int] = set()
    shapes, counts = {}, {}
    for name in export["objects"]:
        root = m.body(export["bodies"][name]).id
        owned.update(_subtree(m, root))
        geoms = _collision_geoms(m, root)
        pts = [collision_points(m, d, [g]) for g in geoms]
        counts[name] = [len(p) for p in pts]
        shapes[name] = (
            root,
            _heading_frame(np.concatenate(pts), _yaw_of(d.xmat[root].reshape(3, 3))),
        )
    return shapes, owned, counts


def _cut_back(
    lo: np.ndarray, hi: np.ndarray, beside: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """The rectangle ``lo``..``hi`` with each footprint of ``beside`` that reaches into it cut
    off, on the side of it that loses the least (a plate's slab would stand in the wall of a bowl
    beside it, whose rim reaches over the real plate's edge; nothing is moved at the start)."""
    lo, hi = lo.copy(), hi.copy()
    for flo, fhi in beside:
        if np.any(fhi <= lo) or np.any(flo >= hi):
            continue
        cuts = []  # (area kept, axis, side, new edge): keep what is past it, or what is before it
        for k in range(2):
            other = hi[1 - k] - lo[1 - k]
            cuts.append((float((hi[k] - fhi[k]) * other), k, 0, float(fhi[k]) + 0.001))
            cuts.append((float((flo[k] - lo[k]) * other), k, 1, float(flo[k]) - 0.001))
        _, k, side, edge = max(cuts)
        if side == 0:
            lo[k] = min(edge, hi[k])
        else:
            hi[k] = max(edge, lo[k])
    return lo, hi


# m: LIBERO's On(a, b) asks that a's body origin be within 3 cm of b's in the plane
# (ObjectState.check_ontop); a place's region keeps the centre of what the goal puts on it within
# this of b's origin along each axis (3 cm / sqrt 2, 2 mm to spare)
_ON_REACH = 0.03 / math.sqrt(2) - 0.002


def _place_region(
    name: str,
    centre: np.ndarray,
    size: np.ndarray,
    yaw: float,
    support: float,
    near: tuple | None = None,
    beside: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> Region:
    """A place the plan never moves (a plate) as a region: its footprint (in the world's axes), up
    to its top. ``near``: (the place's LIBERO body origin, the largest half-width of what the goal
    puts on it): the region is then kept around that origin, so that the centre of a thing put on
    it stands within :data:`_ON_REACH` of it along each axis (what LIBERO's ``On`` asks).
    ``beside``: the footprints (lower and upper corners) of the things standing on the table around
    it, which the region is cut back from (:func:`_cut_back`)."""
    half = np.array(turned_extents(float(size[0]), float(size[1]), yaw)) / 2
    at = np.asarray(centre[:2], float)
    lo, hi = at - half, at + half
    if near is not None:
        origin, reach = np.asarray(near[0][:2], float), float(near[1]) + _ON_REACH
        lo = np.maximum(lo, origin - reach)  # within the footprint, about the origin
        hi = np.minimum(hi, origin + reach)
    lo, hi = _cut_back(lo, hi, beside or [])
    at, half = (lo + hi) / 2, (hi - lo) / 2
    return Region(
        name=name,
        center=(float(at[0]), float(at[1])),
        size=(float(2 * half[0]), float(2 * half[1])),
        rgba=(0.85, 0.85, 0.8, 1.0),
        height=float(lo_z(centre, size) + size[2] - support),
    )


def _mesh_object(
    name: str,
    local: np.ndarray,
    centre: np.ndarray,
    size: np.ndarray,
    yaw: float,
    mass: float,
    mesh_dir: Path,
    counts: list[int] | None = None,
) -> Box:
    """A movable object: its collision points written as ``mesh_dir/NAME.obj``, its hull's box;
    with ``counts`` (how many of the points each collision geom gave), one part a geom."""
    f = mesh_dir / f"{name}.obj"
    _write_obj(f, local, counts)
    return Box(
        name=name,
        size=tuple(size),
        pos=tuple(centre),
        quat=(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)),
        mass=max(0.05, mass),
        shape="mesh",
        mesh=str(f),
    )


@dataclass(frozen=True, slots=True)
class _Roles:
    """What the goal makes of the LIBERO objects (see :func:`scene_from_export`) and the widest a
    thing may be across for the hand to hold it whole."""

    containers: frozenset[str]
    places: frozenset[str]
    single: frozenset[str]
    onto: dict[str, frozenset[str]]
    widest: float


def _scene_things(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    export: dict,
    shapes: tuple[dict, dict],
    roles: _Roles,
    support: float,
    mesh_dir: Path,
) -> tuple[list[Box], list[Box], list[Region], dict[str, str], dict[str, str]]:
    """What each LIBERO object is in kinotamp's scene: a movable mesh object (``shapes``: the
    objects' shapes and point counts, :func:`_object_shapes`), a container's block and drop region,
    or a place's region. Returns the objects, the blocks, the regions, each scene object's LIBERO
    body and each region's LIBERO object."""
    objects: list[Box] = []
    blocks: list[Box] = []
    regions: list[Region] = []
    bodies: dict[str, str] = {}
    held_by: dict[str, str] = {}
    forms, counts = shapes
    still = roles.containers | roles.places
    slack = min(
        (min(s[0], s[1]) / 2 for n, (_, (_, _, _, s)) in forms.items() if n not in still), default=0.0
    )
    for name, (root, (yaw, local, centre, size)) in forms.items():
        if name in roles.places and name not in roles.containers:
            near, beside = _on_reach(m, d, name, forms, roles), _beside(forms, still, support)
            regions.append(_place_region(name, centre, size, yaw, support, near, beside))
            held_by[name] = name
        elif name in roles.containers:
            inner = partial(_inner_half, m, d, root) if name in roles.single else None
            c, sz, lo = centre, size, float(lo_z(centre, size))
            block, region = _drop_target(name, export, c, sz, yaw, lo, support, float(slack), inner)
            blocks.append(block)
            regions.append(region)
            held_by[name] = name
        else:
            whole = min(size[0], size[1]) <= roles.widest  # else held by a part (a bowl by its rim)
            mass = float(m.body_subtreemass[root])
            objects.append(
                _mesh_object(name, local, centre, size, yaw, mass, mesh_dir, None if whole else counts[name])
            )
            bodies[name] = export["bodies"][name]
    return objects, blocks, regions, bodies, held_by


def _under_feet(box: Box, feet: list[tuple]) -> Box | None:
    """A fixture's box cut down to the bottom of each movable object standing on it (``feet``:
    each one's centre, extents and heading) whose bottom its top is less than :data:`_INTO` above:
    the object rests on the fixture's real shape, which its box (a burner's bounding box) may
    overreach by a few millimetres. None where nothing of the box is left."""
    top, bottom = box.pos[2] + box.size[2] / 2, box.pos[2] - box.size[2] / 2
    hx, hy = box.footprint()
    cut = top
    for c, size, yaw in feet:
        fx, fy = (v / 2 for v in turned_extents(float(size[0]), float(size[1]), yaw))
        foot = float(lo_z(c, size))
        if (
            abs(c[0] - box.pos[0]) < hx + fx
            and abs(c[1] - box.pos[1]) < hy + fy
            and foot < top < foot + _INTO
        ):
            cut = min(cut, foot)
    if cut >= top:
        return box
    if cut <= bottom:  # all of it in the bottom of what stands there (a burner's plate): nothing left
        return None
    return dataclasses.replace(
        box, size=(box.size[0], box.size[1], cut - bottom), pos=(box.pos[0], box.pos[1], (cut + bottom) / 2)
    )


_PERCH_MARGIN = 0.01  # m a perch's region reaches past the footprint of the thing on it, each side
_PERCH_THICKNESS = 0.01  # m: a perch's slab, with room under it (an open drawer under a cabinet's top)


def _perch(name: str, shape: tuple, support: float) -> Region | None:
    """The region ``name`` of a fixture (a stove's cook region, a cabinet's top) that something
    of ``shape`` (its :func:`_heading_frame`) stands on at the start: under its footprint, widened
    by :data:`_PERCH_MARGIN`, up to its bottom, :data:`_PERCH_THICKNESS` thick. It stands for the
    part of the fixture under it, so that the thing rests on a place the plan knows and can be
    picked from there. None where the thing stands on the table (within :data:`_INTO`)."""
    yaw, _, centre, size = shape
    ex, ey = turned_extents(float(size[0]), float(size[1]), yaw)
    height = float(lo_z(centre, size)) - support
    if height <= _INTO:
        return None
    return Region(
        name=name,
        center=(float(centre[0]), float(centre[1])),
        size=(ex + 2 * _PERCH_MARGIN, ey + 2 * _PERCH_MARGIN),
        rgba=(0.5, 0.45, 0.4, 0.6),
        height=height,
        thickness=min(height, _PERCH_THICKNESS),
    )


def _beside(forms: dict, still: frozenset[str], support: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The footprints (lower and upper corners, in the world's axes) of the movable things that
    stand on the table (``support``), not on a place."""
    out = []
    for n, (_, (yaw, _, centre, size)) in forms.items():
        if n in still or float(lo_z(centre, size)) - support > _INTO:
            continue
        half = np.array(turned_extents(float(size[0]), float(size[1]), yaw)) / 2
        out.append((centre[:2] - half, centre[:2] + half))
    return out


def _on_reach(m: mujoco.MjModel, d: mujoco.MjData, place: str, forms: dict, roles: _Roles) -> tuple | None:
    """For :func:`_place_region`: the place's LIBERO body origin and the largest half-width of what
    the goal puts on it, less how far each one's body origin is from its centre; None when the goal
    puts nothing on it."""
    things = roles.onto.get(place, frozenset())
    if not things:
        return None
    half = 0.0
    for n in things:
        root, (_, _, centre, size) = forms[n]
        off = float(np.abs(d.xpos[root][:2] - centre[:2]).max())
        half = max(half, max(size[0], size[1]) / 2 - off)
    return d.xpos[forms[place][0]].copy(), half


def scene_from_export(
    export: dict,
    mesh_dir: Path,
    containers: frozenset[str] = frozenset(),
    places: frozenset[str] = frozenset(),
    single: frozenset[str] = frozenset(),
    onto: dict[str, frozenset[str]] | None = None,
    perches: dict[str, str] | None = None,
) -> LiberoScene:
    """The planner's scene of an exported LIBERO task (:func:`kinotamp.libero.worker.cmd_export`);
    the objects' hull files are written into ``mesh_dir``. ``containers``: the LIBERO objects that
    are planned as drops (those an ``In`` goal puts something into); ``places``: those the plan
    never moves and something stands on (:func:`~kinotamp.libero.problem.goal_places`), planned
    as regions at their tops; ``single``: the containers the goal puts one object into, whose drop
    region is kept inside their walls (:func:`_drop_target`); ``onto``: the objects the goal puts on
    each place (kept near its origin, :func:`_place_region`); ``perches``: the regions of fixtures
    things stand on at the start (region -> the thing, :func:`~kinotamp.libero.problem.fixture_perches`),
    each a region of its own under that thing (:func:`_perch`). An object wider across than the
    robot's hand opens is written as its collision geoms, one convex part each (held by one of
    them: a bowl by its rim); any other as the hull of them."""
    m, d = _model(export)
    mesh_dir.mkdir(parents=True, exist_ok=True)
    shapes, owned, counts = _object_shapes(m, d, export)
    statics = _static_geoms(m, owned)
    feet = [
        (c[0], c[1], lo_z(c, s)) for n, (_, (_, _, c, s)) in shapes.items() if n not in containers | places
    ]
    parts = _table_parts(m, d, statics, _table_geom(m, d, statics, feet))
    table = _table(m, d, parts)
    base = d.xpos[m.body("robot0_link0").id]
    support = float(table.pos[2] + table.size[2] / 2)
    robot = find_robot(ROBOT)
    roles = _Roles(containers, places, single, dict(onto or {}), robot.open_width - GRIP_CLEARANCE)
    objects, drops, regions, bodies, held_by = _scene_things(
        m, d, export, (shapes, counts), roles, support, mesh_dir
    )
    feet_of = [(c, s, yaw) for n, (_, (yaw, _, c, s)) in shapes.items() if n in bodies]
    cut = (_under_feet(f, feet_of) for f in _fixtures(m, d, statics, table, parts, base))
    blocks = [*(f for f in cut if f is not None), *drops]
    perched = (_perch(r, shapes[o][1], support) for r, o in sorted((perches or {}).items()))
    regions += [r for r in perched if r is not None]
    # the four views frame the objects (a 0.8 m square of the table around them), not the whole
    # floor of a floor scene
    xy = np.mean([c[:2] for _, (_, (_, _, c, _)) in shapes.items()], axis=0) if shapes else base[:2]
    view = Box("view", size=(0.8, 0.8, 0.02), pos=(float(xy[0]), float(xy[1]), support - 0.01))
    scene = Scene(
        robot=ROBOT,
        table=table,
        objects=tuple(objects),
        fixtures=tuple(blocks),
        regions=tuple(regions),
        robot_base=(float(base[0]), float(base[1]), float(base[2])),
        cameras=default_cameras(view),
        domain="libero",
    )
    arm = tuple(export["robot_joints"])
    return LiberoScene(scene, bodies, held_by, arm)


_ROBOT_PREFIXES = ("robot0_", "gripper0_", "mount0_")  # robosuite's names for the robot's bodies
_REACH = 1.5  # m: static geoms farther than this from the robot's base (walls) are left out
_UNDER = 0.05  # m: a support's top is at most this far below an object's bottom ...
_INTO = 0.01  # ... and at most this far above it (the object sinks into soft contact)


def _world_aabb(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> tuple[np.ndarray, np.ndarray]:
    """The world axis-aligned bounding box of geom ``g``: (centre, half-extents)."""
    r = d.geom_xmat[g].reshape(3, 3)
    return d.geom_xpos[g] + r @ m.geom_aabb[g, :3], np.abs(r) @ m.geom_aabb[g, 3:]


def _static_geoms(m: mujoco.MjModel, skip: set[int]) -> list[int]:
    """The collision geoms of neither the robot nor the bodies ``skip`` (the movable objects'):
    the table, the floor, the fixtures."""
    out = []
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if not _collides(m, g) or b in skip or m.body(b).name.startswith(_ROBOT_PREFIXES):
            continue
        out.append(g)
    return out


def _table_geom(m: mujoco.MjModel, d: mujoco.MjData, statics: list[int], objects: list[tuple]) -> int | None:
    """The static geom the objects stand on (the highest support under each object, by vote):
    LIBERO's ``table_collision`` where there is one, the living room's table fixture, the floor
    plane of the floor scenes. ``objects``: (x, y, bottom z) of each movable object."""
    named = [g for g in statics if m.geom(g).name == "table_collision"]
    if named:
        return named[0]
    votes: dict[int, int] = {}
    for x, y, bottom in objects:
        best, best_top = None, -math.inf
        for g in statics:
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:
                c, h = _world_aabb(m, d, g)
                if abs(x - c[0]) > h[0] or abs(y - c[1]) > h[1]:
                    continue
            top = _top(m, d, g)
            if bottom - _UNDER <= top <= bottom + _INTO and top > best_top:
                best, best_top = g, top
        if best is not None:
            votes[best] = votes.get(best, 0) + 1
    return max(votes, key=lambda g: (votes[g], -g)) if votes else None


def _top(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> float:
    """The height of the top of geom ``g``'s world bounding box (a plane's own height)."""
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
        return float(d.geom_xpos[g][2])
    c, h = _world_aabb(m, d, g)
    return float(c[2] + h[2])


def _table_parts(m: mujoco.MjModel, d: mujoco.MjData, statics: list[int], g: int | None) -> list[int]:
    """The geoms of the table: the table geom and the other geoms of its body whose tops are at
    its top (the living room table's top is five boxes)."""
    if g is None or m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
        return [] if g is None else [g]
    top = _top(m, d, g)
    same = [k for k in statics if m.geom_bodyid[k] == m.geom_bodyid[g]]
    return [
        k for k in same if m.geom_type[k] != mujoco.mjtGeom.mjGEOM_PLANE and abs(_top(m, d, k) - top) < _INTO
    ]


def _table(m: mujoco.MjModel, d: mujoco.MjData, parts: list[int]) -> Box:
    """The table of the scene from its geoms (:func:`_table_parts`): LIBERO's table collision box,
    the bounding box of any other table's top, or a floor slab whose top is the floor plane's."""
    if not parts or m.geom_type[parts[0]] == mujoco.mjtGeom.mjGEOM_PLANE:
        top = _FLOOR_TOP if not parts else float(d.geom_xpos[parts[0]][2])
        return Box("table", size=(2.0, 2.0, 0.05), pos=(0.0, 0.0, top - 0.025))
    if len(parts) == 1 and m.geom(parts[0]).name == "table_collision":
        g = parts[0]
        return Box("table", size=tuple(2 * m.geom_size[g]), pos=tuple(d.geom_xpos[g]))
    boxes = [_world_aabb(m, d, g) for g in parts]
    lo = np.min([c - h for c, h in boxes], axis=0)
    hi = np.max([c + h for c, h in boxes], axis=0)
    return Box("table", size=tuple(hi - lo), pos=tuple((hi + lo) / 2))


def _fixtures(
    m: mujoco.MjModel, d: mujoco.MjData, statics: list[int], table: Box, parts: list[int], base
) -> list[Box]:
    """Every other static collision geom within reach that stands above the table's top, as a
    static box: an upright box geom (turned about z only) as itself, any other shape or box as its
    bounding box (cabinets, a stove);
    what is under the table's top (its legs and base) is left out."""
    out = []
    top = table.pos[2] + table.size[2] / 2
    for g in statics:
        if g in parts or m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        if _top(m, d, g) <= top + 1e-3:
            continue
        c, h = _world_aabb(m, d, g)
        if math.hypot(c[0] - base[0], c[1] - base[1]) - math.hypot(h[0], h[1]) > _REACH:
            continue
        name = f"fixture_{m.geom(g).name or f'{m.body(int(m.geom_bodyid[g])).name}_{g}'}"
        out.append(_fixture_box(m, d, g, name, top))
    return out


def _fixture_box(m: mujoco.MjModel, d: mujoco.MjData, g: int, name: str, top: float) -> Box:
    """Static geom ``g`` as a box: a box geom with one of its axes vertical (a panel of a cabinet,
    however its axes are named, upside down or not) as itself, turned about z; anything else as its
    world bounding box; what of it is below the table's ``top`` (a stove sunk into the table) cut
    off."""
    quat = (1.0, 0.0, 0.0, 0.0)
    rot = d.geom_xmat[g].reshape(3, 3)
    up = int(np.argmax(np.abs(rot[2])))  # the local axis nearest the vertical
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and abs(rot[2, up]) > 1 - 1e-6:
        i, j = [k for k in range(3) if k != up]
        yaw = math.atan2(rot[1, i], rot[0, i])
        half = m.geom_size[g]
        size = np.array([2 * half[i], 2 * half[j], 2 * half[up]])
        pos, quat = d.geom_xpos[g].copy(), (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    else:
        c, h = _world_aabb(m, d, g)
        size, pos = 2 * h, c.copy()
    bottom, high = pos[2] - size[2] / 2, pos[2] + size[2] / 2
    if bottom < top:
        size[2], pos[2] = high - top, (high + top) / 2
    return Box(name, tuple(size), tuple(pos), quat, (0.5, 0.45, 0.4, 1))


def arm_frame_error(export: dict, scene: Scene, q: np.ndarray) -> float:
    """How far (m) LIBERO's hand (``robot0_right_hand``) and kinotamp's (``panda_hand``) are apart
    with both arms at joint positions ``q``, LIBERO's in its model and kinotamp's in ``scene``: 0 when the two
    arms' kinematics agree."""
    from kinotamp.world import World

    m, d = _model(export)
    for i, j in enumerate(export["robot_joints"]):
        d.qpos[m.jnt_qposadr[m.joint(j).id]] = q[i]
    mujoco.mj_kinematics(m, d)
    theirs = d.xpos[m.body("robot0_right_hand").id].copy()
    w = World(scene)
    w.set_arm(q)
    mujoco.mj_kinematics(w.model, w.data)
    ours = w.data.xpos[w.model.body("panda_hand").id]
    return float(np.linalg.norm(theirs - ours))
