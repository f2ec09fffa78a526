"""Seeded random Blocksworld instances, as in the paper's experiments.

``n`` blocks named by colour are divided at random into 2 or 3 stacks on the table; the goal is a
new random arrangement (1 to 3 stacks), never equal to the initial one, stated in full with
``on`` and ``on-table`` atoms like the paper's problem files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinotamp.errors import DomainError

__all__ = ["COLOURS", "BlocksworldInstance", "generate"]

# Colour names of the paper's blocks first, then more for larger instances.
COLOURS = (
    "red",
    "green",
    "blue",
    "yellow",
    "cyan",
    "magenta",
    "grey",
    "brown",
    "white",
    "orange",
    "purple",
    "pink",
    "black",
    "olive",
    "navy",
    "teal",
    "lime",
    "maroon",
    "coral",
    "gold",
    "silver",
    "indigo",
    "beige",
    "violet",
)

MIN_N, MAX_N = 2, len(COLOURS)

Stacks = tuple[tuple[str, ...], ...]  # each stack bottom to top


@dataclass(frozen=True, slots=True)
class BlocksworldInstance:
    """A Blocksworld problem of ``n`` blocks drawn with ``seed``: the blocks, and the initial and goal
    stacks (each bottom to top)."""

    n: int
    seed: int
    blocks: tuple[str, ...]
    init: Stacks
    goal: Stacks

    @property
    def name(self) -> str:
        """The instance's name: ``blocksworld-nN-sSEED``."""
        return f"blocksworld-n{self.n}-s{self.seed}"

    def to_pddl(self) -> str:
        """The PDDL problem: the initial stacks with ``arm-empty`` and ``clear`` atoms, the goal's
        stacks in full with ``on`` and ``on-table`` atoms."""
        init = ["(arm-empty)"]
        for stack in self.init:
            init.append(f"(on-table {stack[0]})")
            init.extend(f"(on {top} {below})" for below, top in zip(stack, stack[1:]))
            init.append(f"(clear {stack[-1]})")
        goal = []
        for stack in self.goal:
            goal.append(f"(on-table {stack[0]})")
            goal.extend(f"(on {top} {below})" for below, top in zip(stack, stack[1:]))
        return (
            f"(define (problem {self.name})\n"
            "  (:domain blocksworld-original)\n"
            f"  (:objects {' '.join(self.blocks)})\n"
            "  (:init\n" + "".join(f"    {a}\n" for a in init) + "  )\n"
            "  (:goal (and\n" + "".join(f"    {a}\n" for a in goal) + "  ))\n"
            ")\n"
        )


def _split(rng: np.random.Generator, blocks: list[str], stacks: int) -> Stacks:
    """Cut a random permutation of ``blocks`` into ``stacks`` non-empty stacks."""
    order = [blocks[i] for i in rng.permutation(len(blocks))]
    cuts = sorted(int(c) for c in rng.choice(np.arange(1, len(blocks)), size=stacks - 1, replace=False))
    bounds = [0, *cuts, len(blocks)]
    return tuple(tuple(order[a:b]) for a, b in zip(bounds, bounds[1:]))


# The PR2 reaches the top of a six-block tower from above, no higher (see the scene's torso).
MAX_HEIGHT = 6
# Past 12 blocks, towers of at most four, in more stacks: with six-block towers the left arm's
# elbow meets the towers it reaches past (Blocksworld n=20, seed 600: 1364 put-downs refused, the
# elbow against a tower in the middle of the table), and lower towers widen the part of the
# table the arm reaches (benchmarks/reach_map.py --height 3: out to x = 0.74 and y = 0.71).
LARGE_N, LARGE_MAX_HEIGHT = 12, 4


def max_height(n: int) -> int:
    """The tallest tower an instance of ``n`` blocks starts or ends with."""
    return MAX_HEIGHT if n <= LARGE_N else LARGE_MAX_HEIGHT


def _split_capped(rng: np.random.Generator, blocks: list[str], lo: int, hi: int) -> Stacks:
    """Like :func:`_split` with between ``lo`` and ``hi`` stacks, none taller than
    :func:`max_height` (redrawn until so; for n <= 6 the first draw always is, so those instances
    are unchanged). Past ``LARGE_N`` blocks the fewest stacks that can hold them, or one more."""
    height = max_height(len(blocks))
    need = -(-len(blocks) // height)
    lo, hi = max(lo, need), max(hi, need)
    if len(blocks) > LARGE_N:  # six stacks at most: what fits 0.16 m apart where the arm reaches
        lo, hi = need, min(need + 1, 6)
    while True:
        stacks = _split(rng, blocks, int(rng.integers(lo, hi + 1)))
        if max(len(x) for x in stacks) <= height:
            return stacks


def _canonical(stacks: Stacks) -> frozenset[tuple[str, ...]]:
    return frozenset(stacks)


def generate(n: int, seed: int) -> BlocksworldInstance:
    """The seeded random instance of ``n`` blocks (``DomainError`` when ``n`` or ``seed`` is out of
    range): 2 or 3 initial stacks, a different goal of 1 to 3 stacks."""
    if not MIN_N <= n <= MAX_N:
        raise DomainError(
            f"blocksworld needs n between {MIN_N} and {MAX_N} blocks, got n={n} (at most {MAX_N}: the "
            f"colours that name the blocks, and the {-(-MAX_N // LARGE_MAX_HEIGHT)} towers of "
            f"{LARGE_MAX_HEIGHT} that the part of the table the PR2's left arm reaches holds)"
        )
    if seed < 0:
        raise DomainError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng([seed, n, 0xB10C])
    # the first 16 colours up to 16 blocks (the instances made before there were 24 stay as they were)
    palette = COLOURS[:16] if n <= 16 else COLOURS
    blocks = [palette[i] for i in sorted(rng.choice(len(palette), size=n, replace=False))]
    blocks = [blocks[i] for i in rng.permutation(n)]
    init = _split_capped(rng, blocks, 2, min(3, n))
    while True:
        goal = _split_capped(rng, blocks, 1, min(3, n))
        if _canonical(goal) != _canonical(init):
            break
    return BlocksworldInstance(n, seed, tuple(blocks), init, goal)
