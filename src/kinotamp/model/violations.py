"""Why a refinement failed: the paper's four violation categories, "no valid goal sample", and a
worker process that crashed while it refined.

Each :class:`Violation` carries a one-line, human-readable ``detail`` (which object, fixture or
contact, how far something moved) and the machine-readable ``objects`` it names, so that a guide
(or a person reading the tree) can act on it, e.g. move the object that blocks a placement first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = ["ViolationKind", "ExecutionCause", "Violation"]


class ViolationKind(str, Enum):
    """Why a refinement failed: the paper's categories, a sample that could not be drawn, a crash."""

    NO_GOAL_SAMPLE = "no_goal_sample"  # every sampled grasp / placement pose was blocked
    GOAL_IN_COLLISION = "goal_in_collision"  # the IK solution collides
    NO_IK = "no_ik"  # no joint configuration reaches the pose within tolerance
    NO_MOTION_PLAN = "no_motion_plan"  # RRT-Connect found no collision-free path in time
    EXECUTION_VIOLATION = "execution_violation"  # grasp slipped, object moved after release, ...
    WORKER_CRASHED = "worker_crashed"  # the process refining it died (a signal, a segfault)

    @property
    def label(self) -> str:
        """The category in words, as the paper names it."""
        return {
            "no_goal_sample": "no valid goal sample",
            "goal_in_collision": "goal configuration in collision",
            "no_ik": "no IK solution",
            "no_motion_plan": "no collision-free trajectory",
            "execution_violation": "constraint violated during execution",
            "worker_crashed": "the refinement's worker process crashed",
        }[self.value]


class ExecutionCause(str, Enum):
    """What went wrong in the simulator, for an ``EXECUTION_VIOLATION`` (the monitors of
    :mod:`kinotamp.motion.execute`)."""

    UNPLANNED_CONTACT = "unplanned_contact"  # the robot or the carried object touched something
    OBJECT_DISTURBED = "object_disturbed"  # an object the action does not handle moved
    SLIP = "slip"  # the carried object moved in the hand, or fell out of it
    GRASP_FAILED = "grasp_failed"  # the fingers closed but do not hold the object
    RELEASE_FAILED = "release_failed"  # stayed in the hand, moved after release, or tipped over
    FIXTURE_SHORT = "fixture_short"  # a drawer (door, knob) ended short of its open or closed threshold
    TRACKING = "tracking"  # the arm left its trajectory or exceeded a joint speed limit
    INCONSISTENT = "inconsistent"  # the simulated state disagrees with the symbolic effect
    UNSETTLED = "unsettled"  # the final scene did not come to rest
    GOAL_NOT_MET = "goal_not_met"  # the settled final scene does not satisfy the goal


@dataclass(frozen=True, slots=True)
class Violation:
    """One failed refinement: its category, a sentence that says what happened, and the objects
    (free objects, fixtures or robot parts) that it concerns."""

    kind: ViolationKind
    detail: str
    objects: tuple[str, ...] = field(default=())
    cause: ExecutionCause | None = None  # for execution violations: which monitor fired
    # where it happened, for execution violations: "segment", "time" (s of simulated time since the
    # primitive started), "geoms" (the two in contact), "depth" (m), "value" and "limit"
    where: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, ViolationKind):
            object.__setattr__(self, "kind", ViolationKind(self.kind))
        if self.cause is not None and not isinstance(self.cause, ExecutionCause):
            object.__setattr__(self, "cause", ExecutionCause(self.cause))
        object.__setattr__(self, "objects", tuple(self.objects))

    def __str__(self) -> str:
        return f"{self.kind.label}: {self.detail}"

    def to_dict(self) -> dict:
        """Plain data (the cause and where only when there are any)."""
        out: dict[str, object] = {
            "kind": self.kind.value,
            "detail": self.detail,
            "objects": list(self.objects),
        }
        if self.cause is not None:
            out["cause"] = self.cause.value
        if self.where:
            out["where"] = dict(self.where)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> Violation:
        """The violation :meth:`to_dict` wrote."""
        cause = d.get("cause")
        return cls(
            ViolationKind(d["kind"]),
            d["detail"],
            tuple(d.get("objects", ())),
            None if cause is None else ExecutionCause(cause),
            dict(d.get("where", {})),
        )
