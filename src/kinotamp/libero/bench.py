"""LIBERO's suites as a benchmark: :func:`~kinotamp.libero.solve.solve_task` for every (suite, task,
initial state), one CSV row each (``kinotamp bench --set libero``), and the table that sets the
rows beside the published per-suite numbers of learned policies.

Rows already in the CSV are not run again (the sweep resumes). Initial states above
:data:`HELD_OUT_FROM` - 1 are refused: they are held out (tuning is done on ``libero_90`` and on
initial states 0-1, evaluation on 2-11).
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import statistics
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from kinotamp.errors import KinoTampError
from kinotamp.libero.bddl_task import LiberoError

if TYPE_CHECKING:
    from kinotamp.perception import SensorNoise

__all__ = [
    "FIELDS",
    "COLUMNS",
    "PERCEPTION_FIELDS",
    "HELD_OUT_FROM",
    "PUBLISHED",
    "check_inits",
    "run_rows",
    "read_rows",
    "libero_table",
]

HELD_OUT_FROM = 12  # initial states 12-49 are never looked at

FIELDS = [
    "suite",
    "task",
    "init",
    "status",
    "success",
    "success_end",
    "success_after_hold",
    "steps",
    "steps_to_success",
    "budget",
    "within_budget",
    "replay_ok",
    "planning_s",
    "plan_robot_s",
    "wall_s",
    "plan",
    "error",
]
# with --perceive: the sensor noise the plans were made through, and the pose errors of the perception
PERCEPTION_FIELDS = ["perceived", "pose_err_median_mm", "pose_err_max_mm", "yaw_err_median_deg"]
# the objects the plan picks up that LIBERO's start holds down (``libero.json``'s held_down_at_start),
# and how high LIBERO's hand lifted each (``max_rise``), "name=mm" apart by spaces
COLUMNS = FIELDS + PERCEPTION_FIELDS + ["held_down", "picked_rise_mm"]

# Published success rates (%) per suite, each from 500 episodes (10 tasks x 50 initial states) of
# the policy's own evaluation: Kim, Finn and Liang 2025, "Fine-Tuning Vision-Language-Action Models:
# Optimizing Speed and Success" (OpenVLA-OFT), Table I, which also lists OpenVLA and pi0.
PUBLISHED = {
    "OpenVLA": {"libero_spatial": 84.7, "libero_object": 88.4, "libero_goal": 79.2, "libero_10": 53.7},
    "OpenVLA-OFT": {"libero_spatial": 97.6, "libero_object": 98.4, "libero_goal": 97.9, "libero_10": 94.5},
    "pi0": {"libero_spatial": 96.8, "libero_object": 98.8, "libero_goal": 95.8, "libero_10": 85.2},
}


def check_inits(inits: Iterable[int]) -> None:
    """Refuse held-out initial states (12 and above) and negative ones."""
    bad = [j for j in inits if j < 0 or j >= HELD_OUT_FROM]
    if bad:
        raise LiberoError(
            f"initial state {bad[0]} is held out: give initial states within 0-{HELD_OUT_FROM - 1} "
            "(tune on 0-1, evaluate on 2-11)"
        )


def read_rows(path: Path) -> list[dict]:
    """The rows of a results CSV (none when the file is not there)."""
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if rows and set(FIELDS) - set(rows[0]):
        raise LiberoError(
            f"{path}: not a LIBERO results file (its columns lack {sorted(set(FIELDS) - set(rows[0]))})"
        )
    return rows


def _row(
    suite: str, task: int, init: int, folder: Path, timeout: float, perceive: SensorNoise | None
) -> dict:
    from kinotamp.libero.solve import solve_task

    t0 = time.perf_counter()
    row: dict = {"suite": suite, "task": task, "init": init}
    if perceive is not None:
        row["perceived"] = perceive.to_text()
    try:
        o = solve_task(suite, task, init, folder, timeout=timeout, perceive=perceive)
    except KinoTampError as exc:
        row.update(status="error", success=False, error=str(exc).splitlines()[0][:300])
        row["wall_s"] = round(time.perf_counter() - t0, 1)
        return row
    doc = json.loads((folder / "libero.json").read_text(encoding="utf-8"))
    row.update({k: doc.get(k) for k in FIELDS if k in doc})
    row.update(status=o.status, replay_ok=o.replay_ok, plan=" ; ".join(doc.get("plan", [])), error="")
    row["held_down"] = " ".join(o.held_down)
    picked = dict.fromkeys(a.split()[1] for a in doc.get("plan", []) if a.startswith("pick "))
    rise = doc.get("max_rise", {})
    row["picked_rise_mm"] = " ".join(f"{n}={1000 * rise[n]:.0f}" for n in picked if n in rise)
    seen = doc.get("perception")
    if seen:
        row.update(
            pose_err_median_mm=seen["median_position_mm"],
            pose_err_max_mm=seen["max_position_mm"],
            yaw_err_median_deg=seen["median_yaw_deg"],
        )
    row["planning_s"] = round(o.planning_s, 2)
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def run_rows(
    suites: list[str],
    tasks: list[int],
    inits: list[int],
    out: Path,
    timeout: float,
    keep_runs: bool = True,
    progress: Callable[[int, int, dict], None] | None = None,
    perceive: SensorNoise | None = None,
) -> tuple[int, int]:
    """Every (suite, task, init) not yet in ``out/libero.csv``, run and appended; each run's folder
    under ``out/runs/SUITE-TASK-INIT`` (removed after its row when ``keep_runs`` is false).
    ``perceive``: plan from LIBERO's cameras through this sensor noise (a folder's rows are all
    planned one way). ``progress(done, total, row)`` after each row. Returns (rows run now, rows
    already there)."""
    check_inits(inits)
    csv_path = out / "libero.csv"
    old = read_rows(csv_path)
    how = perceive.to_text() if perceive is not None else ""
    other = next((r for r in old if (r.get("perceived") or "") != how), None)
    if other is not None:
        was = f"from the camera ({other['perceived']})" if other.get("perceived") else "from the true state"
        now = f"from the camera ({how})" if how else "from the true state"
        raise LiberoError(
            f"{csv_path}: its rows were planned {was}, these would be planned {now}; give another --out"
        )
    done = {(r["suite"], int(r["task"]), int(r["init"])) for r in old}
    todo = [(s, t, j) for s in suites for t in tasks for j in inits if (s, t, j) not in done]
    out.mkdir(parents=True, exist_ok=True)
    for k, (suite, task, init) in enumerate(todo):
        folder = out / "runs" / f"{suite}-{task}-{init}"
        if folder.exists():  # a run cut off before its row was written: run it again
            shutil.rmtree(folder)
        row = _row(suite, task, init, folder, timeout, perceive)
        new = not csv_path.is_file()
        header = COLUMNS if new else _header(csv_path)  # a file written before a column came keeps its own
        with csv_path.open("a", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, header, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow({key: row.get(key, "") for key in header})
        if not keep_runs:
            shutil.rmtree(folder, ignore_errors=True)
        if progress:
            progress(k + 1, len(todo), row)
    return len(todo), len(done)


def _header(path: Path) -> list[str]:
    with path.open(newline="", encoding="utf-8") as f:
        return next(csv.reader(f), COLUMNS)


def is_true(v: object) -> bool:
    """Whether a CSV cell (or the value a row was made with) says true."""
    return str(v).strip().lower() == "true"


def _base(suite: str) -> str:
    """The suite a LIBERO-PRO variant perturbs (libero_object_swap -> libero_object)."""
    for s in PUBLISHED["OpenVLA"]:
        if suite == s or suite.startswith(s + "_"):
            return s
    return suite


def _perception_lines(rows: list[dict]) -> list[str]:
    """The table's line on the pose errors of rows planned from the camera (none for the others)."""
    seen = [r for r in rows if r.get("perceived")]
    if not seen:
        return []
    med = [float(r["pose_err_median_mm"]) for r in seen if r.get("pose_err_median_mm")]
    top = [float(r["pose_err_max_mm"]) for r in seen if r.get("pose_err_max_mm")]
    yaw = [float(r["yaw_err_median_deg"]) for r in seen if r.get("yaw_err_median_deg")]
    return [
        "",
        f"Planned from LIBERO's own cameras (agentview and wrist), through the sensor noise "
        f"{sorted({r['perceived'] for r in seen})[0]}: "
        + (
            f"each episode's median pose error {statistics.median(med):.1f} mm "
            f"({min(med):.1f}-{max(med):.1f}) and {statistics.median(yaw):.1f} deg, the largest "
            f"{max(top):.1f} mm."
            if med
            else "no episode's objects were all localised."
        ),
    ]


