"""A LIBERO task planned by kinotamp and judged by LIBERO: the task exported (:mod:`.export`),
planned by the usual search (K*, the hybrid tree, RRT-Connect, MuJoCo execution checks) in
kinotamp's copy of its scene, replayed open loop in a fresh kinotamp world, and its joint
trajectory sent to LIBERO's own environment (:mod:`.episode`, :mod:`.judge`).

What the folder holds after the export's files: ``solution.json`` (the plan), ``replay.json``
(kinotamp's own verdict), ``tree.json`` and ``stats.json`` (the search, however far it got),
``actions.json`` (every action sent to LIBERO, one per control step,
with the controller's settings: :func:`rerun` sends them again) and ``libero.json`` (LIBERO's
verdict, kinotamp's, the planning time and the robot time, and how far LIBERO's episode got: each
object's final position, ``final_positions``, and its highest rise above where it rested after
the settling steps, ``max_rise``: a pick that never lifted its object shows as a rise of about 0).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kinotamp.libero.bddl_task import LiberoError
from kinotamp.libero.episode import CONTROL_DT, GRIP_SECONDS, MAX_SPEED, episode_targets
from kinotamp.libero.export import CAMERAS, JUDGE_KP, LIFT_PROBE_N, export_task
from kinotamp.libero.judge import Verdict, judge_episode
from kinotamp.world.robots import robot_spec

if TYPE_CHECKING:
    from kinotamp.perception import SensorNoise, View
    from kinotamp.world.scene import Scene

__all__ = ["LAZY_PATIENCE", "Outcome", "solve_task", "rerun", "camera_views", "perceived_scene"]

# rounds at a node in which the search refines only the actions nearest to the goal
# (PlannerConfig.lazy_patience): LIBERO counts the robot's steps against a budget, and a rim grasp
# of a bowl in a drawer is found in about half the refinements, so the plan that first moves the
# other bowl out of the way (twice the steps) is taken only after three rounds have failed
LAZY_PATIENCE = 3


@dataclass(frozen=True, slots=True)
class Outcome:
    """What :func:`solve_task` found: the plan's status, kinotamp's replay and LIBERO's verdict
    (None where there was no plan to judge)."""

    folder: Path
    status: str
    planning_s: float
    replay_ok: bool | None
    verdict: Verdict | None
    perception: dict[str, dict[str, float]] | None = None  # with perceive: each object's pose error
    # the objects LIBERO's start holds down (export.json's held_down) that the plan picks up
    held_down: tuple[str, ...] = ()


def _write(path: Path, doc: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


def solve_task(
    suite: str,
    task: int,
    init: int,
    out: Path,
    timeout: float = 120.0,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    perceive: SensorNoise | None = None,
) -> Outcome:
    """Export, plan, replay and judge task ``task`` of ``suite`` in initial state ``init`` into
    ``out`` (see the module). With ``perceive`` the plan is made on the scene perceived from
    LIBERO's own cameras (their views perturbed by that sensor noise, drawn from ``seed``), then
    replayed in kinotamp's true copy of the scene and judged by LIBERO."""
    from kinotamp.config import PlannerConfig
    from kinotamp.domains.registry import load_domain_dir, register
    from kinotamp.world.scene import load_scene

    say = progress or (lambda _m: None)
    exported = export_task(suite, task, init, out, progress, CAMERAS if perceive is not None else ())
    spec = load_domain_dir(out / "domain")
    register(spec)
    truth = load_scene(out / "scene.json")
    scene, errors = truth, None
    if perceive is not None:
        say(f"perceiving the scene from LIBERO's {' and '.join(CAMERAS)} views")
        scene, errors = perceived_scene(out, truth, perceive, seed)
    held = _held_down(out, say)
    say(f"planning: {exported.language} (goal {' '.join(exported.goal)})")
    t0 = time.perf_counter()
    config = PlannerConfig(workers=1, timeout=timeout, seed=seed, lazy_patience=LAZY_PATIENCE)
    sol = _plan(out, scene, config)
    planning = time.perf_counter() - t0
    doc = sol.to_dict()
    _write(out / "solution.json", doc)
    # how far the search got, solved or not (``kinotamp report`` draws it)
    (out / "tree.json").write_text(sol.tree.to_json(), encoding="utf-8")
    _write(out / "stats.json", {"status": sol.status.value, **sol.stats.to_dict()})
    base = {
        "suite": suite,
        "task": task,
        "init": init,
        "status": sol.status.value,
        "planning_s": round(planning, 3),
    }
    summary = _perception_summary(errors, perceive) if errors is not None and perceive is not None else None
    if summary is not None:
        base["perception"] = summary
    if not sol.solved:
        _write(out / "libero.json", {**base, "success": False, "planned": False, "steps": 0})
        return Outcome(out, sol.status.value, planning, None, None, errors)
    say(f"plan found in {planning:.1f} s: {', '.join(sol.actions)}; replaying it in kinotamp's world")
    o = _replay_and_judge(out, sol, truth, planning, (suite, task, init), say, summary)
    picked = {a.split()[1] for a in sol.actions if len(a.split()) > 1}
    return dataclasses.replace(o, perception=errors, held_down=tuple(sorted(picked & set(held))))


