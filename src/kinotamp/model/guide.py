"""What a guide is: it picks the successor to follow and the node to back up to.

A guide sees the search through a :class:`GuideContext`: the tree, the state graph (as a
:class:`GraphView`: the out-edges of a state), the task's PDDL text, views of any node rendered on
demand, and the search's deadline. Guides return a :class:`Choice` naming a node and saying why; a
guide that could not decide by itself (a model that failed to answer) says so with
``fallback=True``. The guides are in :mod:`kinotamp.guide`; the search calls them through
:class:`Guide` and nothing else.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from kinotamp.model.tree import HybridNode, HybridTree
from kinotamp.model.violations import Violation

__all__ = ["Choice", "EdgeView", "GraphView", "GuideContext", "GuideStats", "Guide"]


class EdgeView(Protocol):
    """An edge of the state graph as a guide reads it (:class:`kinotamp.symbolic.GraphEdge`)."""

    @property
    def target(self) -> int:
        """The state the edge's action leads to."""
        ...

    @property
    def action(self) -> str:
        """The ground action, e.g. ``unstack b4 b2``."""
        ...


class GraphView(Protocol):
    """The state graph as a guide reads it (:class:`kinotamp.symbolic.StateGraph`)."""

    def out_edges(self, node: int) -> Sequence[EdgeView]:
        """The edges out of state ``node``."""
        ...


@dataclass(frozen=True, slots=True)
class Choice:
    """A guide's decision: the node to follow (or resume at), why, and whether it fell back."""

    node: int
    reason: str
    fallback: bool = False
    # for a backtrack: actions the search should try last when it resumes at the node (they led
    # into the conflict however they are sampled)
    avoid: tuple[str, ...] = ()


@dataclass(slots=True)
class GuideStats:
    """What a guide did: decisions, fallbacks, model requests and their tokens and latency."""

    calls: int = 0
    fallbacks: int = 0
    model_requests: int = 0
    cache_hits: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency: float = 0.0
    errors: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """Plain data for ``stats.json``."""
        return {
            "calls": self.calls,
            "fallbacks": self.fallbacks,
            "model_requests": self.model_requests,
            "cache_hits": self.cache_hits,
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            "latency_s": round(self.latency, 3),
            "errors": self.errors[:20],
        }


@dataclass(slots=True)
class GuideContext:
    """The search as a guide sees it (built by the planner, read by the guide)."""

    tree: HybridTree
    graph: GraphView
    domain_text: str
    problem_text: str
    views: Callable[[HybridNode], dict[str, np.ndarray]]  # front, top, left, right
    goal_views: Callable[[], dict[str, np.ndarray] | None]
    movable: frozenset[str] = frozenset()
    # ``time.perf_counter()`` at which the search's time is up; a guide's model calls and their
    # retries end by then (None: no limit)
    deadline: float | None = None

    def time_left(self) -> float | None:
        """Seconds until :attr:`deadline`, or None without one."""
        return None if self.deadline is None else self.deadline - time.perf_counter()


class Guide(Protocol):
    """Picks the successor to follow and, when the search is stuck, the node to back up to."""

    name: str
    stats: GuideStats

    def choose_successor(self, ctx: GuideContext, node: HybridNode, children: list[HybridNode]) -> Choice:
        """The child of ``node`` to follow next."""
        ...

    def choose_backtrack(
        self, ctx: GuideContext, stuck: HybridNode, candidates: list[HybridNode], feedback: list[Violation]
    ) -> Choice:
        """The node among ``candidates`` to resume at, given why ``stuck`` had no successor."""
        ...
