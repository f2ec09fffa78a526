"""Why a refinement failed: the paper's four violation categories plus "no valid goal sample".

Each :class:`Violation` carries a one-line, human-readable ``detail`` (which object, fixture or
contact, how far something moved) and the machine-readable ``objects`` it names, so that a guide
(or a person reading the tree) can act on it, e.g. move the object that blocks a placement first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = ["ViolationKind", "Violation"]


class ViolationKind(str, Enum):
    NO_GOAL_SAMPLE = "no_goal_sample"  # every sampled grasp / placement pose was blocked
    GOAL_IN_COLLISION = "goal_in_collision"  # the IK solution collides
    NO_IK = "no_ik"  # no joint configuration reaches the pose within tolerance
    NO_MOTION_PLAN = "no_motion_plan"  # RRT-Connect found no collision-free path in time
    EXECUTION_VIOLATION = "execution_violation"  # grasp slipped, object moved after release, ...

    @property
    def label(self) -> str:
        return {
            "no_goal_sample": "no valid goal sample",
            "goal_in_collision": "goal configuration in collision",
            "no_ik": "no IK solution",
            "no_motion_plan": "no collision-free trajectory",
            "execution_violation": "constraint violated during execution",
        }[self.value]


@dataclass(frozen=True, slots=True)
class Violation:
    """One failed refinement: its category, a sentence that says what happened, and the objects
    (free objects, fixtures or robot parts) that it concerns."""

    kind: ViolationKind
    detail: str
    objects: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not isinstance(self.kind, ViolationKind):
            object.__setattr__(self, "kind", ViolationKind(self.kind))
        object.__setattr__(self, "objects", tuple(self.objects))

    def __str__(self) -> str:
        return f"{self.kind.label}: {self.detail}"

    def to_dict(self) -> dict:
        return {"kind": self.kind.value, "detail": self.detail, "objects": list(self.objects)}

    @classmethod
    def from_dict(cls, d: dict) -> Violation:
        return cls(ViolationKind(d["kind"]), d["detail"], tuple(d.get("objects", ())))
