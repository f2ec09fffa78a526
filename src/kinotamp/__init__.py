"""kinotamp: kinodynamic task and motion planning with a hybrid state tree.

After Kwon & Kim, "Kinodynamic Task and Motion Planning using VLM-guided and Interleaved
Sampling". Importing this package has one side effect: it sets ``MUJOCO_GL=egl`` when nothing
else is set, since MuJoCo chooses its GL back end when it is first imported and the default
(GLFW) needs a display.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from kinotamp.errors import (  # noqa: E402
    ConfigError,
    DomainError,
    GuideError,
    KinoTampError,
    PDDLError,
    PlanError,
    PlannerCrashError,
    PlannerError,
    PlannerTimeoutError,
    SceneError,
    UnsolvableError,
)

__version__ = "0.1.0"

# The planner's public entry points, imported on first use (they load MuJoCo, OMPL and mink).
_LAZY = {
    "solve": "kinotamp.search.planner",
    "Solution": "kinotamp.search.solution",
    "SearchStats": "kinotamp.search.solution",
    "SolveStatus": "kinotamp.search.solution",
    "PlannerConfig": "kinotamp.config",
    "VLMConfig": "kinotamp.config",
    "MotionConfig": "kinotamp.config",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'kinotamp' has no attribute '{name}'")


__all__ = [
    *_LAZY,
    "ConfigError",
    "GuideError",
    "SceneError",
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
