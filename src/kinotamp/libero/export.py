"""A LIBERO task in one initial state exported into a folder: LIBERO's own files (the BDDL, the
compiled MJCF, the initial state) and kinotamp's problem of it (domain, problem, scene).

The folder is written whole or not at all: everything goes into a staging folder beside it,
moved into place at the end; bad input (unknown suite, task or initial state out of range, a goal
predicate kinotamp does not plan for) is refused before anything is written.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import tempfile
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from kinotamp.errors import SceneError
from kinotamp.libero.bddl_task import BddlTask, LiberoError, check_goal, parse_bddl
from kinotamp.libero.environment import call_worker, ensure_environment
from kinotamp.libero.problem import fixture_perches, goal_containers, goal_places, write_problem
from kinotamp.libero.scene import ROBOT, scene_from_export

__all__ = [
    "JUDGE_KP",
    "JUDGE_LEAD",
    "SETTLE_STEPS",
    "HOLD_STEPS",
    "LIFT_PROBE_N",
    "EXPORT_FILES",
    "CAMERAS",
    "VIEW_SIZE",
    "Exported",
    "export_task",
    "list_tasks",
]

# The judge's controller: robosuite's JOINT_POSITION at 20 Hz with kp 3000 on every arm joint and
# kd = 2 sqrt(kp) (critical damping), each step's action the delta from the measured joints to the
# step's target plus JUDGE_LEAD times the target's velocity. The controller's goal is the measured
# joints plus at most 0.05 rad, so how fast it can follow depends on kp: on a libero_90 ramp
# (benchmarks/results/libero-tracking/) kp 400 follows 0.4 rad/s and falls 0.35 rad behind at 0.7,
# kp 3000 with the lead follows 0.7 rad/s within 0.03 rad. An episode starts after SETTLE_STEPS zero
# actions with the hand open (as the published evaluations do) and is judged again HOLD_STEPS (1 s)
# after its end.
JUDGE_KP = 3000.0
JUDGE_LEAD = 0.02  # s
SETTLE_STEPS = 10
# ... and then, while an object still moves (faster than 2 cm/s: one LIBERO's initial state put into
# the table, popping out), up to WAIT_MAX more: those are the episode's first steps, counted in it
WAIT_MAX = 100
HOLD_STEPS = 20
# Each object is probed at the start with a lift of LIFT_PROBE_N beyond its weight: one it does
# not raise is held down (``export.json``'s ``held_down``). 5 N is more than LIBERO's closed hand
# holds by friction on a thin part: its fingers' servos (kp 1000, target 0) press a 2.6 mm bowl
# wall with about 2 N a pad, friction 2 (benchmarks/results/libero-spatial/).
LIFT_PROBE_N = 5.0
EXPORT_FILES = (
    "export.json",
    "task.bddl",
    "scene.xml",
    "scene.json",
    "robot.toml",
    "problem.pddl",
    "domain",
    "meshes",
    "camera",
)
# LIBERO's own cameras, as its policies see the scene: the front view over the table and the
# hand's; rendered (with --perceive) at this size
CAMERAS = ("agentview", "robot0_eye_in_hand")
VIEW_SIZE = (512, 512)


@dataclass(frozen=True, slots=True)
class Exported:
    """What :func:`export_task` wrote: the folder and the task's kinotamp problem."""

    folder: Path
    name: str
    language: str
    goal: tuple[str, ...]
    objects: tuple[str, ...]
    containers: tuple[str, ...]


