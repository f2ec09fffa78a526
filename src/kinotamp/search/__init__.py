"""The hybrid state tree search: node expansion and the planner (``kinotamp.solve``), and the
replay of a solution in a fresh world (:mod:`kinotamp.search.replay`).

The tree itself and what a guide is live in :mod:`kinotamp.model`, which this package and
:mod:`kinotamp.guide` both import.
"""

from kinotamp.search.expand import ActionRefiner, LocalExpander, PoolExpander, RefineJob, RefineOutcome
from kinotamp.search.planner import Planner, solve
from kinotamp.search.solution import PlanStep, Progress, SearchStats, Solution, SolveStatus

__all__ = [
    "ActionRefiner",
    "LocalExpander",
    "PoolExpander",
    "RefineJob",
    "RefineOutcome",
    "Planner",
    "PlanStep",
    "Progress",
    "SearchStats",
    "Solution",
    "SolveStatus",
    "solve",
]
