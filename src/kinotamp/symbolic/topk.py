"""Top-k symbolic planning with K* (Katz et al.) through the ``kstar-planner`` package.

Each call runs the planner as its own subprocess in its own temporary directory: Fast Downward
writes ``output.sas`` and plan files into its working directory, and calls that share one corrupt
each other's results (see ``shared/design/DEPENDENCIES.md``).

The outcome is one of four :class:`TopKStatus` values; :meth:`TopKResult.raise_for_status` turns
the three failures into :class:`UnsolvableError`, :class:`PlannerTimeoutError` and
:class:`PlannerCrashError`.
"""

from __future__ import annotations

import enum
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from kinotamp.errors import PlannerCrashError, PlannerTimeoutError, UnsolvableError

__all__ = ["TopKStatus", "TopKResult", "TopKQuery", "plan_topk", "DEFAULT_K"]

DEFAULT_K = 30

# Fast Downward's exit codes (driver/returncodes.py of the planner).
_FD_SUCCESS = 0
_FD_PLAN_FOUND_OUT_OF_TIME = {2, 3}
_FD_UNSOLVABLE = {10, 11}
_FD_OUT_OF_TIME = {21, 23, 24}
_FD_UNSOLVED_INCOMPLETE = 12


class TopKStatus(enum.Enum):
    SOLVED = "solved"  # k plans, or every plan there is when there are fewer than k
    UNSOLVABLE = "unsolvable"  # the planner proved that no plan exists
    TIMEOUT = "timeout"  # the time limit was hit; ``plans`` holds what was found before
    CRASHED = "crashed"  # the planner failed; ``detail`` says how


@dataclass(frozen=True, slots=True)
class TopKResult:
    status: TopKStatus
    plans: tuple[tuple[str, ...], ...]
    costs: tuple[float, ...]
    seconds: float
    detail: str = ""

    def raise_for_status(self) -> TopKResult:
        """Return ``self`` when there is at least one plan, else raise the matching error."""
        if self.plans:
            return self
        if self.status is TopKStatus.UNSOLVABLE:
            raise UnsolvableError(f"the problem has no plan ({self.detail or 'proved by K*'})")
        if self.status is TopKStatus.TIMEOUT:
            raise PlannerTimeoutError(f"K* found no plan within {self.detail}")
        raise PlannerCrashError(f"K* failed: {self.detail or 'no plan and no reason given'}")


@dataclass(frozen=True, slots=True)
class TopKQuery:
    """One top-k planning call, inspectable before it runs (``argv``)."""

    domain_file: Path
    problem_file: Path
    k: int = DEFAULT_K
    timeout: float = 60.0
    heuristic: str = "lmcut(transform=undo_to_origin())"

    def __post_init__(self) -> None:
        if self.k < 1:
            raise ValueError(f"k must be at least 1, got {self.k}")
        if not self.timeout > 0:
            raise ValueError(f"timeout must be positive seconds, got {self.timeout}")

    def argv(self, plans_json: Path) -> list[str]:
        import kstar_planner  # found lazily: importing kinotamp never needs the planner

        build = Path(kstar_planner.__file__).parent / "builds" / "release" / "bin"
        if not build.is_dir():
            raise PlannerCrashError(
                f"kstar-planner is installed without its Fast Downward binaries (looked in {build}); "
                "reinstall it with 'pip install --force-reinstall kstar-planner==1.6.0'"
            )
        seconds = max(1, math.ceil(self.timeout))
        search = (
            f"kstar({self.heuristic}, k={self.k}, max_time={seconds}, find_unordered_plans=false, "
            f"dump_plan_files=false, json_file_to_dump={plans_json}, symmetries=sym)"
        )
        return [
            sys.executable,
            "-B",
            "-m",
            "kstar_planner.driver.main",
            "--build",
            str(build),
            "--overall-time-limit",
            f"{seconds}s",
            str(self.domain_file.resolve()),
            str(self.problem_file.resolve()),
            "--symmetries",
            "sym=structural_symmetries(time_bound=0,search_symmetries=oss,"
            "stabilize_initial_state=false,keep_operator_symmetries=true)",
            "--search",
            search,
        ]


