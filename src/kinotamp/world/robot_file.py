"""Robot files: a fixed-base arm described as data (TOML), independent of MuJoCo.

A robot file names a model (URDF or MJCF, by path or inside an installed package), the arm's
joints, its base, its limits and its hand. Every error names the file and the field and says what
would be valid (:class:`~kinotamp.errors.RobotModelError`). The schema, with every field::

    name = "ur5"                       # required: letters, digits, '-', '_'
    summary = "UR5 (example-robot-data) with the built-in parallel hand"

    [model]
    path = "robots/ur_description/urdf/ur5_robot.urdf"   # required: URDF (.urdf) or MJCF (.xml)
    package = "example-robot-data"     # optional: path is inside this installed distribution's
                                       # data ("share/<package>/" of a cmeel wheel, else its root);
                                       # without it path is absolute or relative to the robot file
    remove_bodies = []                 # bodies deleted (with their subtrees) before anything else
    fixed_joints = { }                 # joint -> value held fixed (folded into the link frames);
                                       # every joint that is neither an arm nor a hand joint is
                                       # fixed, at 0 unless listed here
    move_bodies = { }                  # body -> [dx, dy, dz]: moved this far (m) in its parent's
                                       # frame, with its subtree (a variant of the model's
                                       # geometry: fingers mounted nearer the hand)

    [arm]
    joints = ["shoulder_pan_joint", ...]   # required: the joints the planner moves, in order
    home = [...]                       # required: one value per joint, rad (or m)
    kp = [...]                         # required: position-servo gains per joint
    kv = [...]                         # required: damping gains per joint
    base_body = "base_link"            # required: the body placed at the scene's robot_base
    moving_root = ""                   # optional: first body the arm moves (default: the body of
                                       # the first arm joint); everything above it is fixed
    base_quat = [1, 0, 0, 0]           # optional: base orientation (w, x, y, z) in the world
    velocity = [...]                   # optional: rad/s caps; the model's own limit is used where
                                       # it is smaller (a URDF's <limit velocity>); required for MJCF
    acceleration = [...]               # required: rad/s^2 per joint (models do not carry them)
    joint_limits = { joint = [lo, hi] }    # optional: overrides of the model's joint ranges

    [hand]                             # the built-in parallel hand ...
    type = "builtin"
    attach_body = "wrist_3_link"       # the flange body it is mounted on
    pos = [0, 0, 0]                    # mount pose in that body's frame; the hand's +z points away
    quat = [1, 0, 0, 0]                # from the flange

    [hand]                             # ... or the model's own parallel gripper, through an adapter
    type = "model"
    body = "panda_hand"                # the hand's root body (everything under it is the hand)
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]   # two slide joints, 0 = closed
    tcp_pos = [0, 0, 0.1034]           # tool frame in the hand body: +z approach, y closing
    tcp_quat = [1, 0, 0, 0]
    open_width = 0.08                  # distance between the pads fully open, m
    closed_width = 0.0                 # ... and fully closed
    pads = [{ body = "panda_leftfinger", geom = 3 }, { body = "panda_rightfinger", geom = 3 }]
                                       # the contact geom of each finger (index among the body's
                                       # geoms); they get the grasping friction and stiffness
    grip_force = 20.0                  # optional: N on the fingers' tendon (about half per finger)
    kp = 1000.0                        # optional: gain of the fingers' position servo
    opens_fully = false                # optional: true for a gripper commanded only open or closed:
                                       # every opening before a grasp or after a release is then
                                       # planned fully open, as it will be
    opening_steps = 8                  # optional: a gripper that holds only this many equal steps
                                       # of its travel (robosuite's Panda at 20 Hz): each opening
                                       # is planned at the next step up
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from kinotamp.errors import RobotModelError

__all__ = [
    "ModelSource",
    "ArmSpec",
    "BuiltinHand",
    "ModelHand",
    "RobotFile",
    "load_robot_file",
    "parse_robot_file",
    "BUILTIN_TRAVEL",
]

BUILTIN_TRAVEL = 0.055  # each finger of the built-in hand opens this far from closed, m


@dataclass(frozen=True, slots=True)
class ModelSource:
    """Where the robot's model file is: a path, possibly inside an installed distribution."""

    path: str
    package: str = ""
    remove_bodies: tuple[str, ...] = ()
    fixed_joints: tuple[tuple[str, float], ...] = ()
    move_bodies: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    origin: Path = Path(".")  # directory of the robot file (for relative paths)

    def resolve(self, where: str) -> Path:
        """The model file's absolute path; raises when it is not there."""
        if self.package:
            try:
                dist = metadata.distribution(self.package)
            except metadata.PackageNotFoundError:
                raise RobotModelError(
                    f"{where}.package: the package '{self.package}' is not installed; install it "
                    f"(pip install {self.package}) or give an absolute model.path"
                ) from None
            root = Path(str(dist.locate_file("")))
            candidates = [root / "cmeel.prefix" / "share" / self.package / self.path, root / self.path]
            for c in candidates:
                if c.is_file():
                    return c
            raise RobotModelError(
                f"{where}.path: '{self.path}' is not a file of the installed package '{self.package}' "
                f"(looked at {candidates[0]} and {candidates[1]})"
            )
        p = Path(self.path)
        if not p.is_absolute():
            p = self.origin / p
        if not p.is_file():
            raise RobotModelError(f"{where}.path: no model file at {p}; give a URDF or MJCF file")
        return p


