"""Top-k symbolic planning with K* (Katz et al.) through the ``kstar-planner`` package.

Each call runs the planner as its own subprocess in its own temporary directory: Fast Downward
writes ``output.sas`` and plan files into its working directory, and calls that share one corrupt
each other's results (see ``shared/design/DEPENDENCIES.md``).

The outcome is one of four :class:`TopKStatus` values; :meth:`TopKResult.raise_for_status` turns
the three failures into :class:`UnsolvableError`, :class:`PlannerTimeoutError` and
:class:`PlannerCrashError`. "Unsolvable" is reported only when K* itself says that it proved it
(an unsolvable exit code, or exit code 12 with its message of a complete search); an exit code 0
without plans, a missing or unreadable plans file, or a search that stopped without a proof is a
crash of the planner, never a proof.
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
from kinotamp.symbolic.pddl import normalise_action

__all__ = [
    "TopKStatus",
    "TopKResult",
    "TopKQuery",
    "TopKJob",
    "start_topk",
    "plan_topk",
    "plan_satisficing",
    "DEFAULT_K",
    "GREEDY_SEARCH",
]

# The satisficing route where optimal top-k planning cannot finish: Fast Downward's lazy weighted
# A* (w=3) with the (inadmissible) FF heuristic and its preferred operators, from the same binaries
# kstar-planner ships. Measured on Blocksworld n=14 (seed 500): K* with lmcut and with ff both found
# no plan in 40 s. On seed 600 (whole call, this machine), plan lengths and seconds:
#   search                 n=16        n=20        n=24
#   lazy greedy, ff        88 / 0.4    79 / 0.21   137 / 0.26
#   lazy wA* w=3, ff       56 / 0.3    65 / 0.20    85 / 0.27
#   lazy wA* w=2, ff         -         55 / 0.21    83 / 1.17
#   eager wA* w=2, ff      48 / 0.6    55 / 0.48    81 / 293
# Every action of a plan is refined in simulation, so the shorter plans matter more than the
# fraction of a second; eager search blows up at n=24, w=2 is 4x slower there than w=3.
GREEDY_SEARCH = "lazy_wastar([ff()], w=3, preferred=[ff()])"

DEFAULT_K = 30

# Fast Downward's exit codes (driver/returncodes.py of the planner).
_FD_SUCCESS = 0
_FD_PLAN_FOUND_OUT_OF_TIME = {2, 3}
_FD_UNSOLVABLE = {10, 11}
_FD_OUT_OF_TIME = {21, 23, 24}
_FD_UNSOLVED_INCOMPLETE = 12


class TopKStatus(enum.Enum):
    """How a top-k planning call ended."""

    SOLVED = "solved"  # k plans, or every plan there is when there are fewer than k
    UNSOLVABLE = "unsolvable"  # the planner proved that no plan exists
    TIMEOUT = "timeout"  # the time limit was hit; ``plans`` holds what was found before
    CRASHED = "crashed"  # the planner failed; ``detail`` says how


@dataclass(frozen=True, slots=True)
class TopKResult:
    """The plans of a top-k call, their costs, its status and time."""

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

    @property
    def planner_seconds(self) -> int:
        """The planner's own time limit: see :func:`_planner_seconds`."""
        return _planner_seconds(self.timeout)

    def argv(self, plans_json: Path) -> list[str]:
        """The command line that runs K* for this query, writing its plans to ``plans_json``."""
        build = _build_dir()
        seconds = self.planner_seconds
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
            # The driver's limit is CPU time rounded down to whole seconds per component; one second
            # more than the search's own keeps a short budget from leaving the translator none.
            # The wall-clock budget itself is kept by run_query.
            "--overall-time-limit",
            f"{seconds + 1}s",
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

    ``timeout`` is a wall-clock budget for the whole call that is never exceeded: the planner
    gets a slightly smaller limit of its own (:attr:`TopKQuery.planner_seconds`), and if it is still
    running when the budget is spent its whole process group is killed and the result is a
    timeout with whatever plans it had written. Whatever way the call ends (a result, a timeout,
    ``KeyboardInterrupt``, SIGTERM turned into an exception, any other error), no process of the
    planner is left running.

    The files should have been validated with :func:`kinotamp.symbolic.pddl.load_task` first;
    this function only reports what the planner did.
    """
    query = TopKQuery(Path(domain_file), Path(problem_file), k, timeout)
    return run_query(query)


# What K* prints when it has proved that there is no plan (it then exits with 12, "search
# unsolved incomplete", as Fast Downward's search does after a complete search without a plan):
# the translator found the goal unreachable, the heuristic (lmcut, which is safe) found the
# initial state a dead end, or A* explored the whole reachable state space.
_PROOFS = (
    "Completely explored state space -- no solution!",
    "Initial state is a dead end.",
    "Generating unsolvable task",
)


def _planner_seconds(timeout: float) -> int:
    """A planner's own time limit: whole seconds (what Fast Downward takes), a tenth below the
    budget so that it can stop and write its plans before the budget is spent."""
    return max(1, math.floor(timeout * 0.9))


def _build_dir() -> Path:
    """The Fast Downward binaries that kstar-planner ships."""
    import kstar_planner  # found lazily: importing kinotamp never needs the planner

    build = Path(kstar_planner.__file__).parent / "builds" / "release" / "bin"
    if not build.is_dir():
        raise PlannerCrashError(
            f"kstar-planner is installed without its Fast Downward binaries (looked in {build}); "
            "reinstall it with 'pip install --force-reinstall kstar-planner==1.6.0'"
        )
    return build


def _run_group(argv: list[str], cwd: str, deadline: float) -> tuple[int, bytes, bytes, bool]:
    """Run ``argv`` in ``cwd`` as its own process group until it ends or ``deadline``
    (``time.monotonic()``); the whole group is killed in every exit path. Returns (exit code,
    stdout, stderr, killed at the deadline); raises ``OSError`` if it cannot start."""
    proc = subprocess.Popen(
        argv,
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, so that all of it can be ended
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    killed = False
    try:
        try:
            out, err = proc.communicate(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            killed = True
            _end_group(proc)
            out, err = proc.communicate()
    finally:
        _end_group(proc)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
    return proc.returncode, out, err, killed


def _slack(timeout: float) -> float:
    """Seconds kept back from the budget for killing the planner and cleaning up."""
    return min(0.25, timeout / 10)


def run_query(query: TopKQuery) -> TopKResult:
    """Run one query; see :func:`plan_topk` for the time budget and the clean-up guarantee."""
    start = time.monotonic()
    deadline = start + query.timeout - _slack(query.timeout)
    with tempfile.TemporaryDirectory(prefix="kinotamp-kstar-") as tmp:
        plans_json = Path(tmp) / "plans.json"
        argv = query.argv(plans_json)
        try:
            code, out, err, killed = _run_group(argv, tmp, deadline)
        except OSError as exc:
            return TopKResult(TopKStatus.CRASHED, (), (), 0.0, f"cannot start the planner: {exc}")
        plans, costs, bad_file = _read_plans(plans_json)
    seconds = time.monotonic() - start
    if killed:
        note = "" if not bad_file else "; its plans file was incomplete"
        return TopKResult(TopKStatus.TIMEOUT, plans, costs, seconds, f"{query.timeout:g} s (killed{note})")
    return _classify(query, code, out, err, plans, costs, bad_file, seconds)


class TopKJob:
    """K* running while the caller goes on: :meth:`poll` gives its result once it has ended or its
    budget is spent, :meth:`lower_priority` makes it yield the CPU to the search, :meth:`cancel`
    ends it. The same budget and clean-up guarantees as :func:`plan_topk`, and the whole process
    group is ended by :meth:`cancel`."""

    def __init__(self, query: TopKQuery, nice: int = 0) -> None:
        self.query = query
        self.start = time.monotonic()
        self.deadline = self.start + query.timeout - _slack(query.timeout)
        self._tmp = tempfile.TemporaryDirectory(prefix="kinotamp-kstar-")
        self._plans_json = Path(self._tmp.name) / "plans.json"
        self.result: TopKResult | None = None
        try:
            self._proc: subprocess.Popen | None = subprocess.Popen(
                query.argv(self._plans_json),
                cwd=self._tmp.name,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                start_new_session=True,
                env={**os.environ, "PYTHONHASHSEED": "0"},
                preexec_fn=(lambda: os.nice(nice)) if nice else None,
            )
        except OSError as exc:
            self._proc = None
            self._finish(TopKResult(TopKStatus.CRASHED, (), (), 0.0, f"cannot start the planner: {exc}"))

    def _finish(self, result: TopKResult) -> TopKResult:
        self.result = result
        self._tmp.cleanup()
        return result

    def poll(self, wait: float = 0.0) -> TopKResult | None:
        """The result, waiting up to ``wait`` seconds for it; None while K* is still running."""
        if self.result is not None or self._proc is None:
            return self.result
        proc = self._proc
        killed = False
        try:
            out, err = proc.communicate(timeout=max(0.0, min(wait, self.deadline - time.monotonic())))
        except subprocess.TimeoutExpired:
            if time.monotonic() < self.deadline:
                return None
            killed = True
            _end_group(proc)
            out, err = proc.communicate()
        _end_group(proc)
        plans, costs, bad_file = _read_plans(self._plans_json)
        seconds = time.monotonic() - self.start
        if killed:
            note = "" if not bad_file else "; its plans file was incomplete"
            return self._finish(
                TopKResult(
                    TopKStatus.TIMEOUT, plans, costs, seconds, f"{self.query.timeout:g} s (killed{note})"
                )
            )
        return self._finish(_classify(self.query, proc.returncode, out, err, plans, costs, bad_file, seconds))

    def lower_priority(self, nice: int = 10) -> None:
        """Renice K*'s whole process group (the driver and the components it runs) to at least
        ``nice``."""
        if self.result is None and self._proc is not None:
            try:
                now = os.getpriority(os.PRIO_PROCESS, self._proc.pid)
                os.setpriority(os.PRIO_PGRP, self._proc.pid, max(now, nice))
            except (ProcessLookupError, PermissionError):
                pass  # it has just ended, or the system refuses: it keeps its priority

    def cancel(self) -> None:
        """End K* (and every process it started) if it is still running."""
        if self.result is None and self._proc is not None:
            _end_group(self._proc)
            self._proc.communicate()
            self._finish(TopKResult(TopKStatus.TIMEOUT, (), (), time.monotonic() - self.start, "cancelled"))


def start_topk(
    domain_file: str | Path, problem_file: str | Path, k: int = DEFAULT_K, timeout: float = 60.0
) -> TopKJob:
    """Start K* in the background; see :class:`TopKJob`."""
    return TopKJob(TopKQuery(Path(domain_file), Path(problem_file), k, timeout))


def plan_satisficing(
    domain_file: str | Path,
    problem_file: str | Path,
    timeout: float = 30.0,
    translate_options: tuple[str, ...] = (),
) -> TopKResult:
    """One plan, not necessarily the cheapest, from :data:`GREEDY_SEARCH` within ``timeout``
    seconds (the same budget and clean-up guarantees as :func:`plan_topk`). The result's status is
    SOLVED with one plan, TIMEOUT, UNSOLVABLE only when the search proved it, or CRASHED.
    ``translate_options`` go to Fast Downward's translator."""
    translate = ["--translate-options", *translate_options, "--search-options"] if translate_options else []
    start = time.monotonic()
    deadline = start + timeout - _slack(timeout)
    with tempfile.TemporaryDirectory(prefix="kinotamp-greedy-") as tmp:
        plan_file = Path(tmp) / "found_plans" / "sas_plan"  # where kstar-planner's driver puts it
        argv = [
            sys.executable,
            "-B",
            "-m",
            "kstar_planner.driver.main",
            "--build",
            str(_build_dir()),
            "--overall-time-limit",
            f"{_planner_seconds(timeout) + 1}s",
            str(Path(domain_file).resolve()),
            str(Path(problem_file).resolve()),
            *translate,
            "--search",
            GREEDY_SEARCH,
        ]
        try:
            code, out, _, killed = _run_group(argv, tmp, deadline)
        except OSError as exc:
            return TopKResult(TopKStatus.CRASHED, (), (), 0.0, f"cannot start the planner: {exc}")
        text = plan_file.read_text(encoding="utf-8", errors="replace") if plan_file.is_file() else ""
    took = time.monotonic() - start
    # (the driver's own compiled-in goal action, "__extra_goal_operator", is not the problem's)
    actions = tuple(
        a
        for a in (normalise_action(ln) for ln in text.splitlines() if ln.strip().startswith("("))
        if not a.startswith("__")
    )
    if actions:
        return TopKResult(
            TopKStatus.SOLVED, (actions,), (float(len(actions)),), took, "one plan by greedy search"
        )
    if killed:
        return TopKResult(TopKStatus.TIMEOUT, (), (), took, f"{timeout:g} s (greedy search, killed)")
    log = out.decode("utf-8", errors="replace") if isinstance(out, bytes) else str(out)
    if code in _FD_UNSOLVABLE or any(p in log for p in _PROOFS):
        return TopKResult(TopKStatus.UNSOLVABLE, (), (), took, "proved by the greedy search")
    return TopKResult(TopKStatus.CRASHED, (), (), took, f"the greedy search exited with {code} and no plan")