def plan_topk(
    domain_file: str | Path,
    problem_file: str | Path,
    k: int = DEFAULT_K,
    timeout: float = 60.0,
) -> TopKResult:
    """Run K* for up to ``k`` cheapest plans within ``timeout`` seconds.

    The files should have been validated with :func:`kinotamp.symbolic.pddl.load_task` first;
    this function only reports what the planner did.
    """
    query = TopKQuery(Path(domain_file), Path(problem_file), k, timeout)
    return run_query(query)


def run_query(query: TopKQuery) -> TopKResult:
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="kinotamp-kstar-") as tmp:
        plans_json = Path(tmp) / "plans.json"
        argv = query.argv(plans_json)
        # The planner's own limit comes first; this one only catches a planner that hangs.
        hard_limit = max(1, math.ceil(query.timeout)) + 10
        try:
            proc = subprocess.Popen(
                argv,
                cwd=tmp,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                start_new_session=True,
                env={**os.environ, "PYTHONHASHSEED": "0"},
            )
        except OSError as exc:
            return TopKResult(TopKStatus.CRASHED, (), (), 0.0, f"cannot start the planner: {exc}")
        try:
            out, err = proc.communicate(timeout=hard_limit)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return TopKResult(
                TopKStatus.TIMEOUT, (), (), time.perf_counter() - start, f"{query.timeout:g} s (killed)"
            )
        plans, costs = _read_plans(plans_json)
        seconds = time.perf_counter() - start
    stdout, stderr = out.decode(errors="replace"), err.decode(errors="replace")
    code = proc.returncode
    search_code = _search_exit_code(stdout)
    # A component killed by its CPU-time limit (SIGXCPU, -24) is a timeout too.
    killed_by_limit = re.search(r"exit code: -(24|9)\b", stdout + stderr) is not None
    if (
        "search::time limit" in stdout
        or code in _FD_OUT_OF_TIME
        or code in _FD_PLAN_FOUND_OUT_OF_TIME
        or killed_by_limit
    ):
        return TopKResult(TopKStatus.TIMEOUT, plans, costs, seconds, f"{query.timeout:g} s")
    if code in _FD_UNSOLVABLE or search_code in _FD_UNSOLVABLE:
        return TopKResult(TopKStatus.UNSOLVABLE, (), (), seconds, "proved by K*")
    if code == _FD_SUCCESS and plans:
        return TopKResult(TopKStatus.SOLVED, plans, costs, seconds)
    if code in (_FD_SUCCESS, _FD_UNSOLVED_INCOMPLETE) and not plans and not stderr.strip():
        # K* exhausts its search space without a plan: the problem has none.
        return TopKResult(TopKStatus.UNSOLVABLE, (), (), seconds, "search space exhausted by K*")
    tail = (stderr.strip() or stdout.strip()).splitlines()[-3:]
    return TopKResult(
        TopKStatus.CRASHED, plans, costs, seconds, f"exit code {code}: " + " | ".join(tail)
    )


def _search_exit_code(stdout: str) -> int | None:
    for line in reversed(stdout.splitlines()):
        if line.startswith("search exit code:"):
            try:
                return int(line.split(":", 1)[1])
            except ValueError:
                return None
    return None


def _read_plans(path: Path) -> tuple[tuple[tuple[str, ...], ...], tuple[float, ...]]:
    if not path.is_file() or path.stat().st_size == 0:
        return (), ()
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        return (), ()
    plans, costs = [], []
    for p in data.get("plans", []):
        plans.append(tuple(" ".join(a.strip().strip("()").lower().split()) for a in p["actions"]))
        costs.append(float(p.get("cost", len(p["actions"]))))
    return tuple(plans), tuple(costs)
