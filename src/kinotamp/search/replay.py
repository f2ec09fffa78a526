"""The simulator as the judge: re-execute a whole ``solution.json`` open loop in a fresh world.

:func:`replay` builds a new MuJoCo world from the scene (its initial state, nothing taken from the
planner's tree), then drives only the actuators: for every segment of every action, the arm's
servos from the solution's timed joint samples (cubic Hermite interpolation of the stored positions
and velocities back to the control period) and the fingers from the segment's opening. It runs
the same monitors as the planner's execution (:mod:`kinotamp.motion.execute`: contacts, slip,
disturbed objects, tracking, the grasp and release checks), checks after every action that the
simulated state agrees with the action's symbolic effect, lets the final scene settle for
``SETTLE_S`` seconds and checks the PDDL goal on the settled state with the domain's geometric tests.
Every action's :class:`~kinotamp.model.Margins` (peak slip in the hand, peak friction-cone usage
of the pads, smallest clearance to the objects it does not handle, peak tracking error) and the
plan's (the worst of them) come with the verdict.

:func:`robustness` does the same under random perturbations of the scene and the robot
(:mod:`kinotamp.search.perturb`: friction and mass of every object, start poses, the pads'
friction, servo gains, a control delay) and reports the fraction of trials that still reach the
goal.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kinotamp.errors import KinoTampError
from kinotamp.model.margins import Margins
from kinotamp.model.refinement import Trajectory, resample
from kinotamp.model.violations import ExecutionCause, Violation, ViolationKind
from kinotamp.motion.execute import (
    SETTLE_S,
    SLIP_TOL,
    ExecutionLog,
    Segment,
    Watch,
    check_pick,
    check_place,
    run,
    settle,
)
from kinotamp.symbolic.pddl import Task
from kinotamp.world.abstraction import consistent
from kinotamp.world.mujoco_world import World
from kinotamp.world.scene import Scene

if TYPE_CHECKING:
    from kinotamp.search.expand import DomainBinding
    from kinotamp.search.perturb import Actuation, Perturbation

__all__ = [
    "ReplayError",
    "ActionVerdict",
    "ReplayResult",
    "RobustnessResult",
    "RunFiles",
    "load_run",
    "action_watch",
    "replay",
    "robustness",
    "segments_from_dict",
    "trajectory_from_dict",
    "SETTLE_S",
]


class ReplayError(KinoTampError):
    """A run folder or solution that cannot be replayed (names the file and the field)."""


@dataclass(frozen=True, slots=True)
class ActionVerdict:
    """One action of a replay: its first violation (None when it went as planned), its robot time
    and its margins."""

    index: int
    action: str
    violation: Violation | None
    sim_seconds: float
    margins: Margins = Margins()

    @property
    def ok(self) -> bool:
        """True when the action ran without a violation."""
        return self.violation is None

    def to_dict(self) -> dict:
        """The verdict as JSON data."""
        return {
            "index": self.index,
            "action": self.action,
            "ok": self.ok,
            "sim_seconds": round(self.sim_seconds, 4),
            "violation": None if self.violation is None else self.violation.to_dict(),
            "margins": self.margins.to_dict(),
        }


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """The verdict of one replay: every action's, the settle's, and the goal's."""

    actions: tuple[ActionVerdict, ...]
    settle: Violation | None  # the final settle (None: came to rest untouched); None too if not reached
    goal_missing: tuple[str, ...]  # goal atoms the settled final state lacks
    completed: bool  # every action ran and the scene was settled
    sim_seconds: float

    @property
    def violation(self) -> Violation | None:
        """The first thing that went wrong, if anything."""
        for a in self.actions:
            if a.violation is not None:
                return a.violation
        if self.settle is not None:
            return self.settle
        if self.goal_missing:
            return Violation(
                ViolationKind.EXECUTION_VIOLATION,
                "the settled final scene lacks the goal atoms " + " ".join(self.goal_missing),
                (),
                ExecutionCause.GOAL_NOT_MET,
            )
        return None

    @property
    def ok(self) -> bool:
        """True when every action ran and nothing was violated."""
        return self.completed and self.violation is None

    @property
    def margins(self) -> Margins:
        """The plan's margins: the worst of its actions'."""
        return Margins.worst(a.margins for a in self.actions)

    @property
    def goal_reached(self) -> bool:
        """True when every action ran and the settled final scene satisfies the goal."""
        return self.completed and not self.goal_missing

    def to_dict(self) -> dict:
        """The replay as JSON data (replay.json)."""
        v = self.violation
        return {
            "ok": self.ok,
            "goal_reached": self.goal_reached,
            "completed": self.completed,
            "sim_seconds": round(self.sim_seconds, 3),
            "goal_missing": list(self.goal_missing),
            "violation": None if v is None else v.to_dict(),
            "margins": self.margins.to_dict(),
            "actions": [a.to_dict() for a in self.actions],
        }


