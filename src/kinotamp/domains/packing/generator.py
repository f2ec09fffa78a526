"""Seeded random Packing instances: ``n`` boxes of mixed lengths (and heights) and a tray sized so
that they fill at least 70% of its floor in one row."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinotamp.errors import DomainError

__all__ = ["PackingInstance", "generate", "MIN_N", "MAX_N", "DEPTH", "TRAY_WIDTH", "FILL"]

MIN_N, MAX_N = 2, 6
DEPTH = 0.065  # every box's depth across the tray (the Panda grasps it across, up to 7 cm)
TRAY_WIDTH = 0.082  # inside the walls, across
FILL = 0.72  # the boxes' footprints over the tray's floor


@dataclass(frozen=True, slots=True)
class PackingInstance:
    """A packing problem: boxes of given sizes to put into a tray of a given length."""

    n: int
    seed: int
    boxes: tuple[str, ...]
    sizes: tuple[tuple[float, float, float], ...]  # (across, along, height) of each box
    tray_length: float  # inside the walls, along the row

    @property
    def name(self) -> str:
        """The instance's name, ``packing-nN-sS``."""
        return f"packing-n{self.n}-s{self.seed}"

    @property
    def fill(self) -> float:
        """The fraction of the tray's floor the boxes' footprints cover."""
        return sum(s[0] * s[1] for s in self.sizes) / (TRAY_WIDTH * self.tray_length)

    def to_pddl(self) -> str:
        """The instance as a PDDL problem."""
        init = ["(hand-empty)", *(f"(on-table {b})" for b in self.boxes)]
        goal = [f"(in {b} tray)" for b in self.boxes]
        return (
            f"(define (problem {self.name})\n"
            "  (:domain packing)\n"
            f"  (:objects tray - tray {' '.join(self.boxes)} - box)\n"
            "  (:init\n" + "".join(f"    {a}\n" for a in init) + "  )\n"
            "  (:goal (and\n" + "".join(f"    {a}\n" for a in goal) + "  ))\n"
            ")\n"
        )


def generate(n: int, seed: int) -> PackingInstance:
    """``n`` boxes 7.5-11 cm long and 6-8 cm tall; the tray's length makes them fill 72% of it."""
    if not MIN_N <= n <= MAX_N:
        raise DomainError(f"packing needs n between {MIN_N} and {MAX_N} boxes, got n={n}")
    if seed < 0:
        raise DomainError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng([seed, n, 0x7E7])
    sizes = tuple(
        (DEPTH, round(float(rng.uniform(0.075, 0.11)), 3), round(float(rng.uniform(0.06, 0.08)), 3))
        for _ in range(n)
    )
    length = sum(s[0] * s[1] for s in sizes) / (FILL * TRAY_WIDTH)
    return PackingInstance(n, seed, tuple(f"box{i}" for i in range(n)), sizes, round(length, 4))
