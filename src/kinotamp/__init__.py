"""kinotamp: kinodynamic task and motion planning with a hybrid state tree.

After Kwon & Kim, "Kinodynamic Task and Motion Planning using VLM-guided and Interleaved
Sampling". Importing this package has one side effect: it sets ``MUJOCO_GL=egl`` when nothing
else is set, since MuJoCo chooses its GL back end when it is first imported and the default
(GLFW) needs a display.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from kinotamp.errors import (  # noqa: E402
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