def _plan(out: Path, scene: Scene, config):
    """The search's solution for the exported problem; a start that disagrees with the BDDL's
    ``:init`` says which of its atoms LIBERO's own predicates find false in that start too."""
    from kinotamp.errors import SceneError
    from kinotamp.search.planner import solve

    try:
        return solve(out / "domain" / "domain.pddl", out / "problem.pddl", scene, config)
    except SceneError as exc:
        meta = json.loads((out / "export.json").read_text(encoding="utf-8"))
        said = str(exc)  # the atoms the scene check names, those LIBERO finds false as well
        false = [a for a, ok in meta.get("init_in_libero", {}).items() if not ok and a in said]
        if not false:
            raise
        raise SceneError(
            f"{exc}; LIBERO's own check of its settled start finds {', '.join(false)} false too"
        ) from None


def _held_down(out: Path, say) -> dict:
    """The objects the export found held down at the start (``export.json``), each said."""
    held = json.loads((out / "export.json").read_text(encoding="utf-8")).get("held_down", {})
    for name, h in held.items():
        say(
            f"LIBERO's start holds {name} down: a straight lift of {LIFT_PROBE_N:g} N beyond its "
            f"weight raises it {h['rise_mm']} mm (it touches {', '.join(h['touching'][:3]) or 'nothing'})"
        )
    return held


def _perception_summary(errors: dict[str, dict[str, float]], noise: SensorNoise) -> dict:
    """What libero.json says of the perception: the noise, the median and largest pose errors."""
    from kinotamp.perception import error_summary

    summary = {k: round(v, 2) for k, v in error_summary(errors).items()}
    return {"noise": noise.to_text(), "cameras": list(CAMERAS), **summary}


def camera_views(out: Path, truth: Scene) -> tuple[View, ...]:
    """The views LIBERO rendered into ``out/camera/`` at export, their masks named by the scene's
    objects (those of LIBERO objects kinotamp does not plan as objects, a basket planned as a
    region, left out)."""
    from kinotamp.perception import Intrinsics, View

    meta = json.loads((out / "export.json").read_text(encoding="utf-8"))
    if not meta.get("views"):
        raise LiberoError(f"{out}: the export has no camera views; export it again with --perceive")
    body_to_object = {b: o for o, b in meta["bodies_of_scene_objects"].items()}
    names = {o.name for o in truth.objects}
    views = []
    for v in meta["views"]:
        base = out / "camera" / v["name"]
        with np.load(f"{base}.masks.npz") as npz:
            masks = {body_to_object[b]: npz[b] for b in npz.files if body_to_object.get(b) in names}
        views.append(
            View(
                v["name"],
                np.load(f"{base}.depth.npy"),
                Intrinsics(**v["intrinsics"]),
                np.array(v["camera_to_world"], dtype=float),
                masks,
                np.load(f"{base}.color.npy"),
                f"{base}.masks.npz",
            )
        )
    return tuple(views)