def _end_group(proc: subprocess.Popen) -> None:
    """Kill the planner's process group (the driver and every component it started) and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass  # the group has already gone
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL is not refused
        pass


def _classify(
    query: TopKQuery,
    code: int,
    out: bytes,
    err: bytes,
    plans: tuple[tuple[str, ...], ...],
    costs: tuple[float, ...],
    bad_file: str,
    seconds: float,
) -> TopKResult:
    stdout, stderr = out.decode(errors="replace"), err.decode(errors="replace")
    search_code = _search_exit_code(stdout)
    # A component killed by its CPU-time limit (SIGXCPU, -24) is a timeout too.
    killed_by_limit = re.search(r"exit code: -(24|9)\b", stdout + stderr) is not None
    if (
        "search::time limit" in stdout
        or code in _FD_OUT_OF_TIME
        or code in _FD_PLAN_FOUND_OUT_OF_TIME
        or killed_by_limit
    ):
        note = "" if not bad_file else f"; its plans file {bad_file}"
        return TopKResult(TopKStatus.TIMEOUT, plans, costs, seconds, f"{query.timeout:g} s{note}")
    proved = (
        code in _FD_UNSOLVABLE
        or search_code in _FD_UNSOLVABLE
        or (code == _FD_UNSOLVED_INCOMPLETE and any(p in stdout for p in _PROOFS))
    )
    if proved and not plans:
        return TopKResult(TopKStatus.UNSOLVABLE, (), (), seconds, "proved by K*")
    if code == _FD_SUCCESS:
        if bad_file:
            why = f"exit code 0, but its plans file {bad_file}"
            return TopKResult(TopKStatus.CRASHED, (), (), seconds, why)
        if not plans:
            return TopKResult(
                TopKStatus.CRASHED,
                (),
                (),
                seconds,
                "exit code 0, but it wrote no plans and did not report the problem unsolvable",
            )
        return TopKResult(TopKStatus.SOLVED, plans, costs, seconds)
    if proved:
        return TopKResult(
            TopKStatus.CRASHED,
            (),
            (),
            seconds,
            f"exit code {code} says the problem has no plan, but it wrote {len(plans)} plans",
        )
    tail = _last_lines(stderr.strip() or stdout.strip())
    if code == _FD_UNSOLVED_INCOMPLETE:
        why = "the search stopped without a plan and without a proof that none exists"
        detail = f"exit code {code}: {why}: " + " | ".join(tail)
        return TopKResult(TopKStatus.CRASHED, (), (), seconds, detail)
    return TopKResult(TopKStatus.CRASHED, plans, costs, seconds, f"exit code {code}: " + " | ".join(tail))


def _last_lines(text: str) -> list[str]:
    """What a failed K* run said last: its last three lines, or only the exception of a Python
    traceback (the driver passes the translator's output on as one ``b'...'`` line)."""
    lines = [ln for ln in text.replace("\\n", "\n").splitlines() if ln.strip()]
    if any("Traceback (most recent call last)" in ln for ln in lines):
        errors = [ln.strip().rstrip("'") for ln in lines if re.match(r"\s*\w+(Error|Exception)\b", ln)]
        if errors:
            return [f"the translator raised {errors[-1]}"]
    return lines[-3:]


def _search_exit_code(stdout: str) -> int | None:
    for line in reversed(stdout.splitlines()):
        if line.startswith("search exit code:"):
            try:
                return int(line.split(":", 1)[1])
            except ValueError:
                return None
    return None


def _read_plans(path: Path) -> tuple[tuple[tuple[str, ...], ...], tuple[float, ...], str]:
    """The plans K* wrote, cheapest first, and ``""``; or no plans and what is wrong with the file
    (``"is missing"``, ``"is empty"``, ``"is not valid JSON ..."``, ...)."""
    if not path.is_file():
        return (), (), "is missing"
    raw = path.read_bytes()
    if not raw.strip():
        return (), (), "is empty"
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        return (), (), "is not UTF-8 text"
    except json.JSONDecodeError as exc:
        return (), (), f"is not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg}; truncated?)"
    except RecursionError:
        return (), (), "is not valid JSON (nested too deeply)"
    if not isinstance(data, dict) or not isinstance(data.get("plans"), list):
        return (), (), "has no list of 'plans'"
    plans, costs = [], []
    for i, p in enumerate(data["plans"]):
        actions = p.get("actions") if isinstance(p, dict) else None
        if not isinstance(actions, list) or not all(isinstance(a, str) and a.strip("() ") for a in actions):
            return (), (), f"has a plan {i} without a list of action names"
        cost = p.get("cost", len(actions))
        if isinstance(cost, bool) or not isinstance(cost, (int, float)) or not 0 <= cost < math.inf:
            return (), (), f"has a plan {i} whose cost is {cost!r}"
        plans.append(tuple(normalise_action(a) for a in actions))
        costs.append(float(cost))
    return tuple(plans), tuple(costs), ""
