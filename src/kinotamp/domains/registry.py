"""The domain catalogue: every domain is a folder (``domain.pddl`` + ``binding.toml``), found among
the shipped folders, those installed packages add through the ``kinotamp.domains`` entry point
group, and a user's folder given by path. Nothing here knows any domain by name."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from kinotamp.domains.binding import BINDING_FILE, Binding, read_binding
from kinotamp.errors import DomainError, SceneError
from kinotamp.fileio import write_text_atomic
from kinotamp.model.atoms import Atom

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task
    from kinotamp.world.scene import Scene

__all__ = [
    "Instance",
    "DomainSpec",
    "DOMAINS",
    "catalogue",
    "get_domain",
    "load_domain_dir",
    "register",
    "build_scene_for",
    "check_scene_against",
    "robot_mismatch",
    "get_binding",
    "domain_for_pddl",
    "scene_for_task",
    "goal_scene_for_task",
    "ENTRY_POINT_GROUP",
]

ENTRY_POINT_GROUP = "kinotamp.domains"
_SHIPPED = Path(__file__).parent


class Instance(Protocol):
    """What a domain's generator returns: a sized, seeded instance that writes its PDDL problem."""

    n: int
    seed: int

    @property
    def name(self) -> str:
        """The instance's name (used for folders and result rows)."""

    def to_pddl(self) -> str:
        """The instance as a PDDL problem."""


@dataclass(frozen=True, slots=True)
class DomainSpec:
    """One domain of the catalogue: its folder and its binding."""

    name: str
    folder: Path
    binding: Binding
    origin: str  # "shipped", "installed (package)" or "folder"

    @property
    def summary(self) -> str:
        """The domain's one-line summary (from its binding)."""
        return self.binding.summary

    @property
    def robot(self) -> str:
        """The robot the domain's scenes use (from its binding)."""
        return self.binding.robot

    @property
    def default_n(self) -> int | None:
        """The instance size ``solve DOMAIN`` uses without ``--n``; None if the binding sets none."""
        return self.binding.default_n

    def domain_text(self) -> str:
        """The domain's PDDL text."""
        return Path(self.binding.pddl_file).read_text(encoding="utf-8")

    def _hook(self, name: str, what: str):
        f = self.binding.hook(name)
        if f is None:
            raise DomainError(
                f"{self.binding.file}: domain.{name}: missing; domain '{self.name}' has no {what}"
            )
        return f

    def generate(self, n: int, seed: int) -> Instance:
        """A seeded random instance of size ``n`` from the domain's generator (``n`` checked against its
        range)."""
        lo_hi = self.binding.n_range
        if lo_hi is not None and not lo_hi[0] <= n <= lo_hi[1]:
            raise DomainError(f"{self.name} needs n between {lo_hi[0]} and {lo_hi[1]}, got n={n}")
        return self._hook("generator", "instance generator")(n, seed)

    def write(self, n: int, seed: int, out: str | Path) -> tuple[Path, Path]:
        """Write ``out/domain.pddl`` and ``out/problem.pddl``; returns their paths."""
        inst = self.generate(n, seed)
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        dom, prob = out / "domain.pddl", out / "problem.pddl"
        write_text_atomic(dom, self.domain_text())
        write_text_atomic(prob, inst.to_pddl())
        return dom, prob

    def scene_for(self, inst: Instance, seed: int | None = None) -> Scene:
        """The initial scene x0 of a generated instance; its ``domain`` names this domain."""
        scene = self._hook("scene_builder", "scene builder")(inst, seed)
        return self.stamp(scene)

    def stamp(self, scene: Scene) -> Scene:
        """``scene`` naming this domain (its catalogue name, or its folder for a user's domain)."""
        want = self.name if self.origin != "folder" else str(self.folder)
        return scene if scene.domain == want else dataclasses.replace(scene, domain=want)


def _shipped() -> list[Path]:
    return sorted(p.parent for p in _SHIPPED.glob(f"*/{BINDING_FILE}"))


