"""One refinement of a pick or a place: goal sampling, IK, collision checks, RRT-Connect, timing,
execution in the simulator and the execution checks (the paper's Sec. IV-B.1 and IV-B.2).

A :class:`Refiner` owns, for one world, the collision checker and the IK solver; it is built once
per process. :meth:`Refiner.pick` and :meth:`Refiner.place` start from the world's current state
and leave the world in the state the primitive ends in; each returns a :class:`Refinement`, whose
``violation`` says why it failed (or None), with the time spent in each stage.

The modules: what is refined (:mod:`~kinotamp.motion.refine.primitive`: :class:`Primitive`,
:class:`PrimitiveKind`), what a pick and a place share (:mod:`~kinotamp.motion.refine.base`: goal
samples through IK and collision checks, RRT-Connect, timing), the pick
(:mod:`~kinotamp.motion.refine.pick`: grasps and the lift), the place
(:mod:`~kinotamp.motion.refine.place`: spots, slots and the back-off) and the :class:`Refiner` that
is both (:mod:`~kinotamp.motion.refine.refiner`).
"""

from kinotamp.config import MotionConfig
from kinotamp.model.refinement import STAGES, Refinement
from kinotamp.motion.refine.base import PICK_CLEARANCE as PICK_CLEARANCE
from kinotamp.motion.refine.base import GoalFailures as GoalFailures
from kinotamp.motion.refine.primitive import Primitive, PrimitiveKind
from kinotamp.motion.refine.refiner import Refiner

# __all__ is the one the single module this package was had; its other public names are
# re-exported too (the ``as`` above).
__all__ = ["MotionConfig", "Primitive", "PrimitiveKind", "Refinement", "Refiner", "STAGES"]
