"""Seeded random Sorting instances: ``n`` items (boxes and cylinders) of three colours, a third of
them (at least one) starting on top of another item; the goal puts each in its colour's bin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinotamp.errors import DomainError

__all__ = ["SortingInstance", "generate", "COLOURS", "MIN_N", "MAX_N"]

COLOURS = ("red", "green", "blue")
MIN_N, MAX_N = 4, 10


@dataclass(frozen=True, slots=True)
class SortingInstance:
    """A sorting problem: coloured items in stacks to be sorted by colour."""

    n: int
    seed: int
    items: tuple[str, ...]  # named colour + shape + index, e.g. red-box0
    shapes: tuple[str, ...]  # "box" or "cylinder" per item
    stacks: tuple[tuple[str, ...], ...]  # bottom to top

    @property
    def name(self) -> str:
        """The instance's name, ``sorting-nN-sS``."""
        return f"sorting-n{self.n}-s{self.seed}"

    def colour(self, item: str) -> str:
        """The colour an item's name starts with."""
        return item.split("-")[0]

    def to_pddl(self) -> str:
        """The instance as a PDDL problem."""
        init = ["(hand-empty)"]
        for st in self.stacks:
            init.append(f"(on-table {st[0]})")
            init.extend(f"(on {top} {below})" for below, top in zip(st, st[1:]))
            init.append(f"(clear {st[-1]})")
        goal = [f"(in {i} {self.colour(i)}bin)" for i in self.items]
        bins = " ".join(f"{c}bin" for c in COLOURS)
        return (
            f"(define (problem {self.name})\n"
            "  (:domain sorting)\n"
            f"  (:objects {bins} - bin {' '.join(self.items)} - item)\n"
            "  (:init\n" + "".join(f"    {a}\n" for a in init) + "  )\n"
            "  (:goal (and\n" + "".join(f"    {a}\n" for a in goal) + "  ))\n"
            ")\n"
        )


def generate(n: int, seed: int) -> SortingInstance:
    """Colours dealt round-robin then shuffled, shapes at random, n // 3 items (at least one) put on
    top of others (boxes only carry; stacks are two high)."""
    if not MIN_N <= n <= MAX_N:
        raise DomainError(f"sorting needs n between {MIN_N} and {MAX_N} items, got n={n}")
    if seed < 0:
        raise DomainError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng([seed, n, 0x5027])
    colours = [COLOURS[i % 3] for i in rng.permutation(n)]
    shapes = ["box" if rng.random() < 0.5 else "cylinder" for _ in range(n)]
    items = [f"{c}-{s[:3]}{i}" for i, (c, s) in enumerate(zip(colours, shapes))]
    stacked = max(1, n // 3)
    order = [int(i) for i in rng.permutation(n)]
    bottoms = [i for i in order if shapes[i] == "box"][:stacked]
    if not bottoms:  # no box at all: the first item becomes one
        shapes[order[0]] = "box"
        items[order[0]] = f"{colours[order[0]]}-box{order[0]}"
        bottoms = [order[0]]
    rest = [i for i in order if i not in bottoms]
    stacks: list[tuple[str, ...]] = [(items[b], items[rest.pop()]) for b in bottoms if rest]
    stacks += [(items[i],) for i in rest]
    return SortingInstance(n, seed, tuple(items), tuple(shapes), tuple(sorted(stacks)))
