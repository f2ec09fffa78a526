"""Why a refinement failed: re-exported from :mod:`kinotamp.model.violations`, where the
violation kinds live so that the search, the guides and the motion layer share one definition."""

from kinotamp.model.violations import ExecutionCause, Violation, ViolationKind

__all__ = ["ViolationKind", "ExecutionCause", "Violation"]