def list_tasks(suite: str | None, progress: Callable[[str], None] | None = None) -> dict:
    """The suites (``suite`` None) or the tasks of ``suite`` with their instructions."""
    py = ensure_environment(progress)
    return call_worker({"cmd": "list", "suite": suite}, py)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise LiberoError(f"--out {out}: is a file; give a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "export.json").is_file():
        raise LiberoError(
            f"--out {out}: holds files that are not a kinotamp LIBERO export; give an empty folder"
        )


def export_task(
    suite: str,
    task: int,
    init: int,
    out: Path,
    progress: Callable[[str], None] | None = None,
    cameras: Sequence[str] = (),
) -> Exported:
    """Export task ``task`` of ``suite`` in initial state ``init`` into ``out`` (see the module);
    with ``cameras`` (LIBERO's camera names) also their views of the start, rendered by LIBERO's
    MuJoCo into ``out/camera/`` (depth, colour, a mask per object; their intrinsics and poses in
    ``export.json``'s ``views``)."""
    _check_out(out)
    py = ensure_environment(progress)
    say = progress or (lambda _m: None)
    say(f"exporting {suite} task {task} initial state {init} from LIBERO")
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
    try:
        request = {
            "cmd": "export",
            "suite": suite,
            "task": task,
            "init": init,
            "kp": JUDGE_KP,
            "settle": SETTLE_STEPS,
            "wait_max": WAIT_MAX,
            "probe_force": LIFT_PROBE_N,
        }
        if cameras:
            (stage / "camera").mkdir()
            request["views"] = {
                "cameras": list(cameras),
                "width": VIEW_SIZE[0],
                "height": VIEW_SIZE[1],
                "dir": str(stage / "camera"),
            }
        answer = call_worker(request, py)
        bddl: BddlTask = parse_bddl(answer["bddl"], answer["bddl_file"])
        check_goal(bddl)
        containers = goal_containers(bddl)
        items = _write_export(stage, out, answer, bddl, containers)
        if out.exists():
            shutil.rmtree(out)
        os.replace(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return Exported(
        out,
        answer["name"],
        answer["language"],
        tuple(str(a) for a in bddl.goal),
        tuple(items),
        tuple(sorted(containers.values())),
    )


def _write_robot(path: Path, answer: dict) -> Path:
    """kinotamp's Panda robot file with its home pose LIBERO's initial arm pose, so that the plan
    starts where LIBERO's arm is."""
    q0 = [answer["qpos"][answer["joints"][j]["qpos"]] for j in answer["robot_joints"]]
    shipped = (resources.files("kinotamp.world") / "robot_files" / f"{ROBOT}.toml").read_text(
        encoding="utf-8"
    )
    home = "home = [" + ", ".join(f"{q:.6f}" for q in q0) + "]  # LIBERO's arm after settling"
    text, n = re.subn(r"^home = \[[^\]]*\].*$", home, shipped, count=1, flags=re.M)
    if n != 1:
        raise LiberoError(f"the shipped robot file {ROBOT}.toml has no 'home = [...]' line")
    path.write_text(
        f"# kinotamp's {ROBOT} at LIBERO's initial arm pose (kinotamp libero export)\n{text}",
        encoding="utf-8",
    )
    return path


def _write_export(
    stage: Path, out: Path, answer: dict, bddl: BddlTask, containers: dict[str, str]
) -> list[str]:
    """The export's files written into ``stage`` (paths inside them name ``out``, where the folder
    will be); the scene objects' names."""
    try:
        places = frozenset(goal_places(bddl, set(answer["objects"])) - set(containers.values()))
        into = Counter(a.args[1] for a in bddl.goal if a.pred == "in" and len(a.args) == 2)
        single = frozenset(c for r, c in containers.items() if into[r] == 1)
        onto = {
            p: frozenset(
                a.args[0] for a in bddl.goal if a.pred == "on" and len(a.args) == 2 and a.args[1] == p
            )
            for p in places
        }
        perches = fixture_perches(bddl, set(answer["objects"]) - places - set(containers.values()))
        ls = scene_from_export(
            answer, stage / "meshes", frozenset(containers.values()), places, single, onto, perches
        )
    except SceneError as exc:  # an object the hand cannot hold (a bowl wants a rim grasp, not yet)
        raise LiberoError(
            f"{answer['suite']} task {answer['task']}: kinotamp cannot plan this scene yet: {exc}"
        ) from None
    final = out.resolve()
    robot = _write_robot(stage / "robot.toml", answer)
    # checked here, where its files are; scene.json names them where they will be
    scene = dataclasses.replace(ls.scene, robot=str(robot), domain=str(final / "domain"))
    items = [o.name for o in scene.objects]
    # the binding names the robot file's name
    write_problem(
        bddl, items, containers, stage, robot=ROBOT, static_places=tuple(sorted(places | set(perches)))
    )
    (stage / "task.bddl").write_text(answer["bddl"], encoding="utf-8")
    (stage / "scene.xml").write_text(answer["mjcf"], encoding="utf-8")
    doc = scene.to_dict()
    doc["robot"] = str(final / robot.name)  # where it will be
    for o in doc["objects"]:
        if o.get("mesh"):
            o["mesh"] = str(final / "meshes" / Path(o["mesh"]).name)
    (stage / "scene.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    meta = {k: v for k, v in answer.items() if k not in ("bddl", "mjcf")}
    meta["controller"] = {
        "name": "JOINT_POSITION",
        "kp": JUDGE_KP,
        "kd": "2*sqrt(kp)",
        "lead_s": JUDGE_LEAD,
        "control_hz": 20,
    }
    meta["bodies_of_scene_objects"] = ls.bodies
    meta["containers"] = sorted(containers.values())
    (stage / "export.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    return items
