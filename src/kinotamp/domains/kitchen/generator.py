"""Seeded random Kitchen instances, as in the paper's experiments.

All six foods start on the table; the goal is ``n`` of them, chosen at random, cooked. The foods
are constants of the domain, so the problem declares no objects of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinotamp.errors import DomainError

__all__ = ["FOODS", "KitchenInstance", "generate"]

FOODS = ("radish", "egg", "bacon", "chicken", "celery", "apple")
MIN_N, MAX_N = 1, len(FOODS)


@dataclass(frozen=True, slots=True)
class KitchenInstance:
    """A kitchen problem: the foods on the table and the ones to cook."""

    n: int
    seed: int
    foods: tuple[str, ...]  # every food in the scene
    goal: tuple[str, ...]  # the foods to cook

    @property
    def name(self) -> str:
        """The instance's name, ``kitchen-nN-sS``."""
        return f"kitchen-n{self.n}-s{self.seed}"

    def to_pddl(self) -> str:
        """The instance as a PDDL problem."""
        init = ["(hand-empty)", "(flow-ok)", *(f"(on {f} mytable)" for f in self.foods)]
        goal = [f"(cooked {f})" for f in self.goal]
        return (
            f"(define (problem {self.name})\n"
            "  (:domain kitchen)\n"
            "  (:objects)\n"
            "  (:init\n" + "".join(f"    {a}\n" for a in init) + "  )\n"
            "  (:goal (and\n" + "".join(f"    {a}\n" for a in goal) + "  ))\n"
            ")\n"
        )


def generate(n: int, seed: int) -> KitchenInstance:
    """A seeded random kitchen instance with ``n`` foods to cook."""
    if not MIN_N <= n <= MAX_N:
        raise DomainError(f"kitchen needs n between {MIN_N} and {MAX_N} foods to cook, got n={n}")
    if seed < 0:
        raise DomainError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng([seed, n, 0x6177])
    goal = tuple(FOODS[i] for i in rng.choice(len(FOODS), size=n, replace=False))
    return KitchenInstance(n, seed, FOODS, goal)
