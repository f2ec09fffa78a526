"""LIBERO as the judge of a joint-space episode: the arm's targets at 20 Hz (or the actions of a
recorded episode) sent to LIBERO's own environment from the task's initial state, the verdict
from its own ``check_success()`` at the end and 1 s later (:mod:`kinotamp.libero.worker`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinotamp.libero.bddl_task import LiberoError
from kinotamp.libero.environment import call_worker, ensure_environment
from kinotamp.libero.export import HOLD_STEPS, JUDGE_KP, JUDGE_LEAD, SETTLE_STEPS

__all__ = ["BUDGETS", "Verdict", "judge_episode"]

# Control steps an episode may take after the settling steps, as the published VLA evaluations of
# each suite allow (shared/design/DEPENDENCIES.md).
BUDGETS = {
    "libero_spatial": 220,
    "libero_object": 280,
    "libero_goal": 300,
    "libero_10": 520,
    "libero_90": 400,
}


@dataclass(frozen=True, slots=True)
class Verdict:
    """LIBERO's verdict on one episode and every action that was sent (settling and hold included)."""

    suite: str
    task: int
    init: int
    success_end: bool
    success_hold: bool
    steps: int
    budget: int | None
    actions: list[list[float]]
    final_q: list[float]
    versions: dict
    final_bodies: dict = field(default_factory=dict)  # each object's body position at the end, m
    max_rise: dict = field(default_factory=dict)  # each one's highest rise after settling, m
    kp: float = JUDGE_KP  # the controller's gain the episode ran with
    lead: float = JUDGE_LEAD  # s: the velocity lead its targets were tracked with (0 for a re-run)
    horizon: int | None = None  # the environment's horizon, where it ended the episode (a failure)
    first_success: int | None = None  # the first step (after settling) at which LIBERO's check held
    final_fingers: list[float] = field(default_factory=list)  # the finger joints' positions at the end, m

    @property
    def steps_to_success(self) -> int:
        """The steps the episode took to succeed: to the first step at which LIBERO's check held,
        for a success (the published evaluations end an episode there, so that is what their
        budgets count); all of them otherwise."""
        if self.success and self.first_success is not None:
            return self.first_success
        return self.steps

    @property
    def success(self) -> bool:
        """Success at the end of the episode and still 1 s later."""
        return self.success_end and self.success_hold

    def to_dict(self) -> dict:
        """``libero.json``: the verdict, the controller and its settings, the versions."""
        return {
            "success": self.success,
            "success_end": self.success_end,
            "success_after_hold": self.success_hold,
            "steps": self.steps,
            "steps_to_success": self.steps_to_success,
            "budget": self.budget,
            "within_budget": None if self.budget is None else self.steps_to_success <= self.budget,
            "ended_at_horizon": self.horizon,
            "controller": {
                "name": "JOINT_POSITION",
                "control_hz": 20,
                "kp": self.kp,
                "kd": "2*sqrt(kp)",
                "lead_s": self.lead,
                "settle_steps": SETTLE_STEPS,
                "hold_steps": HOLD_STEPS,
            },
            "suite": self.suite,
            "task": self.task,
            "init": self.init,
            "final_positions": self.final_bodies,
            "final_fingers": self.final_fingers,
            "max_rise": self.max_rise,
            "versions": self.versions,
        }


def _budget(suite: str) -> int | None:
    return next((b for s, b in BUDGETS.items() if suite == s or suite.startswith(s + "_")), None)


def judge_episode(
    suite: str,
    task: int,
    init: int,
    targets: np.ndarray | None = None,
    actions: list[list[float]] | None = None,
    kp: float = JUDGE_KP,
    lead: float = JUDGE_LEAD,
) -> Verdict:
    """LIBERO's verdict on an episode: ``targets`` (N, 8): per control step the 7 arm joints'
    target and the gripper command (-1 open, 1 closed), tracked by the delta from the measured
    joints plus :data:`JUDGE_LEAD` times their velocity; or ``actions``: a recorded episode's
    actions (settling and hold included), re-sent as they are, under the gain ``kp`` they were
    recorded with (and ``lead``, the lead they were made with, reported)."""
    if (targets is None) == (actions is None):
        raise LiberoError("judge an episode by its targets or by its recorded actions, one of the two")
    req: dict = {
        "cmd": "judge",
        "suite": suite,
        "task": task,
        "init": init,
        "kp": kp,
        "lead": lead,
        "settle": SETTLE_STEPS,
        "hold": HOLD_STEPS,
    }
    if targets is not None:
        t = np.asarray(targets, float)
        if t.ndim != 2 or t.shape[1] != 8:
            raise LiberoError(f"targets must be (N, 8): 7 joints and the gripper; got shape {t.shape}")
        req["targets"] = t.tolist()
    else:
        req["actions"] = actions
    a = call_worker(req, ensure_environment(create=False))
    return Verdict(
        suite,
        task,
        init,
        bool(a["success_end"]),
        bool(a["success_hold"]),
        int(a["steps"]),
        _budget(suite),
        a["actions"],
        a["final_q"],
        a["versions"],
        a.get("final_bodies", {}),
        a.get("max_rise", {}),
        kp,
        lead,
        a.get("horizon_reached"),
        a.get("first_success_step"),
        a.get("final_fingers", []),
    )
