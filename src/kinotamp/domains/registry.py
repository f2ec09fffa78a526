"""The shipped domains by name: their PDDL text and their seeded instance generators."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Protocol

from kinotamp.domains.blocksworld import generator as _bw
from kinotamp.domains.kitchen import generator as _kitchen
from kinotamp.errors import DomainError
from kinotamp.fileio import write_text_atomic

__all__ = ["Instance", "DomainSpec", "DOMAINS", "get_domain", "build_scene_for", "check_scene_against"]


class Instance(Protocol):
    n: int
    seed: int

    @property
    def name(self) -> str: ...

    def to_pddl(self) -> str: ...


@dataclass(frozen=True, slots=True)
class DomainSpec:
    name: str
    package: str
    generator: Callable[[int, int], Instance]
    summary: str

    def domain_text(self) -> str:
        return resources.files(self.package).joinpath("domain.pddl").read_text(encoding="utf-8")

    def generate(self, n: int, seed: int) -> Instance:
        return self.generator(n, seed)

    def write(self, n: int, seed: int, out: str | Path) -> tuple[Path, Path]:
        """Write ``out/domain.pddl`` and ``out/problem.pddl``; returns their paths."""
        inst = self.generate(n, seed)
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        dom, prob = out / "domain.pddl", out / "problem.pddl"
        write_text_atomic(dom, self.domain_text())
        write_text_atomic(prob, inst.to_pddl())
        return dom, prob


DOMAINS: dict[str, DomainSpec] = {
    "blocksworld": DomainSpec(
        "blocksworld",
        "kinotamp.domains.blocksworld",
        _bw.generate,
        "n coloured blocks in 2-3 stacks, restack them into a new order (PR2 left arm)",
    ),
    "kitchen": DomainSpec(
        "kitchen",
        "kinotamp.domains.kitchen",
        _kitchen.generate,
        "clean n foods on the sink, then cook them on the stove (KUKA iiwa)",
    ),
}


def get_domain(name: str) -> DomainSpec:
    try:
        return DOMAINS[name]
    except KeyError:
        raise DomainError(f"unknown domain '{name}'; shipped domains: {', '.join(DOMAINS)}") from None


def build_scene_for(domain: str, instance: Instance, seed: int | None = None):
    """The initial scene x0 of a generated instance (imports MuJoCo-free scene code only)."""
    if domain == "blocksworld":
        from kinotamp.domains.blocksworld.scene import build_scene
    elif domain == "kitchen":
        from kinotamp.domains.kitchen.scene import build_scene
    else:
        raise DomainError(f"unknown domain '{domain}'; shipped domains: {', '.join(DOMAINS)}")
    return build_scene(instance, seed)  # type: ignore[arg-type]


def check_scene_against(scene, task) -> None:
    """The scene's free objects are exactly the task's movable objects."""
    from kinotamp.errors import SceneError

    if scene.domain == "kitchen":
        from kinotamp.domains.kitchen.generator import FOODS

        movable = [o for o in task.objects if o in FOODS]
    else:
        movable = [o for o, t in task.objects.items()]
    have = {o.name for o in scene.objects}
    missing = sorted(set(movable) - have)
    if missing:
        raise SceneError(f"{scene.source or 'scene'}: objects: the problem names {', '.join(missing)}, which the scene lacks")
    extra = sorted(have - set(movable))
    if extra:
        raise SceneError(f"{scene.source or 'scene'}: objects: {', '.join(extra)} is not an object of the problem")