def _installed() -> list[tuple[Path, str]]:
    """Folders that installed packages add: each entry point names a module (a domain package,
    whose folder holds the binding) or a function returning a folder (or a list of folders)."""
    from importlib.metadata import entry_points

    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as e:  # a broken plug-in must not break the catalogue
            raise DomainError(
                f"entry point '{ep.name}' ({ep.value}) of group {ENTRY_POINT_GROUP}: cannot load: {e}"
            ) from None
        if callable(obj):
            obj = obj()
        paths = obj if isinstance(obj, (list, tuple)) else [obj]
        for p in paths:
            if hasattr(p, "__file__"):
                p = Path(p.__file__).parent
            out.append((Path(p), f"installed ({ep.dist.name if ep.dist else ep.value})"))
    return out


_EXTRA: dict[str, DomainSpec] = {}


@lru_cache(maxsize=1)
def _catalogue() -> dict[str, DomainSpec]:
    out: dict[str, DomainSpec] = {}
    for folder in _shipped():
        b = read_binding(folder)
        out[b.name] = DomainSpec(b.name, folder, b, "shipped")
    for folder, origin in _installed():
        b = read_binding(folder)
        out.setdefault(b.name, DomainSpec(b.name, folder, b, origin))
    return out


def catalogue() -> dict[str, DomainSpec]:
    """Every available domain by name: shipped, installed, then folders registered in this process."""
    return {**_catalogue(), **{k: v for k, v in _EXTRA.items() if k not in _catalogue()}}


class _Domains(dict):
    """``DOMAINS``: the catalogue, read when first asked."""

    def _fill(self) -> None:
        if not dict.__len__(self):
            self.update(catalogue())

    def __getitem__(self, k):
        self._fill()
        return dict.__getitem__(self, k)

    def __iter__(self):
        self._fill()
        return dict.__iter__(self)

    def __len__(self):
        self._fill()
        return dict.__len__(self)

    def __contains__(self, k):
        self._fill()
        return dict.__contains__(self, k)

    def keys(self):
        self._fill()
        return dict.keys(self)

    def items(self):
        self._fill()
        return dict.items(self)

    def values(self):
        self._fill()
        return dict.values(self)

    def get(self, k, default=None):
        self._fill()
        return dict.get(self, k, default)


DOMAINS: dict[str, DomainSpec] = _Domains()


@cache
def _folder_spec(folder: str) -> DomainSpec:
    b = read_binding(folder)
    return DomainSpec(b.name, Path(folder), b, "folder")


def load_domain_dir(folder: str | Path) -> DomainSpec:
    """A user's domain folder (``domain.pddl`` + ``binding.toml``), checked."""
    return _folder_spec(str(Path(folder).resolve()))


def register(spec: DomainSpec) -> None:
    """Make a folder's domain findable by name in this process (and its forked workers)."""
    _EXTRA[spec.name] = spec


def get_domain(name: str) -> DomainSpec:
    """A domain by catalogue name, or by the path of its folder."""
    cat = catalogue()
    if name in cat:
        return cat[name]
    if "/" in name or Path(name).is_dir():
        return load_domain_dir(name)
    raise DomainError(
        f"unknown domain '{name}'; available domains: {', '.join(sorted(cat))} "
        "(or a domain folder: --domain-dir DIR)"
    )


def build_scene_for(domain: str | DomainSpec, instance: Instance, seed: int | None = None) -> Scene:
    """The initial scene x0 of a generated instance."""
    spec = domain if isinstance(domain, DomainSpec) else get_domain(domain)
    return spec.scene_for(instance, seed)


def _spec_of(domain) -> DomainSpec:
    return domain if isinstance(domain, DomainSpec) else get_domain(domain)


def check_scene_against(scene: Scene, task: Task, domain: str | DomainSpec | None = None) -> None:
    """The scene's free objects are exactly the task's movable objects (those its binding does not
    declare tables, regions, containers or fixtures), and every region, container and fixture the
    binding names for the task is in the scene under the binding's name."""
    if domain is not None:
        spec: DomainSpec | None = _spec_of(domain)
    else:
        try:
            spec = domain_for_pddl(task.domain_name, scene.domain)
        except DomainError:  # no binding (a scene only rendered): every PDDL object is a scene object
            spec = None
    where = scene.source or "scene"
    movable = spec.binding.movable(task.objects) if spec is not None else list(task.objects)
    have = {o.name for o in scene.objects}
    missing = sorted(set(movable) - have)
    if missing:
        hint = _binding_typo_hint(spec, task, missing) if spec is not None else ""
        hint = hint or (_undeclared_part_hint(scene, spec, missing) if spec is not None else "")
        raise SceneError(
            hint or f"{where}: objects: the problem names {', '.join(missing)}, which the scene lacks"
        )
    extra = sorted(have - set(movable))
    if extra:
        raise SceneError(f"{where}: objects: {', '.join(extra)} is not an object of the problem")
    if spec is not None:
        _check_motion_targets(scene, task, spec)  # first: a binding that opens a non-drawer is the culprit
        _check_bound_parts(scene, task, spec)


