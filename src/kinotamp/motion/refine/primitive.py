"""What a domain's binding makes of one ground action for the motion layer: a :class:`Primitive`
of a :class:`PrimitiveKind` (a pick, a place, or none)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from kinotamp.motion.placements import PlaceTarget

__all__ = ["PrimitiveKind", "Primitive"]


class PrimitiveKind(str, Enum):
    """The kinds of motion primitive an action refines to."""

    PICK = "pick"
    PLACE = "place"
    NONE = "none"  # a symbolic-only action (clean, cook): the world does not change


@dataclass(frozen=True, slots=True)
class Primitive:
    """What a domain's binding makes of one ground action."""

    kind: PrimitiveKind
    obj: str = ""
    support: str | None = None  # pick: the geom the object stands on
    target: PlaceTarget | None = None  # place: where it goes
    approaches: tuple[str, ...] = ("top",)

    def __post_init__(self) -> None:
        if self.kind is PrimitiveKind.PLACE and self.target is None:
            raise ValueError("a place primitive needs a target")
