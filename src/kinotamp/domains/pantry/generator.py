"""Seeded random Pantry instances: ``n`` groceries, the first ceil(n/2) (in a shuffled order) in the
closed drawer and the rest on the table; the goal puts the drawer's on the tray, the table's in the
drawer, and the drawer closed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinotamp.errors import DomainError

__all__ = ["PantryInstance", "generate", "GROCERIES", "MIN_N", "MAX_N", "DRAWER_SLOTS", "TABLE_SLOTS"]

GROCERIES = ("rice", "tea", "soup", "beans", "oats", "salt")
MIN_N, MAX_N = 1, 6
DRAWER_SLOTS = 3  # one row across the drawer's front part
TABLE_SLOTS = 3


@dataclass(frozen=True, slots=True)
class PantryInstance:
    """A pantry problem: which groceries start in the drawer and which on the table."""

    n: int
    seed: int
    in_drawer: tuple[str, ...]
    on_table: tuple[str, ...]

    @property
    def name(self) -> str:
        """The instance's name, ``pantry-nN-sS``."""
        return f"pantry-n{self.n}-s{self.seed}"

    def to_pddl(self) -> str:
        """The instance as a PDDL problem."""
        init = ["(hand-empty)", "(closed drawer)"]
        init += [f"(in {i} drawer)" for i in self.in_drawer]
        init += [f"(on-table {i})" for i in self.on_table]
        goal = [f"(on {i} tray)" for i in self.in_drawer] + [f"(in {i} drawer)" for i in self.on_table]
        goal.append("(closed drawer)")
        items = " ".join((*self.in_drawer, *self.on_table))
        return (
            f"(define (problem {self.name})\n"
            "  (:domain pantry)\n"
            f"  (:objects drawer - drawer tray - tray {items} - item)\n"
            "  (:init\n" + "".join(f"    {a}\n" for a in init) + "  )\n"
            "  (:goal (and\n" + "".join(f"    {a}\n" for a in goal) + "  ))\n"
            ")\n"
        )


def generate(n: int, seed: int) -> PantryInstance:
    """``n`` of the six groceries in a seeded order; the first ceil(n/2) start in the drawer."""
    if not MIN_N <= n <= MAX_N:
        raise DomainError(f"pantry needs n between {MIN_N} and {MAX_N} groceries, got n={n}")
    if seed < 0:
        raise DomainError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng([seed, n, 0xD2A])
    names = [GROCERIES[int(i)] for i in rng.permutation(len(GROCERIES))[:n]]
    k = (n + 1) // 2
    return PantryInstance(n, seed, tuple(names[:k]), tuple(names[k:]))