# the scene's parts of each binding kind (tables are the scene's one table)
_SCENE_PARTS = {
    "regions": "regions",
    "containers": "containers",
    "drawers": "drawers",
    "fixtures": "fixtures",
}


def robot_mismatch(scene: Scene, domain: str | DomainSpec) -> str | None:
    """What to tell a user whose scene names another robot than the domain's binding (the scene's
    robot is the one planned with), or None when they agree. A robot file counts by its ``name``."""
    from kinotamp.world.robot_file import load_robot_file
    from kinotamp.world.robot_registry import is_robot_path

    b = _spec_of(domain).binding
    robot = scene.robot
    name = load_robot_file(robot).name if is_robot_path(robot) else robot
    if name == b.robot:
        return None
    return (
        f"{scene.source or 'scene'}: robot '{scene.robot}' is not the binding's robot '{b.robot}' "
        f"({b.file} domain.robot); planning with the scene's robot, '{name}'"
    )


def _check_bound_parts(scene: Scene, task: Task, spec: DomainSpec) -> None:
    """Every region, container and fixture of the task that the binding declares is in the scene."""
    b = spec.binding
    for o, kind in b.kinds.items():
        named = b.scene_names.get(o, o)  # a table listed by its PDDL name is the scene's one table
        if kind == "tables" and o in task.objects and named != o and named != scene.table.name:
            raise SceneError(
                f"{b.file}: objects.tables: {o} stands for the scene's table '{named}', "
                f"but the table of {scene.source or 'the scene'} is '{scene.table.name}'"
            )
        field = _SCENE_PARTS.get(kind)
        if field is None or o not in task.objects:
            continue
        names = sorted(x.name for x in getattr(scene, field))
        name = b.scene_names[o]
        if name not in names:
            singular = field[:-1]
            raise SceneError(
                f"{scene.source or 'scene'}: {field}: the binding's {singular} '{name}' (PDDL object {o}, "
                f"{b.file} objects.{kind}) is not in the scene; its {field}: {', '.join(names) or 'none'}"
            )


def _check_motion_targets(scene: Scene, task: Task, spec: DomainSpec) -> None:
    """Every drawer an open or a close of the task moves is a declared drawer of the scene, and the
    joint value the binding moves it to is in its slide's range and past its threshold; every push
    goes to a table."""
    b = spec.binding
    for a in task.actions:
        act = Atom.parse(a.name)
        ab = b.actions.get(act.pred)
        where = f"{b.file}: actions.{act.pred}"
        if ab is not None and ab.primitive == "push" and isinstance(ab.target, int):
            on = act.args[ab.target]
            flat = {r.name for r in scene.regions if r.height <= 0}
            if b.kinds.get(on) != "tables" and not (
                b.kinds.get(on) == "regions" and b.scene_names[on] in flat
            ):
                raise DomainError(
                    f"{where}.on: '{on}' (of the ground action '{a.name}') is neither a table nor a flat "
                    "region (height 0): a push slides its object along the table, to an area of it or "
                    "into a region marked on it"
                )
        if ab is None or ab.primitive not in ("open", "close") or ab.fixture is None:
            continue
        o = act.args[ab.fixture]
        if b.kinds.get(o) != "drawers":
            declared = ", ".join(x for x, k in b.kinds.items() if k == "drawers") or "none"
            raise DomainError(
                f"{where}.fixture: '{o}' (of the ground action '{a.name}') is not a drawer with a "
                f"slide joint; {ab.primitive} moves the drawers of objects.drawers ({declared})"
            )
        if ab.to is None or b.scene_names[o] not in {x.name for x in scene.drawers}:
            continue  # (a drawer the scene lacks: _check_bound_parts says so)
        d = scene.drawer(b.scene_names[o])
        bad = (
            not 0 <= ab.to <= d.travel
            or (ab.primitive == "open" and ab.to < d.open_at)
            or (ab.primitive == "close" and ab.to > d.closed_at)
        )
        if bad:
            opening = ab.primitive == "open"
            need = f"at least open_at {d.open_at:g}" if opening else f"at most closed_at {d.closed_at:g}"
            raise DomainError(
                f"{where}.to: {ab.to:g} is not a value drawer '{d.name}' can be "
                f"{'opened' if opening else 'closed'} to: its slide runs 0..{d.travel:g} and "
                f"{'an open' if opening else 'a close'} must end {need}"
            )


