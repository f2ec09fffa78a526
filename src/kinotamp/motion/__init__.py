"""The motion layer: goal sampling, IK, collision checking, RRT-Connect, timing and execution.

Data flows grasps/placements -> ik -> collision -> rrt -> timing -> execute; :class:`Refiner`
strings them together for one pick or place (see :mod:`kinotamp.motion.refine`).
"""

from kinotamp.model.violations import Violation, ViolationKind
from kinotamp.motion.collision import Carry, CollisionChecker, Contact
from kinotamp.motion.execute import Segment
from kinotamp.motion.grasps import Grasp, sample_grasp
from kinotamp.motion.ik import IKResult, IKSolver
from kinotamp.motion.placements import Placement, PlaceTarget, sample_placement
from kinotamp.motion.refine import STAGES, MotionConfig, Primitive, PrimitiveKind, Refinement, Refiner
from kinotamp.motion.rrt import RRTQuery, RRTResult, plan_path
from kinotamp.motion.timing import Trajectory, time_parameterise

__all__ = [
    "Carry",
    "CollisionChecker",
    "Contact",
    "Segment",
    "Violation",
    "ViolationKind",
    "Grasp",
    "sample_grasp",
    "IKResult",
    "IKSolver",
    "Placement",
    "PlaceTarget",
    "sample_placement",
    "STAGES",
    "MotionConfig",
    "Primitive",
    "PrimitiveKind",
    "Refinement",
    "Refiner",
    "RRTQuery",
    "RRTResult",
    "plan_path",
    "Trajectory",
    "time_parameterise",
]