# -- reading a solution ---------------------------------------------------------------------------


def _field(d, key: str, where: str, kind=None):
    if not isinstance(d, dict) or key not in d:
        raise ReplayError(f"{where}: missing field '{key}'")
    v = d[key]
    if kind is not None and not isinstance(v, kind):
        raise ReplayError(
            f"{where}.{key}: expected {getattr(kind, '__name__', kind)}, got {type(v).__name__}"
        )
    return v


def _array(v, where: str, cols: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        raise ReplayError(f"{where}: expected a list of numbers") from None
    if (
        a.ndim != (1 if cols is None else 2)
        or (cols is not None and a.shape[1] != cols)
        or not np.isfinite(a).all()
    ):
        shape = "a list of numbers" if cols is None else f"rows of {cols} numbers"
        raise ReplayError(f"{where}: expected {shape}, got shape {a.shape}")
    return a


def trajectory_from_dict(d: dict, dof: int, where: str = "trajectory") -> Trajectory:
    """The timed trajectory of a segment in ``solution.json``, checked, back at its control period
    (:func:`~kinotamp.model.refinement.resample`)."""
    dt = float(_field(d, "dt", where, (int, float)))
    duration = float(_field(d, "duration", where, (int, float)))
    if not (dt > 0 and duration >= 0 and math.isfinite(duration)):
        raise ReplayError(
            f"{where}: dt must be positive and duration non-negative, got dt={dt}, duration={duration}"
        )
    t = _array(_field(d, "t", where), f"{where}.t")
    q = _array(_field(d, "q", where), f"{where}.q", dof)
    qd = _array(_field(d, "qd", where), f"{where}.qd", dof)
    if not (len(t) == len(q) == len(qd) >= 1) or np.any(np.diff(t) <= 0):
        raise ReplayError(f"{where}: t, q and qd must have the same length and t must increase")
    wp = d.get("waypoints")
    waypoints = _array(wp, f"{where}.waypoints", dof) if wp else None
    return resample(dt, duration, t, q, qd, waypoints)


def segments_from_dict(action: dict, dof: int, where: str) -> list[Segment]:
    """The segments of one action of a solution.json, checked (``where`` names it in errors)."""
    segs = _field(action, "segments", where, list) if action.get("segments") is not None else []
    out = []
    for i, s in enumerate(segs):
        w = f"{where}.segments[{i}]"
        label = _field(s, "label", w, str)
        gripper = float(_field(s, "gripper", w, (int, float)))
        carrying = s.get("carrying")
        if carrying is not None and not isinstance(carrying, str):
            raise ReplayError(f"{w}.carrying: expected an object name or null")
        out.append(
            Segment(
                label,
                trajectory_from_dict(_field(s, "trajectory", w, dict), dof, f"{w}.trajectory"),
                gripper,
                carrying,
            )
        )
    return out


@dataclass(frozen=True, slots=True)
class RunFiles:
    """What a replay needs from a run folder."""

    scene: Scene
    task: Task
    solution: dict
    folder: Path


def load_run(run: str | Path, plan: str = "solution.json") -> RunFiles:
    """Read ``run/{scene.json, domain.pddl, problem.pddl, solution.json}`` and check that they
    belong together; every problem is a :class:`ReplayError` naming the file and the field.
    ``plan``: the plan file to read instead of ``solution.json`` (``partial.json``, the deepest
    branch of a search without a plan)."""
    from kinotamp.symbolic.pddl import load_task  # noqa: F811
    from kinotamp.world.scene import load_scene

    run = Path(run)
    if not run.is_dir():
        raise ReplayError(f"{run}: no such run folder")
    for f in (plan, "scene.json", "domain.pddl", "problem.pddl"):
        if not (run / f).is_file():
            if f == "partial.json":
                raise ReplayError(
                    f"{run / f}: missing; only a search that ended without a plan, past the initial "
                    "state, writes one"
                )
            raise ReplayError(f"{run / f}: missing; is {run} the output folder of 'kinotamp solve'?")
    path = run / plan
    try:
        sol = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ReplayError(f"{path}: cannot read: {e}") from None
    except json.JSONDecodeError as e:
        raise ReplayError(f"{path}: not valid JSON (line {e.lineno}): {e.msg}") from None
    if not isinstance(sol, dict):
        raise ReplayError(f"{path}: expected a JSON object")
    scene = load_scene(run / "scene.json")
    task = load_task(run / "domain.pddl", run / "problem.pddl")
    check_solution(sol, scene, task, str(path))
    return RunFiles(scene, task, sol, run)


def check_solution(sol: dict, scene: Scene, task: Task, where: str = "solution.json") -> None:
    """The fields a replay reads, and that the solution belongs to this scene and problem."""
    fmt = _field(sol, "format", where, str)
    if not fmt.startswith("kinotamp-solution/"):
        raise ReplayError(f"{where}: field 'format' is '{fmt}', expected kinotamp-solution/1")
    robot = _field(sol, "robot", where, str)
    if robot != scene.robot:
        raise ReplayError(
            f"{where}: field 'robot' is '{robot}' but the scene's robot is '{scene.robot}': "
            "the solution belongs to another scene"
        )
    problem = sol.get("problem")
    if problem is not None and problem != task.name:
        raise ReplayError(f"{where}: field 'problem' is '{problem}' but problem.pddl is '{task.name}'")
    names = {o.name for o in scene.objects} | {d.name for d in scene.drawers}
    actions = _field(sol, "actions", where, list)
    for i, a in enumerate(actions):
        w = f"{where}: actions[{i}]"
        name = _field(a, "action", w, str)
        if not task.has_action(name):
            raise ReplayError(f"{w}.action: '{name}' is not a ground action of problem {task.name}")
        for s in a.get("segments") or []:
            c = s.get("carrying") if isinstance(s, dict) else None
            if c is not None and c not in names:
                raise ReplayError(
                    f"{w}.segments: carries '{c}', which is not an object of the scene "
                    f"({', '.join(sorted(names))}): the solution belongs to another scene"
                )


# -- replaying ------------------------------------------------------------------------------------


def action_watch(
    binding: DomainBinding, action: str, world: World, slip_tol: float = SLIP_TOL
) -> tuple[Watch, Callable[[ExecutionLog], Violation | None]]:
    """The monitors' watch for one action (its primitive as ``binding`` makes it in ``world``)
    and its end-of-primitive check."""
    from kinotamp.motion.refine import PrimitiveKind

    prim = binding.primitive(action, world)
    if prim.kind is PrimitiveKind.PICK:
        support = world.support_geom(prim.support, prim.obj) if prim.support else None
        return (
            Watch(
                prim.obj,
                pick_support=support,
                lift_off=tuple(world.resting_under(prim.obj)),
                slip_tol=slip_tol,
            ),
            lambda log: check_pick(world, log, prim.obj),
        )
    if prim.kind is PrimitiveKind.PLACE:
        t = prim.target
        assert t is not None  # a place primitive always has its target
        return (
            Watch(prim.obj, place_support=t.support_geom, slip_tol=slip_tol),
            lambda log: check_place(world, log, prim.obj, t.name),
        )
    if prim.kind is PrimitiveKind.PUSH:
        from kinotamp.motion.refine.push import check_push

        t = prim.target
        assert t is not None  # a push primitive always has its target
        return (
            Watch(
                prim.obj,
                pick_support=prim.support,
                place_support=t.support_geom,
                slip_tol=slip_tol,
                push=True,
            ),
            lambda log: check_push(world, log, prim.obj),
        )
    if prim.kind in (PrimitiveKind.OPEN, PrimitiveKind.CLOSE):
        from kinotamp.motion.refine.articulate import check_articulate

        opening = prim.kind is PrimitiveKind.OPEN
        return (
            Watch(fixture=prim.obj, slip_tol=slip_tol),
            lambda log: check_articulate(world, log, prim.obj, opening),
        )
    return Watch(), lambda log: log.violation


def replay(
    scene: Scene,
    task: Task,
    solution: dict,
    on_step: Callable[[World, float], None] | None = None,
    stop_at_violation: bool = True,
    slip_tol: float = SLIP_TOL,
    actuation: Actuation | None = None,
    clearance: bool = True,
) -> ReplayResult:
    """Re-execute ``solution`` open loop in a fresh world built from ``scene``.

    ``on_step(world, t)`` is called after every control period with the robot time since the start
    (for videos and recordings). With ``stop_at_violation`` the replay ends at the first violation
    (the rest of the plan would start from a state it was not planned for). ``slip_tol`` is the
    slip the judge allows (the planner's bound by default; a study of old plans may judge them by
    the bound they were made under). ``actuation`` perturbs the robot (pad friction, servo gains,
    a control delay). Without ``clearance`` the margins leave the clearance out (quicker: the
    perturbed replays of :func:`robustness`)."""
    from kinotamp.domains.registry import domain_for_pddl, get_binding
    from kinotamp.search.solution import goal_missing

    check_solution(solution, scene, task)
    binding = get_binding(domain_for_pddl(task.domain_name, scene.domain), task)
    world, delay = _world(scene, actuation)
    dof = len(world.robot.arm_joints)
    state = task.init
    verdicts: list[ActionVerdict] = []
    t_robot = 0.0
    clock = _Clock(on_step, world)
    if on_step is not None:
        on_step(world, 0.0)
    completed = True
    for i, a in enumerate(solution["actions"]):
        name = a["action"]
        segs = segments_from_dict(a, dof, f"actions[{i}]")
        watch, check = action_watch(binding, name, world, slip_tol)
        tick = clock.tick if on_step else None
        log = run(
            world, segs, watch, on_period=tick, stop=stop_at_violation, clearance=clearance, delay=delay
        )
        nxt = task.action(name).apply(state)
        v = check(log) or _inconsistent(world, nxt, binding, name, segs)
        verdicts.append(ActionVerdict(i, name, v, log.sim_seconds, log.margins()))
        t_robot += log.sim_seconds
        state = nxt
        if v is not None and stop_at_violation:
            completed = False
            break
    settled = None
    missing: tuple[str, ...] = ()
    if completed:
        settled, log = settle(
            world, SETTLE_S, on_period=clock.tick if on_step else None, stop=stop_at_violation
        )
        t_robot += log.sim_seconds
        missing = tuple(goal_missing(task, binding, world, world.snapshot(), state))
    return ReplayResult(tuple(verdicts), settled, missing, completed, t_robot)


def _world(scene: Scene, actuation: Actuation | None) -> tuple[World, int]:
    """A fresh world of ``scene``, its robot perturbed by ``actuation``; the control delay."""
    world = World(scene)
    if actuation is None:
        return world, 0
    actuation.apply(world)
    return world, actuation.delay


def _inconsistent(world: World, state, binding, name: str, segs: list[Segment]) -> Violation | None:
    """The simulated state's disagreement with the symbolic ``state`` after action ``name``, if any."""
    off = consistent(world, state, binding)
    if not off:
        return None
    return Violation(
        ViolationKind.EXECUTION_VIOLATION,
        f"after '{name}' the simulated state disagrees with its symbolic effect: {', '.join(off)}",
        (),
        ExecutionCause.INCONSISTENT,
        {"segment": segs[-1].label if segs else ""},
    )


class _Clock:
    """Robot time across the actions of a replay, for ``on_step``."""

    def __init__(self, on_step, world: World) -> None:
        self.on_step, self.world, self.t0 = on_step, world, float(world.data.time)

    def tick(self) -> None:
        self.on_step(self.world, float(self.world.data.time) - self.t0)


# -- robustness -----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RobustnessResult:
    """Perturbed replays of one plan: how many reached the goal, how many ran clean, why the others failed."""

    perturbation: Perturbation
    trials: int
    seed: int
    goal_reached: int  # trials whose settled final scene satisfies the goal
    clean: int  # trials with no violation at all
    failures: dict[str, int] = field(default_factory=dict)  # the first violation's cause, by trial

    @property
    def fraction(self) -> float:
        """The fraction of trials that reached the goal."""
        return self.goal_reached / self.trials if self.trials else 0.0

    def to_dict(self) -> dict:
        """The result as JSON data."""
        return {
            "perturbation": str(self.perturbation),
            "trials": self.trials,
            "seed": self.seed,
            "goal_reached": self.goal_reached,
            "fraction": round(self.fraction, 4),
            "clean": self.clean,
            "failures": dict(self.failures),
        }


def robustness(
    scene: Scene,
    task: Task,
    solution: dict,
    perturbation: Perturbation,
    trials: int,
    seed: int = 0,
    progress: Callable[[int, ReplayResult], None] | None = None,
) -> RobustnessResult:
    """Replay ``solution`` ``trials`` times, each in a scene perturbed with its own seed (the
    replay goes on past violations, so the goal decides); the fraction that reach the goal."""
    reached = clean = 0
    failures: Counter = Counter()
    joints = len(solution.get("arm_joints") or ()) or 7
    for k in range(trials):
        rng = np.random.default_rng([seed, k])
        perturbed = perturbation.apply(scene, rng)
        act = perturbation.actuation(joints, rng) if perturbation.acts else None
        res = replay(perturbed, task, solution, stop_at_violation=False, actuation=act, clearance=False)
        reached += res.goal_reached
        clean += res.ok
        v = res.violation
        if v is not None:
            failures[v.cause.value if v.cause else v.kind.value] += 1
        if progress is not None:
            progress(k + 1, res)
    return RobustnessResult(perturbation, trials, seed, reached, clean, dict(failures))
