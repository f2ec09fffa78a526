"""One benchmark trial, wherever it runs: a job that carries everything the trial needs, and the
function that runs it as its own ``python -m kinotamp.bench.worker`` process with a hard limit.

The job holds the instance's texts rather than paths, and the trial returns its run folder's
files rather than writing them in place, so that a trial runs the same on this machine (the local
executor) and on any node of a Ray cluster; the driver writes the rows and the folders.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.bench.procs import kill_tree
from kinotamp.bench.provenance import provenance

__all__ = ["TrialJob", "TrialResult", "run_trial", "end_all_trials", "GRACE", "REPLAY_GRACE"]

GRACE = 60.0  # s a run may overrun its planner timeout before it is killed (the replay included)
REPLAY_GRACE = 20.0  # s more per perturbed replay


@dataclass(frozen=True, slots=True)
class TrialJob:
    """One (instance, method) trial and the texts of its domain, problem and scene."""

    method: str
    seed: int
    timeout: float
    domain_pddl: str
    problem_pddl: str
    scene_json: str
    robustness: int = 0
    perturb: str = ""
    vlm: dict = field(default_factory=dict)
    config_hash: str = ""
    hard_limit: float | None = None  # s; None: the timeout, GRACE and REPLAY_GRACE per perturbed replay

    def __post_init__(self) -> None:
        if not self.timeout > 0:
            raise ValueError(f"TrialJob.timeout: expected a positive number of seconds, got {self.timeout}")
        if self.hard_limit is not None and not self.hard_limit > 0:
            raise ValueError(
                f"TrialJob.hard_limit: expected a positive number of seconds or None, got {self.hard_limit}"
            )

    @property
    def limit(self) -> float:
        """The hard wall-clock limit of the trial's process (s)."""
        if self.hard_limit is not None:
            return self.hard_limit
        return self.timeout + GRACE + self.robustness * REPLAY_GRACE


@dataclass(frozen=True, slots=True)
class TrialResult:
    """A trial's row fields (the worker's, or what went wrong, plus provenance) and its run folder
    (relative path -> bytes)."""

    row: dict
    files: dict[str, bytes]
    wall: float  # s the trial's process ran


_LIVE: dict[int, subprocess.Popen] = {}  # the trials running in this process, to end on a stop
_LIVE_LOCK = threading.Lock()
_STOPPING = threading.Event()


def end_all_trials() -> None:
    """End every trial running in this process (its whole process tree) and start no more: for a
    benchmark stopped by Ctrl-C, SIGTERM or an error. Rows already written are kept."""
    _STOPPING.set()
    with _LIVE_LOCK:
        live = list(_LIVE.values())
    for proc in live:
        kill_tree(proc.pid)


def _signal_name(code: int) -> str:
    try:
        return f" ({signal.Signals(-code).name})" if code < 0 else ""
    except ValueError:
        return ""


def run_trial(job: TrialJob) -> TrialResult:
    """Run ``job`` in its own process group, kill the group and every process below it at
    ``job.limit`` (the K* planner included), and return the row and the run folder."""
    with tempfile.TemporaryDirectory(prefix="kinotamp-trial-") as tmp:
        run = Path(tmp) / "run"
        worker_job = _worker_job(job, Path(tmp) / "in", run)
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        t0 = time.perf_counter()
        with _LIVE_LOCK:
            if _STOPPING.is_set():
                return TrialResult(
                    {
                        "success": False,
                        "status": "error",
                        "planning_time_s": 0.0,
                        "detail": "the benchmark was stopped",
                        **provenance(),
                        "config_hash": job.config_hash,
                    },
                    {},
                    0.0,
                )
            proc = subprocess.Popen(
                [sys.executable, "-m", "kinotamp.bench.worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
                start_new_session=True,
            )
            _LIVE[proc.pid] = proc
        out, err, killed = _communicate(proc, json.dumps(worker_job), job.limit)
        wall = time.perf_counter() - t0
        row = _worker_row(job, out, err, proc.returncode, killed, wall)
        files = (
            {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}
            if run.is_dir()
            else {}
        )
    row.update(provenance())
    row["config_hash"] = job.config_hash
    return TrialResult(row, files, wall)


def _worker_job(job: TrialJob, inp: Path, run: Path) -> dict:
    """Write the trial's inputs into ``inp``; the job the worker reads (its run folder ``run``)."""
    inp.mkdir()
    (inp / "domain.pddl").write_text(job.domain_pddl, encoding="utf-8")
    (inp / "problem.pddl").write_text(job.problem_pddl, encoding="utf-8")
    (inp / "scene.json").write_text(job.scene_json, encoding="utf-8")
    return {
        "method": job.method,
        "domain_file": str(inp / "domain.pddl"),
        "problem_file": str(inp / "problem.pddl"),
        "scene_file": str(inp / "scene.json"),
        "seed": job.seed,
        "timeout": job.timeout,
        "vlm": job.vlm,
        "robustness": job.robustness,
        "perturb": job.perturb,
        "run_dir": str(run),
    }


def _communicate(proc: subprocess.Popen, text: str, limit: float) -> tuple[str, str, bool]:
    """Send ``text`` to the worker and wait for it at most ``limit`` s (then kill its tree); its
    stdout, stderr and whether it was killed. Anything left in its process group is killed."""
    try:
        out, err = proc.communicate(text, timeout=limit)
        killed = False
    except subprocess.TimeoutExpired:
        kill_tree(proc.pid)
        out, err = proc.communicate()
        killed = True
    finally:
        with _LIVE_LOCK:
            _LIVE.pop(proc.pid, None)
        try:  # anything left in its group (refinement workers of a crashed run)
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    return out, err, killed


def _worker_row(job: TrialJob, out: str, err: str, returncode: int, killed: bool, wall: float) -> dict:
    """The result row: the worker's last JSON line, or why there is none (killed, crashed)."""
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if killed:
        return {
            "success": False,
            "status": "killed",
            "planning_time_s": wall,
            "detail": f"killed after {job.limit:.0f} s (the process group and every process below it)",
        }
    if returncode != 0 or not lines:
        last = (err.strip().splitlines() or ["no output"])[-1]
        code = f"{returncode}{_signal_name(returncode)}"
        return {
            "success": False,
            "status": "error",
            "planning_time_s": wall,
            "detail": f"worker exited with code {code}: {last}"[:300],
        }
    return json.loads(lines[-1])
