"""The :class:`Refiner`: one pick, place or symbolic-only action refined and executed from the
world's current state."""

from __future__ import annotations

import numpy as np

from kinotamp.model.refinement import Refinement
from kinotamp.motion.refine.pick import PickRefiner
from kinotamp.motion.refine.place import PlaceRefiner
from kinotamp.motion.refine.primitive import Primitive, PrimitiveKind

__all__ = ["Refiner"]


class Refiner(PickRefiner, PlaceRefiner):
    """Refines picks and places in one world; reuses its checker and IK solver across calls."""

    def refine(self, primitive: Primitive, rng: np.random.Generator) -> Refinement:
        """Refine and execute one primitive from the world's current state."""
        if primitive.kind is PrimitiveKind.PICK:
            return self.pick(primitive.obj, rng, primitive.support, primitive.approaches)
        if primitive.kind is PrimitiveKind.PLACE and primitive.target is not None:  # __post_init__ ensures it
            return self.place(primitive.obj, primitive.target, rng)
        return Refinement("none", primitive.obj)
