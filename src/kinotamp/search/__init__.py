"""The hybrid state tree search: the tree, node expansion, and the planner (``kinotamp.solve``).

The planner's names are imported on first use: guides import this package's tree types, and the
planner imports the guides.
"""

from kinotamp.search.expand import LocalExpander, PoolExpander, RefineJob, RefineOutcome
from kinotamp.search.tree import Attempt, HybridNode, HybridTree

_PLANNER = ("Planner", "PlanStep", "Progress", "SearchStats", "Solution", "SolveStatus", "solve")


def __getattr__(name: str):
    if name in _PLANNER:
        from kinotamp.search import planner

        return getattr(planner, name)
    raise AttributeError(f"module 'kinotamp.search' has no attribute '{name}'")


__all__ = ["LocalExpander", "PoolExpander", "RefineJob", "RefineOutcome", "Attempt", "HybridNode", "HybridTree", *_PLANNER]