@dataclass(frozen=True, slots=True)
class ArmSpec:
    """The arm of a robot file: joints, home pose, servo gains, base body and limits."""

    joints: tuple[str, ...]
    home: tuple[float, ...]
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    base_body: str
    acceleration: tuple[float, ...]
    moving_root: str = ""
    base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    velocity: tuple[float, ...] = ()
    joint_limits: tuple[tuple[str, float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class BuiltinHand:
    """The project's own parallel-jaw hand (see :mod:`kinotamp.world.robots`)."""

    attach_body: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @property
    def open_width(self) -> float:
        """The built-in gripper's full opening, m."""
        return 2 * BUILTIN_TRAVEL


@dataclass(frozen=True, slots=True)
class ModelHand:
    """The model's own two-finger gripper, adapted: its two slide joints are kept symmetric and
    driven like the built-in hand's (one position servo on a tendon, bounded force)."""

    body: str
    fingers: tuple[str, str]
    pads: tuple[tuple[str, int], tuple[str, int]]
    open_width: float
    closed_width: float = 0.0
    tcp_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tcp_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    grip_force: float = 20.0
    kp: float = 1000.0
    # > 0: the fingers hold only multiples of travel / opening_steps (0: any; opens_fully = true
    # in the file, a gripper commanded only open or closed, is 1: every opening the full travel)
    opening_steps: int = 0

    @property
    def travel(self) -> float:
        """Each finger's travel from closed to open, m."""
        return (self.open_width - self.closed_width) / 2


@dataclass(frozen=True, slots=True)
class RobotFile:
    """A robot as data: what :func:`kinotamp.world.robots.build_robot` builds a model from."""

    name: str
    model: ModelSource
    arm: ArmSpec
    hand: BuiltinHand | ModelHand
    summary: str = ""
    source: str = field(default="", compare=False)  # the robot file, or '<string>'

    @property
    def open_width(self) -> float:
        """The widest object (m, between the pads) the hand can open around."""
        return self.hand.open_width


# -- parsing -----------------------------------------------------------------------------------


class _Reader:
    """Typed field access on one TOML table, with errors naming file and field."""

    def __init__(self, table: Mapping, where: str, allowed: set[str]) -> None:
        if not isinstance(table, Mapping):
            raise RobotModelError(f"{where}: expected a table with fields {', '.join(sorted(allowed))}")
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise RobotModelError(
                f"{where}.{unknown[0]}: unknown field; valid fields: {', '.join(sorted(allowed))}"
            )
        self.t, self.where = table, where

    def has(self, key: str) -> bool:
        return key in self.t

    def _get(self, key: str, default, kind: str):
        if key not in self.t:
            if default is _REQUIRED:
                raise RobotModelError(f"{self.where}.{key}: missing; expected {kind}")
            return default
        return self.t[key]

    def string(self, key: str, default=None) -> str:
        v = self._get(key, _REQUIRED if default is None else default, "a string")
        if not isinstance(v, str):
            raise RobotModelError(f"{self.where}.{key}: expected a string, got {v!r}")
        return v

    def number(self, key: str, default=None, positive: bool = False) -> float:
        v = self._get(key, _REQUIRED if default is None else default, "a number")
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise RobotModelError(f"{self.where}.{key}: expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise RobotModelError(f"{self.where}.{key}: must be positive, got {v!r}")
        return float(v)

    def numbers(self, key: str, n: int | None = None, default=None) -> tuple[float, ...]:
        v = self._get(key, _REQUIRED if default is None else default, "a list of numbers")
        ok = isinstance(v, list) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
        if not ok:
            raise RobotModelError(f"{self.where}.{key}: expected a list of numbers, got {v!r}")
        if n is not None and len(v) != n:
            raise RobotModelError(f"{self.where}.{key}: expected {n} numbers, got {len(v)}")
        return tuple(float(x) for x in v)

    def boolean(self, key: str, default: bool) -> bool:
        v = self._get(key, default, "true or false")
        if not isinstance(v, bool):
            raise RobotModelError(f"{self.where}.{key}: expected true or false, got {v!r}")
        return v

    def strings(self, key: str, default=None) -> tuple[str, ...]:
        v = self._get(key, _REQUIRED if default is None else default, "a list of strings")
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise RobotModelError(f"{self.where}.{key}: expected a list of names, got {v!r}")
        return tuple(v)

    def table(self, key: str, default=None) -> Mapping:
        v = self._get(key, _REQUIRED if default is None else default, "a table")
        if not isinstance(v, Mapping):
            raise RobotModelError(f"{self.where}.{key}: expected a table, got {v!r}")
        return v


_REQUIRED = object()


def _unit_quat(q: tuple[float, ...], where: str) -> tuple[float, float, float, float]:
    if abs(math.sqrt(sum(x * x for x in q)) - 1) > 1e-3:
        raise RobotModelError(f"{where}: expected a unit quaternion (w, x, y, z), got {list(q)}")
    return q  # type: ignore[return-value]


def parse_robot_file(data: Mapping, source: str = "<string>", origin: Path | None = None) -> RobotFile:
    """A :class:`RobotFile` from the parsed TOML ``data`` of the file ``source``."""
    top = _Reader(data, source, {"name", "summary", "model", "arm", "hand"})
    name = top.string("name")
    if not name or not name.replace("-", "").replace("_", "").isalnum():
        raise RobotModelError(f"{source}: name: use letters, digits, '-' and '_', got {name!r}")
    model = _read_model(top, source, origin)
    arm = _read_arm(top, source)
    hand = _read_hand(top, source)
    return RobotFile(name, model, arm, hand, top.string("summary", ""), source)


def _read_model(top: _Reader, source: str, origin: Path | None) -> ModelSource:
    """The ``[model]`` table: where the robot's MJCF is and what to change in it."""
    mr = _Reader(
        top.table("model"),
        f"{source}: model",
        {"path", "package", "remove_bodies", "fixed_joints", "move_bodies"},
    )
    fixed = mr.table("fixed_joints", {})
    for k, v in fixed.items():
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise RobotModelError(f"{source}: model.fixed_joints.{k}: expected a number, got {v!r}")
    move_table = mr.table("move_bodies", {})
    moves = _Reader(move_table, f"{source}: model.move_bodies", set(move_table))
    moved = tuple((k, moves.numbers(k, 3)) for k in moves.t)
    model = ModelSource(
        path=mr.string("path"),
        package=mr.string("package", ""),
        remove_bodies=mr.strings("remove_bodies", []),
        fixed_joints=tuple((k, float(v)) for k, v in fixed.items()),
        move_bodies=moved,  # type: ignore[arg-type]
        origin=origin if origin is not None else Path("."),
    )
    return model


def _read_arm(top: _Reader, source: str) -> ArmSpec:
    """The ``[arm]`` table: joints, home, gains, base and limits (the gains and limits positive)."""
    arm_keys = {
        "joints",
        "home",
        "kp",
        "kv",
        "base_body",
        "moving_root",
        "base_quat",
        "velocity",
        "acceleration",
        "joint_limits",
    }
    ar = _Reader(top.table("arm"), f"{source}: arm", arm_keys)
    joints = ar.strings("joints")
    if len(set(joints)) != len(joints):
        raise RobotModelError(f"{source}: arm.joints: a joint is named twice in {list(joints)}")
    n = len(joints)
    limits = _joint_limits(ar, joints, source)
    arm = ArmSpec(
        joints=joints,
        home=ar.numbers("home", n),
        kp=ar.numbers("kp", n),
        kv=ar.numbers("kv", n),
        base_body=ar.string("base_body"),
        acceleration=ar.numbers("acceleration", n),
        moving_root=ar.string("moving_root", ""),
        base_quat=_unit_quat(ar.numbers("base_quat", 4, [1, 0, 0, 0]), f"{source}: arm.base_quat"),
        velocity=ar.numbers("velocity", n, []) if ar.has("velocity") else (),
        joint_limits=tuple(limits),
    )
    for key in ("kp", "kv", "acceleration", "velocity"):
        if any(v <= 0 for v in getattr(arm, key)):
            raise RobotModelError(
                f"{source}: arm.{key}: every value must be positive, got {list(getattr(arm, key))}"
            )
    return arm


def _joint_limits(ar: _Reader, joints: tuple[str, ...], source: str) -> list[tuple[str, float, float]]:
    """``arm.joint_limits``: (joint, lower, upper) for arm joints, lower < upper."""
    limits = []
    for k, v in ar.table("joint_limits", {}).items():
        ok = (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, (int, float)) for x in v)
            and v[0] < v[1]
        )
        if not ok:
            raise RobotModelError(
                f"{source}: arm.joint_limits.{k}: expected [lower, upper] with lower < upper, got {v!r}"
            )
        if k not in joints:
            raise RobotModelError(
                f"{source}: arm.joint_limits.{k}: not an arm joint; arm joints: {', '.join(joints)}"
            )
        limits.append((k, float(v[0]), float(v[1])))
    return limits


def _read_hand(top: _Reader, source: str) -> BuiltinHand | ModelHand:
    """The ``[hand]`` table: the built-in gripper, or one from the robot's model."""
    hand_t = top.table("hand")
    kind = hand_t.get("type")
    hand: BuiltinHand | ModelHand
    if kind == "builtin":
        hr = _Reader(hand_t, f"{source}: hand", {"type", "attach_body", "pos", "quat"})
        hand = BuiltinHand(
            attach_body=hr.string("attach_body"),
            pos=hr.numbers("pos", 3, [0, 0, 0]),  # type: ignore[arg-type]
            quat=_unit_quat(hr.numbers("quat", 4, [1, 0, 0, 0]), f"{source}: hand.quat"),
        )
    elif kind == "model":
        hand = _model_hand(hand_t, source)
    else:
        raise RobotModelError(f"{source}: hand.type: expected 'builtin' or 'model', got {kind!r}")
    return hand


def _model_hand(hand_t: Mapping, source: str) -> ModelHand:
    """A ``[hand]`` of type model: its body, two finger slide joints, their pads and widths."""
    keys = {
        "type",
        "body",
        "fingers",
        "tcp_pos",
        "tcp_quat",
        "open_width",
        "closed_width",
        "pads",
        "grip_force",
        "kp",
        "opens_fully",
        "opening_steps",
    }
    hr = _Reader(hand_t, f"{source}: hand", keys)
    fingers = hr.strings("fingers")
    if len(fingers) != 2:
        raise RobotModelError(
            f"{source}: hand.fingers: expected the two finger slide joints, got {list(fingers)}"
        )
    pads_v = hr._get("pads", _REQUIRED, "two tables {body, geom}")
    pads = []
    if not isinstance(pads_v, list) or len(pads_v) != 2:
        raise RobotModelError(
            f"{source}: hand.pads: expected two tables {{ body = NAME, geom = INDEX }}, got {pads_v!r}"
        )
    for i, p in enumerate(pads_v):
        pr = _Reader(p, f"{source}: hand.pads[{i}]", {"body", "geom"})
        g = pr.number("geom", 0)
        if g < 0 or g != int(g):
            raise RobotModelError(f"{source}: hand.pads[{i}].geom: expected an index >= 0, got {g:g}")
        pads.append((pr.string("body"), int(g)))
    open_w, closed_w = hr.number("open_width", positive=True), hr.number("closed_width", 0.0)
    if not 0 <= closed_w < open_w:
        raise RobotModelError(
            f"{source}: hand.closed_width: must be from 0 to open_width ({open_w:g}), got {closed_w:g}"
        )
    steps = hr.number("opening_steps", 0)
    if steps != int(steps) or steps < 0 or ("opening_steps" in hand_t and steps < 1):
        raise RobotModelError(f"{source}: hand.opening_steps: expected a whole number >= 1, got {steps:g}")
    fully = hr.boolean("opens_fully", False)
    if fully and steps:
        raise RobotModelError(
            f"{source}: hand: give opens_fully or opening_steps, not both (opens_fully is opening_steps = 1)"
        )
    return ModelHand(
        body=hr.string("body"),
        fingers=(fingers[0], fingers[1]),
        pads=(pads[0], pads[1]),
        open_width=open_w,
        closed_width=closed_w,
        tcp_pos=hr.numbers("tcp_pos", 3, [0, 0, 0]),  # type: ignore[arg-type]
        tcp_quat=_unit_quat(hr.numbers("tcp_quat", 4, [1, 0, 0, 0]), f"{source}: hand.tcp_quat"),
        grip_force=hr.number("grip_force", 20.0, positive=True),
        kp=hr.number("kp", 1000.0, positive=True),
        opening_steps=1 if fully else int(steps),
    )


def load_robot_file(path: str | Path) -> RobotFile:
    """Read and check a robot file (TOML); model files are found later, when the robot is built."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RobotModelError(f"{path}: robot file not found; give the path of a TOML robot file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotModelError(f"{path}: cannot read the robot file: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotModelError(f"{path}: invalid TOML: {exc}") from None
    return parse_robot_file(data, str(path), path.parent.resolve())
