"""Joint-space motion planning with OMPL's RRT-Connect and a MuJoCo validity checker.

An :class:`RRTQuery` is built first (start, goal, bounds, budgets, seed), then run with
:func:`plan_path`. The search stops after a budget of collision checks rather than of seconds, so
the same seed gives the same path on a fast or a busy machine; a wall-clock cap (``time_limit``)
only guards against a runaway query. The path is then shortened by :func:`_shorten`, whose steps
are bounded by the path's length in states. OMPL checks motions at
``resolution`` of the space's extent; the simplified path is then checked again, edge by edge,
at ``edge_step`` radians per joint by the same checker, so a returned path never grazes an
obstacle between OMPL's samples.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from kinotamp.motion.collision import CollisionChecker, Contact, segment_states

__all__ = ["RRTQuery", "RRTResult", "plan_path"]

ou.setLogLevel(ou.LogLevel.LOG_NONE)

ESCAPE = 0.05  # rad around a start that lies inside the safety margin


@dataclass(frozen=True, slots=True)
class RRTQuery:
    """One RRT-Connect query: start, goal, joint bounds, seed and its limits."""

    start: np.ndarray
    goal: np.ndarray
    bounds: np.ndarray  # (dof, 2)
    seed: int
    time_limit: float = 5.0  # s, a safety cap only
    max_checks: int = 20000  # collision checks RRT-Connect may spend
    step_range: float = 0.5  # RRT-Connect's extension length, rad
    resolution: float = 0.004  # OMPL's motion-check resolution, as a fraction of the extent
    edge_step: float = 0.01  # the final re-check, rad per joint


@dataclass(frozen=True, slots=True)
class RRTResult:
    """An RRT-Connect answer: the path, or why there is none."""

    path: np.ndarray | None  # (M, dof), start and goal included; None when no path was found
    seconds: float
    reason: str = ""  # why there is no path
    contact: Contact | None = None


def plan_path(query: RRTQuery, checker: CollisionChecker, attempts: int = 2) -> RRTResult:
    """Plan with the checker's current query set-up (see :meth:`CollisionChecker.set_query`).

    When the simplified path fails the fine re-check, planning is tried again (up to ``attempts``
    times in all) with a four times finer OMPL resolution and the next seed."""
    t0 = time.perf_counter()
    result = _plan_once(query, checker)
    for k in range(1, attempts):
        if result.path is not None or result.contact is None or "smoothed" not in result.reason:
            break
        finer = dataclasses.replace(query, seed=query.seed + k, resolution=query.resolution / 4)
        result = _plan_once(finer, checker)
    return dataclasses.replace(result, seconds=time.perf_counter() - t0)


def _plan_once(query: RRTQuery, checker: CollisionChecker) -> RRTResult:
    """One query: the straight line where it is free, else RRT-Connect and its simplified path,
    re-checked segment by segment at ``edge_step``."""
    t0 = time.perf_counter()
    start, goal = np.asarray(query.start, float), np.asarray(query.goal, float)
    escape = _start_escape(checker, start, goal)
    if not isinstance(escape, float):
        reason, refused = escape
        return RRTResult(None, time.perf_counter() - t0, reason, refused)
    valid = _validity(checker, start, escape)
    if _segment_ok(valid, start, goal, query.edge_step):  # the straight line is free
        return RRTResult(np.stack([start, goal]), time.perf_counter() - t0)
    path = _rrt_connect(query, checker, valid, start, goal, t0 + query.time_limit)
    if path is None:
        return RRTResult(
            None,
            time.perf_counter() - t0,
            f"RRT-Connect found no path within {query.max_checks} collision checks",
        )
    path[0], path[-1] = start, goal
    for a, b in zip(path[:-1], path[1:]):
        if not _segment_ok(valid, a, b, query.edge_step):
            hit = checker.path_contact(np.stack([a, b]), query.edge_step)
            return RRTResult(
                None, time.perf_counter() - t0, f"the smoothed path touches an obstacle: {hit}", hit
            )
    return RRTResult(path, time.perf_counter() - t0)


def _start_escape(
    checker: CollisionChecker, start: np.ndarray, goal: np.ndarray
) -> float | tuple[str, Contact]:
    """How far (rad) the path may travel inside the safety margin to leave the start: 0, or
    ``ESCAPE`` where the start is within the margin but touches nothing; (why, contact) where the
    goal or the start is in collision."""
    hit = checker.contact(goal)
    if hit is not None:
        return f"the goal configuration is in collision: {hit}", hit
    hit = checker.contact(start)
    if hit is None:
        return 0.0
    if hit.depth >= 0:  # a real contact: the arm is stuck
        return f"the start configuration is in collision: {hit}", hit
    # The executed arm ended a little off its plan, inside the safety margin but touching nothing:
    # let the path leave through the margin (states within ESCAPE rad of the start that touch nothing).
    return float(ESCAPE)


def _rrt_connect(
    query: RRTQuery,
    checker: CollisionChecker,
    valid: Callable[[Any], bool],
    start: np.ndarray,
    goal: np.ndarray,
    deadline: float,
) -> np.ndarray | None:
    """OMPL's RRT-Connect from ``start`` to ``goal`` and its simplification, within the query's
    collision-check budgets and ``deadline``; the path, or None when none was found."""
    dof = len(start)
    ou.RNG.setSeed(int(query.seed) % (2**31 - 1) + 1)
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i, (lo, hi) in enumerate(query.bounds):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: valid([s[i] for i in range(dof)]))
    si = setup.getSpaceInformation()
    si.setStateValidityCheckingResolution(query.resolution)
    a, b = space.allocState(), space.allocState()
    for i in range(dof):
        a[i], b[i] = float(start[i]), float(goal[i])
    setup.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(si)
    planner.setRange(query.step_range)
    setup.setPlanner(planner)

    def budget(n: int) -> Any:
        c0 = checker.checks
        return ob.PlannerTerminationCondition(
            lambda: checker.checks - c0 >= n or time.perf_counter() > deadline
        )

    try:
        solved = setup.solve(budget(query.max_checks))
        if not (solved and setup.haveExactSolutionPath()):
            return None
        p = setup.getSolutionPath()
        _shorten(og.PathSimplifier(si), p)
        return np.array([[p.getState(k)[i] for i in range(dof)] for k in range(p.getStateCount())])
    finally:
        setup.clear()
        del setup, planner, si, space, bounds, a, b


def _shorten(simplifier: Any, path: Any) -> None:
    """Shorten an RRT-Connect path in place: drop the vertices it can go straight past, cut
    across between points inside its segments, and drop vertices once more.

    OMPL's full ``simplify`` (these steps, repeated, then B-spline smoothing, with a check budget
    it looks at only between steps) spent 5.4 times more collision checks than these three on the
    same 70 paths of a Blocksworld n=20 search (113.5k against 20.9k; RRT-Connect itself spent
    about a fifth of what it did), and its paths took 5 % longer to execute: the timing stops at
    every corner, and smoothing adds corners (benchmarks/path_shortening.py,
    benchmarks/results/path-shortening/)."""
    simplifier.reduceVertices(path)
    simplifier.partialShortcutPath(path)
    simplifier.reduceVertices(path)


def _validity(checker: CollisionChecker, start: np.ndarray, escape: float):
    """The state validity test: collision-free, or (with ``escape`` > 0) near the start and
    within the margin only, touching nothing."""
    if escape <= 0:
        return checker.valid

    def valid(q) -> bool:
        hit = checker.contact(q)
        if hit is None:
            return True
        return hit.depth < 0 and float(np.abs(np.asarray(q) - start).max()) <= escape

    return valid


def _segment_ok(valid, q0, q1, step: float) -> bool:
    return all(valid(q) for q in segment_states(q0, q1, step))
