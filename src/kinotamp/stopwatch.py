"""A stopwatch that files the time between laps under named stages."""

from __future__ import annotations

import time

__all__ = ["Stopwatch"]


class Stopwatch:
    """``lap(stage)`` adds the seconds since the previous lap (or the start) to ``stages[stage]``."""

    def __init__(self, stages: dict[str, float], start: float | None = None) -> None:
        self.stages = stages
        self.t = time.perf_counter() if start is None else start

    def lap(self, stage: str) -> float:
        """Add the time since the last lap to ``stage``; that time."""
        now = time.perf_counter()
        dt = now - self.t
        self.stages[stage] += dt
        self.t = now
        return dt
