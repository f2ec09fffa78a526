"""The benchmark protocol: domains x n x instances x methods, one process per run.

Each run is its own ``python -m kinotamp.bench.worker`` process with a hard time limit (the
planner's timeout plus a grace period, then it is killed); runs go in parallel up to ``jobs``.
A run starts in a session of its own; ending it ends its whole process group and the groups of
every process it started (K* runs in a group of its own), so nothing of a run outlives it: not at
its time limit, and not when the benchmark itself is stopped (an exception, Ctrl-C, SIGTERM made
an exception by the caller).
Every finished run appends one row to the CSV at once, so an interrupted benchmark resumes where
it stopped: rows already in the file are not run again.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from kinotamp.errors import ConfigError
from kinotamp.motion.feedback import ViolationKind

__all__ = [
    "Instance", "RunSpec", "COLUMNS", "paper_instances", "generated_instances", "run_benchmark", "machine",
    "RunGroups", "end_run", "run_limit",
]  # fmt: skip

STAGE_COLUMNS = ("symbolic", "sampling", "ik", "collision", "motion_planning", "timing", "simulation", "guide")
COLUMNS = (
    "domain", "n", "instance", "seed", "method", "success", "status", "planning_time_s", "nodes", "retries",
    "backtracks", "actions", *(f"viol_{k.value}" for k in ViolationKind), *(f"t_{s}_s" for s in STAGE_COLUMNS),
    "guide_calls", "timeout_s", "replay_ok", "replay_s", "robustness", "detail", "machine", "cpus", "python", "kinotamp", "mujoco", "ompl",
)  # fmt: skip
GRACE = 60.0  # s a run may overrun its planner timeout before it is killed (the replay included)
REPLAY_GRACE = 20.0  # s more per perturbed replay


def default_instances_dir() -> Path:
    """``benchmarks/instances/paper`` of the checkout kinotamp runs from."""
    return Path(__file__).resolve().parents[3] / "benchmarks" / "instances" / "paper"


@dataclass(frozen=True, slots=True)
class Instance:
    domain: str
    n: int
    name: str
    seed: int
    domain_file: str
    problem_file: str
    scene_file: str


@dataclass(frozen=True, slots=True)
class RunSpec:
    instance: Instance
    method: str
    timeout: float
    robustness: int = 0  # perturbed replays of a solved plan (0: none)
    perturb: str = "friction=0.2,mass=0.3,pose=0.002"

    @property
    def key(self) -> tuple:
        return (self.instance.domain, str(self.instance.n), self.instance.name, str(self.instance.seed), self.method)


def paper_instances(domain: str, ns, count: int, root: Path | None = None) -> list[Instance]:
    """The paper's trials for ``domain``: the first ``count`` of each n, in the paper's order."""
    root = Path(root or default_instances_dir()) / domain
    index_file = root / "index.json"
    if not index_file.is_file():
        raise ConfigError(f"{index_file}: no paper instances here (run benchmarks/convert_paper_instances.py, or give --instances-dir)")
    index = json.loads(index_file.read_text())
    dom = root / "domain.pddl"
    if not dom.is_file():
        raise ConfigError(f"{dom}: missing (run benchmarks/convert_paper_instances.py)")
    out = []
    for n in ns:
        rows = [e for e in index if e["n"] == n][:count]
        if not rows:
            raise ConfigError(f"{index_file}: no trials with n={n}; the paper has n = {sorted({e['n'] for e in index})}")
        for i, e in enumerate(rows):
            out.append(Instance(domain, n, e["name"], i, str(dom), str(root / e["problem"]), str(root / e["scene"])))
    return out


def generated_instances(domain: str, ns, count: int, folder: Path, extra_distractors: int = 0,
                        seed_start: int = 0) -> list[Instance]:  # fmt: skip
    """Seeded fresh instances (seeds seed_start..seed_start+count-1), written under ``folder``; for
    the kitchen, ``extra_distractors`` more grey blocks at random free spots."""
    from kinotamp.domains import get_domain
    from kinotamp.domains.registry import build_scene_for
    from kinotamp.fileio import write_text_atomic

    spec = get_domain(domain)
    out = []
    for n in ns:
        for seed in range(seed_start, seed_start + count):
            inst = spec.generate(n, seed)
            name = inst.name + (f"-x{extra_distractors}" if extra_distractors else "")
            d = Path(folder) / name
            dom, prob = spec.write(n, seed, d)
            scene = d / "scene.json"
            if not scene.exists():
                x0 = build_scene_for(domain, inst)
                if extra_distractors:
                    if domain != "kitchen":
                        raise ConfigError("extra distractors are for the kitchen only")
                    from kinotamp.domains.kitchen.scene import with_extra_distractors

                    x0 = with_extra_distractors(x0, extra_distractors, seed)
                write_text_atomic(scene, x0.to_json())
            out.append(Instance(domain, n, name, seed, str(dom), str(prob), str(scene)))
    return out


def machine() -> dict:
    def v(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return ""

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"machine": cpu, "cpus": os.cpu_count(), "python": platform.python_version(), "kinotamp": v("kinotamp"),
            "mujoco": v("mujoco"), "ompl": v("ompl")}  # fmt: skip


def _done_keys(csv_path: Path) -> set[tuple]:
    if not csv_path.is_file():
        return set()
    with csv_path.open(newline="") as f:
        return {(r["domain"], r["n"], r["instance"], r["seed"], r["method"]) for r in csv.DictReader(f)}


def _descendants(pid: int) -> dict[int, int]:
    """Every process below ``pid`` (children, their children, ...) with its process group, from
    ``/proc``; empty where there is no ``/proc``."""
    children: dict[int, list[tuple[int, int]]] = {}
    try:
        entries = [e for e in os.listdir("/proc") if e.isdigit()]
    except OSError:
        return {}
    for e in entries:
        try:
            stat = Path(f"/proc/{e}/stat").read_text()
        except OSError:
            continue  # it has just ended
        fields = stat[stat.rfind(")") + 2 :].split()  # after "pid (comm) ": state ppid pgrp ...
        children.setdefault(int(fields[1]), []).append((int(e), int(fields[2])))
    out: dict[int, int] = {}
    todo = [pid]
    while todo:
        for child, group in children.get(todo.pop(), []):
            if child not in out:
                out[child] = group
                todo.append(child)
    return out


def end_run(proc: subprocess.Popen) -> None:
    """Kill a run started in its own session: its process group, and every process group that
    its descendants are in (K*'s own group among them); then reap it. A run that has already
    ended (and been reaped) has only its group killed: its pid may belong to another process now."""
    below: dict[int, int] = {}
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGSTOP)  # frozen, it starts nothing new while its tree is read
        except (ProcessLookupError, PermissionError):
            pass
        below = _descendants(proc.pid)
    for group in {proc.pid, *below.values()}:
        if group == os.getpgid(0):
            continue  # never this process's own group
        try:
            os.killpg(group, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    for pid in below:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL is not refused
        pass


class RunGroups:
    """The runs going on now, so that a stopped benchmark can end all of them."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._live: dict[int, subprocess.Popen] = {}
        self.stopping = False

    def start(self, argv: list[str], env: dict) -> subprocess.Popen | None:
        """Start a run in its own session; None once :meth:`end_all` was called."""
        with self._lock:
            if self.stopping:
                return None
            pipe = subprocess.PIPE
            proc = subprocess.Popen(argv, stdin=pipe, stdout=pipe, stderr=pipe, text=True, env=env,
                                    start_new_session=True)  # fmt: skip
            self._live[proc.pid] = proc
            return proc

    def end(self, proc: subprocess.Popen) -> None:
        end_run(proc)
        with self._lock:
            self._live.pop(proc.pid, None)

    def end_all(self) -> None:
        with self._lock:
            self.stopping = True
            live = list(self._live.values())
        for proc in live:
            end_run(proc)


def run_limit(spec: RunSpec) -> float:
    """Seconds a run may take before it is killed: its timeout, the grace, the perturbed replays."""
    return spec.timeout + GRACE + spec.robustness * REPLAY_GRACE


def _run_one(spec: RunSpec, vlm: dict, groups: RunGroups | None = None, limit: float | None = None) -> dict:
    """One run in its own process (and session), killed with everything it started at ``limit``
    seconds (default :func:`run_limit`)."""
    inst = spec.instance
    job = {"method": spec.method, "domain_file": inst.domain_file, "problem_file": inst.problem_file,
           "scene_file": inst.scene_file, "seed": inst.seed, "timeout": spec.timeout, "vlm": vlm,
           "robustness": spec.robustness, "perturb": spec.perturb}  # fmt: skip
    limit = run_limit(spec) if limit is None else limit
    groups = groups or RunGroups()
    t0 = time.perf_counter()
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = groups.start([sys.executable, "-m", "kinotamp.bench.worker"], env)
    if proc is None:
        return {"success": False, "status": "error", "planning_time_s": 0.0,
                "detail": "the benchmark was stopped"}  # fmt: skip
    try:
        try:
            out, err = proc.communicate(json.dumps(job), timeout=limit)
        except subprocess.TimeoutExpired:
            groups.end(proc)
            proc.communicate()
            return {"success": False, "status": "killed", "planning_time_s": time.perf_counter() - t0,
                    "detail": f"killed after {limit:.0f} s"}  # fmt: skip
    finally:
        groups.end(proc)  # whatever way it ended, nothing it started is left
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (err.strip().splitlines() or ["no output"])[-1]
        return {"success": False, "status": "error", "planning_time_s": time.perf_counter() - t0,
                "detail": tail[:300]}  # fmt: skip
    return json.loads(lines[-1])


def run_benchmark(
    specs: list[RunSpec],
    csv_path: Path,
    jobs: int,
    vlm: dict | None = None,
    progress: Callable[[int, int, float, RunSpec, dict], None] | None = None,
) -> tuple[int, int]:
    """Run every spec not yet in ``csv_path``; returns (runs done now, runs skipped as done)."""
    csv_path = Path(csv_path)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    done = _done_keys(csv_path)
    todo = [s for s in specs if s.key not in done]
    skipped = len(specs) - len(todo)
    info = machine()
    lock = threading.Lock()
    new_file = not csv_path.is_file() or csv_path.stat().st_size == 0
    columns = COLUMNS
    if not new_file:  # rows appended to an earlier file keep its columns (a newer kinotamp may have more)
        with csv_path.open(newline="") as f:
            columns = tuple(next(csv.reader(f), None) or COLUMNS)
    with csv_path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new_file:
            writer.writeheader()
            f.flush()
        t0 = time.perf_counter()
        finished = 0
        groups = RunGroups()
        with ThreadPoolExecutor(max(1, jobs)) as pool:
            futures = {pool.submit(_run_one, s, vlm or {}, groups): s for s in todo}
            try:
                for fut in as_completed(futures):
                    spec = futures[fut]
                    res = fut.result()
                    inst = spec.instance
                    row = {"domain": inst.domain, "n": inst.n, "instance": inst.name, "seed": inst.seed,
                           "method": spec.method, "timeout_s": spec.timeout, **info}  # fmt: skip
                    row.update({k: v for k, v in res.items() if k in COLUMNS})
                    row["planning_time_s"] = round(float(row.get("planning_time_s", 0.0)), 3)
                    with lock:
                        writer.writerow(row)
                        f.flush()
                        finished += 1
                    if progress is not None:
                        elapsed = time.perf_counter() - t0
                        eta = elapsed / finished * (len(todo) - finished)
                        progress(finished, len(todo), eta, spec, row)
            except BaseException:  # stopped (Ctrl-C, SIGTERM made an exception, an error): end every run
                pool.shutdown(wait=False, cancel_futures=True)
                groups.end_all()
                raise
    return len(todo), skipped