def _undeclared_part_hint(scene: Scene, spec: DomainSpec, missing: list[str]) -> str:
    """When a problem object the scene lacks as a free object is the name of one of the scene's
    containers, regions, fixtures or its table, the binding forgot to declare it: say where."""
    parts = {c.name: "containers" for c in scene.containers}
    parts |= {r.name: "regions" for r in scene.regions}
    parts |= {f.name: "fixtures" for f in scene.fixtures}
    parts[scene.table.name] = "tables"
    for o in missing:
        if o in parts:
            return (
                f"{spec.binding.file}: objects.{parts[o]}: the problem's {o} is the scene's "
                f"{parts[o][:-1]} '{o}', but the binding does not declare it there (add it to "
                f"objects.{parts[o]}; every PDDL object not declared there must be a free object)"
            )
    return ""


def _binding_typo_hint(spec: DomainSpec, task: Task, missing: list[str]) -> str:
    """When the binding declares names the task lacks (``left_bin``) and the scene lacks task
    objects the binding does not declare (``left-bin``), the binding is the likely culprit: say so."""
    import difflib

    b = spec.binding
    stray = {o: k for o, k in b.kinds.items() if o not in task.objects and k != "tables"}
    for o in missing:
        close = difflib.get_close_matches(o, list(stray), n=1, cutoff=0.75)
        if close:
            return (
                f"{b.file}: objects.{stray[close[0]]}: '{close[0]}' is not an object of the problem "
                f"{task.problem_file or ''} (did you mean '{o}'? the problem names {o}, which the "
                "binding does not declare and the scene lacks)"
            )
    return ""


def domain_for_pddl(pddl_name: str, scene_domain: str | None = None) -> DomainSpec:
    """Which domain's binding drives a task: the scene's (a catalogue name or a folder path), else
    the first catalogued domain that binds the PDDL domain's name."""
    if scene_domain:
        return get_domain(scene_domain)
    cat = catalogue()
    for spec in cat.values():
        if pddl_name.lower() in spec.binding.pddl_names:
            return spec
    bound = sorted({n for s in cat.values() for n in s.binding.pddl_names})
    raise DomainError(
        f"no motion binding for PDDL domain '{pddl_name}'; kinotamp binds {', '.join(bound)} "
        "(write a binding for yours: --domain-dir DIR, see the README's 'Your own domain')"
    )


def get_binding(domain: str | DomainSpec, task: Task | None = None) -> Binding:
    """A domain's binding (predicates -> geometric tests, actions -> motions), bound to ``task``'s
    object types when given."""
    b = _spec_of(domain).binding
    return b.for_task(task) if task is not None else b


def scene_for_task(domain: str | DomainSpec, task: Task, seed: int = 0) -> Scene:
    """A scene x0 for a grounded problem, laid out from its initial state by the domain's
    ``scene_from_problem`` hook."""
    spec = _spec_of(domain)
    f = spec.binding.hook("scene_from_problem")
    if f is None:
        where = task.problem_file or "problem"
        raise SceneError(
            f"{where}: domain '{spec.name}' cannot lay out a scene from "
            "a problem (its binding names no domain.scene_from_problem); give a scene file "
            "(--scene)"
        )
    return spec.stamp(f(task, seed))


def goal_scene_for_task(domain: str | DomainSpec, task: Task, scene: Scene) -> Scene | None:
    """A picture of the goal for a guide that reads images (the domain's ``goal_scene`` hook),
    or None when the domain cannot draw one."""
    f = _spec_of(domain).binding.hook("goal_scene")
    if f is None:
        return None
    try:
        return f(task, scene)
    except (SceneError, KeyError):
        return None
