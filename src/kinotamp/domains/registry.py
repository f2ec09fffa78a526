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

__all__ = [
    "Instance", "DomainSpec", "DOMAINS", "get_domain", "build_scene_for", "check_scene_against", "get_binding",
    "domain_for_pddl", "scene_for_task", "goal_scene_for_task",
]  # fmt: skip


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


# PDDL domain names -> shipped domain (the paper's Blocksworld domain is "blocksworld-original")
PDDL_NAMES = {"blocksworld-original": "blocksworld", "blocksworld": "blocksworld", "kitchen": "kitchen"}


def domain_for_pddl(pddl_name: str, scene_domain: str | None = None) -> str:
    """Which shipped domain's binding drives a task: the scene's, else the PDDL domain's name."""
    name = scene_domain or PDDL_NAMES.get(pddl_name.lower())
    if name not in DOMAINS:
        raise DomainError(
            f"no motion binding for PDDL domain '{pddl_name}'; kinotamp binds "
            f"{', '.join(sorted(PDDL_NAMES))} (or a scene whose 'domain' is one of {', '.join(DOMAINS)})"
        )
    return name


def get_binding(domain: str):
    """The binding module of a shipped domain (predicates -> geometric tests, actions -> motions)."""
    import importlib

    get_domain(domain)
    return importlib.import_module(f"kinotamp.domains.{domain}.binding")


def scene_for_task(domain: str, task, seed: int = 0):
    """A scene x0 for a grounded problem of a shipped domain, laid out from its initial state."""
    from kinotamp.errors import SceneError

    init = task.init
    if domain == "blocksworld":
        from kinotamp.domains.blocksworld.generator import BlocksworldInstance

        blocks = tuple(task.objects)
        above = {}
        for a in init:
            parts = a.strip("()").split()
            if parts[0] == "on" and len(parts) == 3:
                above[parts[2]] = parts[1]
        stacks = []
        for b in blocks:
            if f"(on-table {b})" in init:
                stack = [b]
                while stack[-1] in above:
                    stack.append(above[stack[-1]])
                stacks.append(tuple(stack))
        if sum(len(s) for s in stacks) != len(blocks):
            raise SceneError(f"{task.problem_file or 'problem'}: the initial state does not stack every block on the table")
        inst = BlocksworldInstance(len(blocks), seed, blocks, tuple(stacks), ())
    elif domain == "kitchen":
        from kinotamp.domains.kitchen.generator import FOODS, KitchenInstance

        foods = tuple(f for f in FOODS if f"(on {f} mytable)" in init)
        inst = KitchenInstance(len(foods), seed, foods, ())
    else:
        raise DomainError(f"unknown domain '{domain}'; shipped domains: {', '.join(DOMAINS)}")
    return build_scene_for(domain, inst, seed)


def goal_scene_for_task(domain: str, task, scene):
    """A picture of the goal for a guide that reads images: the goal's stacks (Blocksworld), or
    the foods to cook standing on the stove (Kitchen). None when the goal cannot be drawn."""
    import dataclasses

    from kinotamp.errors import SceneError

    goal = task.goal_pos
    try:
        if domain == "blocksworld":
            from kinotamp.domains.blocksworld.generator import BlocksworldInstance

            above = {}
            for a in goal:
                parts = a.strip("()").split()
                if parts[0] == "on" and len(parts) == 3:
                    above[parts[2]] = parts[1]
            tops = set(above.values())
            stacks = []
            for b in task.objects:
                if b in tops:
                    continue
                stack = [b]
                while stack[-1] in above:
                    stack.append(above[stack[-1]])
                stacks.append(tuple(stack))
            inst = BlocksworldInstance(len(task.objects), 0, tuple(task.objects), tuple(stacks), ())
            return build_scene_for(domain, inst, 0)
        if domain == "kitchen":
            cook = [a.strip("()").split()[1] for a in sorted(goal) if a.startswith("(cooked ")]
            stove = scene.region("mystove")
            top = scene.table_top + stove.height
            spots = [(dx, dy) for dy in (-0.045, 0.045) for dx in (-0.075, 0.0, 0.075)]
            objects = []
            for o in scene.objects:
                if o.name in cook:
                    dx, dy = spots[cook.index(o.name) % len(spots)]
                    pos = (stove.center[0] + dx, stove.center[1] + dy, top + o.size[2] / 2)
                    o = dataclasses.replace(o, pos=pos)
                objects.append(o)
            return dataclasses.replace(scene, objects=tuple(objects))
    except (SceneError, KeyError):
        return None
    return None
