"""The :class:`Refiner`: one pick, place, push, open, close or symbolic-only action refined and
executed from the world's current state."""

from __future__ import annotations

import numpy as np

from kinotamp.model.refinement import Refinement
from kinotamp.motion.refine.articulate import ArticulateRefiner
from kinotamp.motion.refine.pick import PickRefiner
from kinotamp.motion.refine.place import PlaceRefiner
from kinotamp.motion.refine.primitive import Primitive, PrimitiveKind
from kinotamp.motion.refine.push import PushRefiner

__all__ = ["Refiner"]


class Refiner(PickRefiner, PlaceRefiner, PushRefiner, ArticulateRefiner):
    """Refines picks, places, pushes, opens and closes in one world; reuses its checker and IK
    solver across calls."""

    def refine(self, primitive: Primitive, rng: np.random.Generator) -> Refinement:
        """Refine and execute one primitive from the world's current state."""
        if primitive.kind is PrimitiveKind.PICK:
            return self.pick(primitive.obj, rng, primitive.support, primitive.approaches)
        if primitive.kind is PrimitiveKind.PLACE and primitive.target is not None:  # __post_init__ ensures it
            return self.place(primitive.obj, primitive.target, rng)
        if primitive.kind is PrimitiveKind.PUSH and primitive.target is not None:
            return self.push(primitive.obj, primitive.target, rng, primitive.support or "table")
        if primitive.kind in (PrimitiveKind.OPEN, PrimitiveKind.CLOSE) and primitive.joint_target is not None:
            opening = primitive.kind is PrimitiveKind.OPEN
            return self.articulate(primitive.obj, primitive.joint_target, rng, opening)
        return Refinement("none", primitive.obj)
