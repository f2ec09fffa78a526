"""Blocksworld scenes laid out from a problem: its initial stacks (x0), or its goal's stacks (the
picture of the goal a guide that reads images is shown). Named by ``binding.toml``."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from kinotamp.domains.blocksworld.generator import BlocksworldInstance
from kinotamp.domains.blocksworld.scene import build_scene
from kinotamp.errors import SceneError
from kinotamp.model.atoms import Atom
from kinotamp.world.scene import Scene

if TYPE_CHECKING:
    from kinotamp.symbolic.pddl import Task

__all__ = ["scene_from_problem", "goal_scene"]


def _above(atoms: Iterable[str]) -> dict[str, str]:
    """Block -> the block on it, from the ``(on top below)`` atoms among ``atoms``."""
    above = {}
    for a in map(Atom.parse, atoms):
        if a.pred == "on" and len(a.args) == 2:
            above[a.args[1]] = a.args[0]
    return above


def scene_from_problem(task: Task, seed: int = 0) -> Scene:
    """x0 for a grounded Blocksworld problem: its initial stacks at seeded random spots."""
    init = task.init
    blocks = tuple(task.objects)
    above = _above(init)
    stacks = []
    for b in blocks:
        if f"(on-table {b})" in init:
            stack = [b]
            while stack[-1] in above:
                stack.append(above[stack[-1]])
            stacks.append(tuple(stack))
    if sum(len(s) for s in stacks) != len(blocks):
        raise SceneError(
            f"{task.problem_file or 'problem'}: the initial state does not stack every block on the table"
        )
    return build_scene(BlocksworldInstance(len(blocks), seed, blocks, tuple(stacks), ()), seed)


def goal_scene(task: Task, scene: Scene) -> Scene:
    """The goal's stacks (blocks the goal leaves free stand alone)."""
    above = _above(task.goal_pos)
    tops = set(above.values())
    stacks = []
    for b in task.objects:
        if b in tops:
            continue
        stack = [b]
        while stack[-1] in above:
            stack.append(above[stack[-1]])
        stacks.append(tuple(stack))
    return build_scene(BlocksworldInstance(len(task.objects), 0, tuple(task.objects), tuple(stacks), ()), 0)