def perceived_scene(
    out: Path, truth: Scene, noise: SensorNoise, seed: int
) -> tuple[Scene, dict[str, dict[str, float]]]:
    """The scene perceived from LIBERO's views in ``out/camera/`` through ``noise`` (drawn from
    ``seed``) and each object's pose error against kinotamp's copy of LIBERO's state;
    ``out/perception/`` written (the views as perturbed, the perceived scene, the errors,
    ``clouds.png``)."""
    from kinotamp.perception.record import record_perception
    from kinotamp.perception.sensor import sense

    views, missed = sense(camera_views(out, truth), noise, seed, [o.name for o in truth.objects])
    about = {"noise": noise.to_text(), "seed": seed, "missed": missed, "source": "LIBERO's cameras"}
    result, errors = record_perception(out / "perception", views, truth, about)
    return result.scene, errors


def _replay_and_judge(
    out: Path, sol, scene, planning: float, which: tuple[str, int, int], say, perception: dict | None = None
) -> Outcome:
    """The plan replayed in a fresh kinotamp world, then judged by LIBERO; the files written."""
    from kinotamp.search.replay import replay

    suite, task, init = which
    rep = replay(scene, sol.task, json.loads((out / "solution.json").read_text(encoding="utf-8")))
    _write(out / "replay.json", rep.to_dict())
    segments = [s for step in sol.steps for s in step.refinement.segments]
    robot_s = sum((len(s.trajectory.q) - 1) * s.trajectory.dt for s in segments)
    targets = episode_targets(segments, robot_spec(scene.robot).finger_travel)
    meta = json.loads((out / "export.json").read_text(encoding="utf-8"))
    wait = int(meta.get("wait", 0))
    if wait:  # the steps the export waited for the scene to come to rest: the episode's first
        targets = np.concatenate([np.repeat(targets[:1], wait, axis=0), targets])
    say(f"LIBERO judging {len(targets)} control steps" + (f" ({wait} waiting for rest)" if wait else ""))
    verdict = judge_episode(suite, task, init, targets=targets)
    _write(
        out / "actions.json",
        {
            "suite": suite,
            "task": task,
            "init": init,
            "controller": verdict.to_dict()["controller"],
            "episode": {"max_speed": MAX_SPEED, "grip_seconds": GRIP_SECONDS, "control_dt": CONTROL_DT},
            "actions": verdict.actions,
        },
    )
    _write(
        out / "libero.json",
        {
            **verdict.to_dict(),
            "planned": True,
            "status": sol.status.value,
            "planning_s": round(planning, 3),
            "plan_robot_s": round(robot_s, 3),
            "plan": sol.actions,
            "kinotamp_replay_ok": rep.ok,
            "kinotamp_goal_reached": rep.goal_reached,
            "held_down_at_start": meta.get("held_down", {}),
            **({"perception": perception} if perception is not None else {}),
        },
    )
    return Outcome(out, sol.status.value, planning, rep.ok, verdict)


def rerun(folder: Path) -> Verdict:
    """LIBERO's verdict on ``folder/actions.json`` sent again as recorded, in a fresh environment."""
    path = folder / "actions.json"
    if not path.is_file():
        raise LiberoError(f"{path}: no recorded actions; run 'kinotamp libero solve' into {folder} first")
    doc = json.loads(path.read_text(encoding="utf-8"))
    ctrl = doc.get("controller", {})
    return judge_episode(
        doc["suite"],
        int(doc["task"]),
        int(doc["init"]),
        actions=doc["actions"],
        kp=float(ctrl.get("kp", JUDGE_KP)),
        lead=float(ctrl.get("lead_s", 0.0)),
    )
