"""What a domain's binding makes of one ground action for the motion layer: a :class:`Primitive`
of a :class:`PrimitiveKind` (a pick, a place, a push, a drawer opened or closed, or none)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from kinotamp.motion.placements import PlaceTarget

__all__ = ["PrimitiveKind", "Primitive"]


class PrimitiveKind(str, Enum):
    """The kinds of motion primitive an action refines to."""

    PICK = "pick"
    PLACE = "place"
    PUSH = "push"  # an object pushed along the surface to its target (no grasp)
    OPEN = "open"  # a drawer pulled out by its handle
    CLOSE = "close"  # a drawer pushed in by its handle
    NONE = "none"  # a symbolic-only action (clean, cook): the world does not change


@dataclass(frozen=True, slots=True)
class Primitive:
    """What a domain's binding makes of one ground action."""

    kind: PrimitiveKind
    obj: str = ""
    support: str | None = None  # pick: the geom the object stands on
    target: PlaceTarget | None = None  # place, push: where it goes
    approaches: tuple[str, ...] = ("top",)
    joint_target: float | None = None  # open, close: where the drawer (``obj``) is to go, m out

    def __post_init__(self) -> None:
        if self.kind in (PrimitiveKind.PLACE, PrimitiveKind.PUSH) and self.target is None:
            raise ValueError(f"a {self.kind.value} primitive needs a target")
        if self.kind in (PrimitiveKind.OPEN, PrimitiveKind.CLOSE) and self.joint_target is None:
            raise ValueError(f"an {self.kind.value} primitive needs a joint target")
