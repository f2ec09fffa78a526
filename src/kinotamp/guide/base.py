"""What a guide is: it picks the successor to follow and the node to back up to.

A guide sees the search through a :class:`GuideContext`: the tree, the state graph, the task's
PDDL text, views of any node rendered on demand, and the search's deadline. Guides return a
:class:`Choice` naming a node and saying why; a guide that could not decide by itself (a model that failed to answer) says so
with ``fallback=True``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from kinotamp.motion.feedback import Violation
from kinotamp.search.tree import HybridNode, HybridTree
from kinotamp.symbolic.graph import StateGraph

__all__ = ["Choice", "GuideContext", "GuideStats", "Guide"]


@dataclass(frozen=True, slots=True)
class Choice:
    node: int
    reason: str
    fallback: bool = False
    # for a backtrack: actions the search should try last when it resumes at the node (they led
    # into the conflict however they are sampled)
    avoid: tuple[str, ...] = ()


@dataclass(slots=True)
class GuideStats:
    calls: int = 0
    fallbacks: int = 0
    model_requests: int = 0
    cache_hits: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency: float = 0.0
    errors: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "calls": self.calls, "fallbacks": self.fallbacks, "model_requests": self.model_requests,
            "cache_hits": self.cache_hits, "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens, "latency_s": round(self.latency, 3),
            "errors": self.errors[:20],
        }  # fmt: skip


@dataclass(slots=True)
class GuideContext:
    tree: HybridTree
    graph: StateGraph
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
    name: str
    stats: GuideStats

    def choose_successor(self, ctx: GuideContext, node: HybridNode, children: list[HybridNode]) -> Choice: ...

    def choose_backtrack(
        self, ctx: GuideContext, stuck: HybridNode, candidates: list[HybridNode], feedback: list[Violation]
    ) -> Choice: ...