def libero_table(rows: list[dict]) -> str:
    """The results as Markdown: per suite the episodes, LIBERO's successes, those within the
    suite's step budget, kinotamp's replay verdicts, the median planning and robot times, and the
    published numbers of the base suite beside them."""
    suites = sorted({r["suite"] for r in rows})
    head = "| suite | episodes (tasks x states) | LIBERO success | within budget | kinotamp replay ok |"
    head += " median planning s | median plan robot s | " + " | ".join(PUBLISHED) + " |"
    lines = [head, "|" + "---|" * (7 + len(PUBLISHED))]
    for s in suites:
        rs = [r for r in rows if r["suite"] == s]
        ok = sum(is_true(r["success"]) for r in rs)
        fit = sum(is_true(r["success"]) and is_true(r["within_budget"]) for r in rs)
        planned = [r for r in rs if r["replay_ok"] not in ("", None)]
        replay = sum(is_true(r["replay_ok"]) for r in planned)
        plan_s = [float(r["planning_s"]) for r in planned if r["planning_s"]]
        robot_s = [float(r["plan_robot_s"]) for r in planned if r.get("plan_robot_s")]
        tasks, inits = len({r["task"] for r in rs}), len({r["init"] for r in rs})
        pub = [PUBLISHED[p].get(_base(s)) for p in PUBLISHED]
        lines.append(
            f"| {s} | {len(rs)} ({tasks} x {inits}) | {ok}/{len(rs)} ({100 * ok / len(rs):.0f} %) | "
            f"{fit}/{len(rs)} | {replay}/{len(planned)} plans | "
            f"{statistics.median(plan_s) if plan_s else float('nan'):.1f} | "
            f"{statistics.median(robot_s) if robot_s else float('nan'):.1f} | "
            + " | ".join(
                "" if v is None else f"{v:.1f} %" + ("" if s == _base(s) else " (base suite)") for v in pub
            )
            + " |"
        )
    lines += _perception_lines(rows)
    failures = [r for r in rows if not is_true(r["success"])]
    if failures:
        lines += ["", "Failures:", ""]
        for r in failures:
            why = r["error"] or (
                f"{r['status']}"
                if r["status"] != "solved"
                else f"planned, LIBERO said no after {r['steps']} steps"
                + (f"; LIBERO's start holds {r['held_down']} down" if r.get("held_down") else "")
            )
            why = re.sub(r"/\S*/([^/\s]+)", r"\1", why)  # a file by its name, not its whole path
            lines.append(f"- {r['suite']} task {r['task']} state {r['init']}: {why}")
    lines += [
        "",
        "Published: success over 10 tasks x 50 initial states per suite (Kim, Finn and Liang 2025, "
        '"Fine-Tuning Vision-Language-Action Models", Table I). kinotamp\'s rows are the initial '
        "states named above; nothing was tuned on states above 1.",
    ]
    return "\n".join(lines) + "\n"
