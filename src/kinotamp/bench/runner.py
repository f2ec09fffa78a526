"""The benchmark protocol: domains x n x instances x methods, one process per run.

Each run is its own ``python -m kinotamp.bench.worker`` process with a hard time limit (the
planner's timeout plus a grace period, then it is killed); runs go in parallel up to ``jobs``.
Every finished run appends one row to the CSV at once, so an interrupted benchmark resumes where
it stopped: rows already in the file are not run again.
"""

from __future__ import annotations

import csv
import json
import os
import platform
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

__all__ = ["Instance", "RunSpec", "COLUMNS", "paper_instances", "generated_instances", "run_benchmark", "machine"]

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


def _run_one(spec: RunSpec, vlm: dict) -> dict:
    inst = spec.instance
    job = {"method": spec.method, "domain_file": inst.domain_file, "problem_file": inst.problem_file,
           "scene_file": inst.scene_file, "seed": inst.seed, "timeout": spec.timeout, "vlm": vlm,
           "robustness": spec.robustness, "perturb": spec.perturb}  # fmt: skip
    t0 = time.perf_counter()
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    try:
        p = subprocess.run([sys.executable, "-m", "kinotamp.bench.worker"], input=json.dumps(job), capture_output=True,
                           text=True, timeout=spec.timeout + GRACE + spec.robustness * REPLAY_GRACE, env=env)  # fmt: skip
        lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
        if p.returncode != 0 or not lines:
            err = (p.stderr.strip().splitlines() or ["no output"])[-1]
            return {"success": False, "status": "error", "planning_time_s": time.perf_counter() - t0, "detail": err[:300]}
        return json.loads(lines[-1])
    except subprocess.TimeoutExpired:
        return {"success": False, "status": "killed", "planning_time_s": time.perf_counter() - t0,
                "detail": f"killed after {spec.timeout + GRACE + spec.robustness * REPLAY_GRACE:.0f} s"}  # fmt: skip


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
    with csv_path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
            f.flush()
        t0 = time.perf_counter()
        finished = 0
        with ThreadPoolExecutor(max(1, jobs)) as pool:
            futures = {pool.submit(_run_one, s, vlm or {}): s for s in todo}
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
    return len(todo), skipped
