"""kinotamp: kinodynamic task and motion planning with a hybrid state tree.

After Kwon & Kim, "Kinodynamic Task and Motion Planning using VLM-guided and Interleaved
Sampling". Importing this package has no side effects.
"""

from kinotamp.errors import (
    DomainError,
    KinoTampError,
    PDDLError,
    PlanError,
    PlannerCrashError,
    PlannerError,
    PlannerTimeoutError,
    UnsolvableError,
)

__version__ = "0.1.0"

__all__ = [
    "DomainError",
    "KinoTampError",
    "PDDLError",
    "PlanError",
    "PlannerCrashError",
    "PlannerError",
    "PlannerTimeoutError",
    "UnsolvableError",
    "__version__",
]
