"""The ``kinotamp`` command line: the one place that prints and exits.

Exit codes (also in ``kinotamp --help`` and the README):

====  =====================================================================
0     success
1     internal error (a bug: please report it with the command line)
2     usage error (unknown option, missing argument)
3     bad input: a PDDL, scene or output path that cannot be used
4     the problem is unsolvable (the planner proved it has no plan)
5     out of time before a plan was found
6     the planner itself failed
7     the search ended without a solution before its time limit (every node
      was tried as often as allowed)
8     the plan failed its replay: re-executed open loop in a fresh simulated
      world it touched something, slipped, knocked an object or missed the goal
130   stopped by SIGINT (Ctrl-C); ``solve`` keeps the search so far in its folder
143   stopped by SIGTERM; likewise
====  =====================================================================

``kinotamp solve`` checks its output folder before any work, writes into a staging folder beside
it and moves the whole run into place at the end (:mod:`kinotamp.run.folder`); during the search
it checkpoints ``tree.json`` and ``stats.json`` there, and a run stopped by a signal is written
out with the status ``interrupted``.
"""

from __future__ import annotations

import argparse
import enum
import json
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kinotamp import __version__
from kinotamp.errors import (
    ConfigError,
    DomainError,
    GuideError,
    KinoTampError,
    KinoTampWarning,
    PDDLError,
    PlanError,
    PlannerCrashError,
    PlannerTimeoutError,
    RobotModelError,
    SceneError,
    UnsolvableError,
)
from kinotamp.fileio import write_text_atomic
from kinotamp.search.replay import ReplayError

if TYPE_CHECKING:
    from kinotamp.bench.executors import Executor

__all__ = ["ExitCode", "main"]


class ExitCode(enum.IntEnum):
    """The exit codes of ``kinotamp`` (see the module text)."""

    OK = 0
    INTERNAL = 1
    USAGE = 2
    BAD_INPUT = 3
    UNSOLVABLE = 4
    TIMEOUT = 5
    PLANNER_FAILED = 6
    NOT_SOLVED = 7
    REPLAY_FAILED = 8
    INTERRUPTED = 130  # SIGINT (128 + 2, as a shell reports it)
    TERMINATED = 143  # SIGTERM (128 + 15)


EXIT_CODES_HELP = """exit codes:
  0  success
  1  internal error (a bug)
  2  usage error
  3  bad input (PDDL, scene or output path)
  4  unsolvable problem
  5  out of time before a plan was found
  6  the planner itself failed
  7  the search ended without a solution before its time limit
  8  the plan failed its replay in a fresh simulated world
  130  stopped by SIGINT (solve writes the search so far, status "interrupted")
  143  stopped by SIGTERM (likewise)
"""

EXAMPLES = """examples:
  kinotamp generate blocksworld --n 6 --seed 0 --out out/bw6
  kinotamp graph out/bw6/domain.pddl out/bw6/problem.pddl -k 30 --json out/bw6/graph.json
  kinotamp solve kitchen --n 2 --seed 1 --workers 1 --out out/k2
  kinotamp generate blocksworld --n 3 --seed 1 --out out/bw3
  kinotamp solve --domain-file out/bw3/domain.pddl --problem-file out/bw3/problem.pddl --workers 1 \
--out out/bw3/solve
"""


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds as a number, got '{text}'") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text}")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative whole number, got '{text}'") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative whole number, got {text}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number of 0 or more, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The ``kinotamp`` argument parser: one subcommand per command, each with its ``func``."""
    parser = argparse.ArgumentParser(
        prog="kinotamp",
        description="Kinodynamic task and motion planning with a hybrid state tree.",
        epilog=EXAMPLES + "\n" + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"kinotamp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in (
        _add_generate,
        _add_graph,
        _add_scene,
        _add_solve,
        _add_domains,
        _add_rerun,
        _add_replay,
        _add_bench,
        _add_robots,
        _add_report,
        _add_render_plan,
    ):
        add(sub)
    return parser


def _subcommand(
    sub: argparse._SubParsersAction,
    name: str,
    func: Callable[[argparse.Namespace], int],
    *,
    help: str,
    description: str,
    epilog: str,
) -> argparse.ArgumentParser:
    """A subcommand whose help ends with ``epilog`` and the exit codes, and that runs ``func``."""
    p = sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=epilog + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=func)
    return p


def _add_domain_argument(p: argparse.ArgumentParser, optional: bool) -> None:
    """The DOMAIN positional, a name of ``kinotamp domains`` (``optional``: may be left out)."""
    from kinotamp.domains import DOMAINS

    kw: dict[str, Any] = {"nargs": "?"} if optional else {}
    p.add_argument(
        "domain", **kw, choices=sorted(DOMAINS), metavar="DOMAIN", help="a domain of 'kinotamp domains'"
    )


def _add_seed(p: argparse.ArgumentParser, what: str) -> None:
    """``--seed`` (a non-negative whole number, default 0); ``what``: the help's first words."""
    p.add_argument("--seed", type=_seed, default=0, help=f"{what} (default 0)")


def _add_run_argument(p: argparse.ArgumentParser) -> None:
    """The DIR positional of the commands that read a finished run."""
    p.add_argument("run", type=Path, metavar="DIR", help="the --out folder of kinotamp solve")


def _add_out_folder(p: argparse.ArgumentParser) -> None:
    """A required ``--out DIR``."""
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")


def _add_vlm_endpoint(p: argparse.ArgumentParser, helped: bool) -> None:
    """``--vlm-base-url`` and ``--vlm-model`` (``helped``: with their help lines)."""
    url = "OpenAI-compatible endpoint (or $KINOTAMP_VLM_BASE_URL)" if helped else None
    model = "model name (or $KINOTAMP_VLM_MODEL)" if helped else None
    p.add_argument("--vlm-base-url", metavar="URL", help=url)
    p.add_argument("--vlm-model", metavar="NAME", help=model)


def _add_generate(sub: argparse._SubParsersAction) -> None:
    """``kinotamp generate``."""
    g = _subcommand(
        sub,
        "generate",
        _cmd_generate,
        help="write a random instance of a shipped domain",
        description="Write DIR/domain.pddl and DIR/problem.pddl for a seeded random instance.",
        epilog="example:\n  kinotamp generate kitchen --n 4 --seed 3 --out out/k4\n\n",
    )
    _add_domain_argument(g, optional=False)
    g.add_argument(
        "--n", type=_positive_int, required=True, help="the instance's size (blocks, foods to cook, boxes)"
    )
    _add_seed(g, "random seed")
    _add_out_folder(g)


def _add_graph(sub: argparse._SubParsersAction) -> None:
    """``kinotamp graph``."""
    gr = _subcommand(
        sub,
        "graph",
        _cmd_graph,
        help="top-k plans merged into the discrete state graph",
        description="Run K* for the top-k plans and merge them into the discrete state graph.",
        epilog="example:\n"
        "  kinotamp graph domain.pddl problem.pddl -k 30 --json graph.json --dot graph.dot\n\n",
    )
    gr.add_argument("domain_file", type=Path, metavar="DOMAIN_FILE")
    gr.add_argument("problem_file", type=Path, metavar="PROBLEM_FILE")
    gr.add_argument("-k", type=_positive_int, default=30, help="number of plans (default 30)")
    gr.add_argument(
        "--timeout",
        type=_positive_float,
        default=60.0,
        metavar="S",
        help="planner time limit in seconds (default 60)",
    )
    gr.add_argument("--json", type=Path, metavar="FILE", help="write the graph as JSON")
    gr.add_argument("--dot", type=Path, metavar="FILE", help="write the graph as Graphviz DOT")


def _add_scene(sub: argparse._SubParsersAction) -> None:
    """``kinotamp scene``."""
    sc = _subcommand(
        sub,
        "scene",
        _cmd_scene,
        help="build and render a simulated scene",
        description="Write DIR/scene.json, DIR/domain.pddl, DIR/problem.pddl, the four views "
        "DIR/views/{front,top,left,right}.png and their composite DIR/views.png.",
        epilog="examples:\n  kinotamp scene kitchen --n 3 --seed 0 --out out/k3\n"
        "  kinotamp scene --scene out/k3/scene.json --problem out/k3/problem.pddl --out out/k3b\n"
        "  kinotamp scene --scene my/scene.json --problem my/problem.pddl --domain-dir my --out out/my\n\n",
    )
    _add_domain_argument(sc, optional=True)
    sc.add_argument("--n", type=_positive_int, help="the instance's size")
    _add_seed(sc, "random seed")
    sc.add_argument(
        "--scene", type=Path, metavar="FILE", help="a scene.json to render instead of a generated one"
    )
    sc.add_argument(
        "--problem", type=Path, metavar="FILE", help="the problem the scene belongs to (with --scene)"
    )
    sc.add_argument(
        "--domain-file",
        type=Path,
        metavar="FILE",
        help="its domain (default: the shipped one named by the scene)",
    )
    sc.add_argument(
        "--domain-dir",
        type=Path,
        metavar="DIR",
        help="its domain folder (domain.pddl and binding.toml), instead of the scene's 'domain'",
    )
    sc.add_argument("--width", type=_positive_int, default=320)
    sc.add_argument("--height", type=_positive_int, default=240)
    _add_out_folder(sc)


def _add_solve(sub: argparse._SubParsersAction) -> None:
    """``kinotamp solve``: the problem, the search, the model endpoint and the output options."""
    so = _subcommand(
        sub,
        "solve",
        _cmd_solve,
        help="plan a problem end to end in simulation",
        description="Plan with the hybrid state tree: K* top-k plans, the state graph, and every action "
        "refined (grasp/placement sampling, IK, RRT-Connect, timing) and executed in MuJoCo. Writes "
        "DIR/solution.json (actions, continuous parameters, timed joint trajectories, gripper commands), "
        "DIR/tree.json, DIR/stats.json, DIR/final.png and DIR/final/*.png, and the inputs (domain.pddl, "
        "problem.pddl, scene.json). With only a DOMAIN it solves a small default instance.",
        epilog="examples:\n  kinotamp solve blocksworld\n"
        "  kinotamp solve kitchen --n 3 --seed 2 --guide bfs --out out/k3\n"
        "  kinotamp solve --domain-file d.pddl --problem-file p.pddl --scene scene.json --out out/mine\n\n",
    )
    _add_problem_options(so)
    _add_search_options(so)
    _add_vlm_endpoint(so, helped=True)
    so.add_argument("--vlm-cache", type=Path, metavar="DIR", help="cache model requests and answers here")
    so.add_argument("--vlm-replay", action="store_true", help="answer only from the cache")
    _add_output_options(so)


def _add_problem_options(so: argparse.ArgumentParser) -> None:
    """What ``solve`` plans: a DOMAIN's instance, a domain folder, or PDDL files and a scene."""
    _add_domain_argument(so, optional=True)
    so.add_argument("--n", type=_positive_int, help="the instance's size (default: the domain's default_n)")
    _add_seed(so, "instance and planner seed")
    so.add_argument(
        "--domain-dir",
        type=Path,
        metavar="DIR",
        help="your own domain folder: domain.pddl and binding.toml (with --problem-file, or alone for "
        "its generator's default instance)",
    )
    so.add_argument(
        "--domain-file", type=Path, metavar="FILE", help="your own PDDL domain (with --problem-file)"
    )
    so.add_argument("--problem-file", type=Path, metavar="FILE", help="your own problem")
    so.add_argument(
        "--scene", type=Path, metavar="FILE", help="its scene.json (default: laid out from the problem)"
    )


def _add_search_options(so: argparse.ArgumentParser) -> None:
    """The planner options of ``solve`` (each overrides ``--config``, itself one of them)."""
    from kinotamp.config import guide_names

    so.add_argument(
        "--guide",
        choices=guide_names(),
        help="successor/backtrack guide: heuristic (default), bfs, vlm, or an installed one",
    )
    so.add_argument("--timeout", type=_positive_float, metavar="S", help="search time limit (default 600)")
    so.add_argument(
        "--workers",
        type=_nonneg_int,
        metavar="N",
        help="refinement processes (default: one per core; 1: none)",
    )
    so.add_argument("-k", type=_positive_int, help="top-k plans (default 30)")
    so.add_argument(
        "--retries", type=_nonneg_int, metavar="K", help="retries at a node before backtracking (default 5)"
    )
    so.add_argument(
        "--expansion",
        choices=("auto", "all", "lazy"),
        help="refine every candidate action of a node (all, as the paper) or the nearest-to-goal "
        "ones first (lazy); default auto: lazy with the heuristic guide, all otherwise",
    )
    so.add_argument(
        "--config", type=Path, metavar="FILE", help="a TOML planner configuration (options override it)"
    )


def _add_output_options(so: argparse.ArgumentParser) -> None:
    """Where ``solve`` writes and what else it makes (report, recording, replay)."""
    so.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/solve-DOMAIN-nN-sS)")
    so.add_argument("--quiet", action="store_true", help="no progress lines")
    so.add_argument("--report", action="store_true", help="also write DIR/report.html and DIR/plan.mp4")
    so.add_argument(
        "--rerun",
        action="store_true",
        help="also write DIR/run.rrd, a Rerun recording (open with 'rerun DIR/run.rrd')",
    )
    so.add_argument(
        "--no-replay",
        action="store_true",
        help="skip the replay of the plan in a fresh world (by default a solved plan is replayed and "
        "only counts when the replay passes)",
    )


def _add_domains(sub: argparse._SubParsersAction) -> None:
    """``kinotamp domains``."""
    _subcommand(
        sub,
        "domains",
        _cmd_domains,
        help="list the available domains: NAME  ROBOT  summary",
        description="One line per domain kinotamp can solve by name: the shipped ones and those installed "
        "packages add (entry point group kinotamp.domains). A domain of your own is a folder with "
        "domain.pddl and binding.toml: kinotamp solve --domain-dir DIR.",
        epilog="example:\n  kinotamp domains\n\n",
    )


def _add_rerun(sub: argparse._SubParsersAction) -> None:
    """``kinotamp rerun``."""
    rr_ = _subcommand(
        sub,
        "rerun",
        _cmd_rerun,
        help="write a Rerun recording of a finished run",
        description="Write DIR/run.rrd: the robot's and objects' meshes and poses over the continuous replay "
        "of the plan (timeline robot_time), the executed and planned joint trajectories, the hybrid tree and "
        "the state graph as graph views, every node's camera views (timeline node) and every refinement "
        "attempt with its sampled pose and violation (timeline attempt). Open it with 'rerun DIR/run.rrd' or "
        "in Rerun's web viewer.",
        epilog="example:\n  kinotamp rerun out/example && rerun out/example/run.rrd\n\n",
    )
    _add_run_argument(rr_)
    rr_.add_argument(
        "--no-views", action="store_true", help="leave out the nodes' camera views (a smaller file)"
    )


def _add_replay(sub: argparse._SubParsersAction) -> None:
    """``kinotamp replay``."""
    rl = _subcommand(
        sub,
        "replay",
        _cmd_replay,
        help="re-execute a run's plan open loop in a fresh simulated world: the simulator as the judge",
        description="Build a fresh world from DIR/scene.json and re-execute DIR/solution.json open loop from "
        "the initial state (the arm's servos from the timed joint samples, the fingers from each segment's "
        "opening), watching every physics step for unplanned contacts, slip, knocked objects and tracking "
        "errors; check each action's symbolic effect, let the final scene settle for 1 s and check the goal. "
        "One line per action and a verdict; exit 0 only when the goal holds and nothing was violated. With "
        "--perturb, replay TRIALS times under random perturbations and report the fraction that still reach "
        "the goal.",
        epilog="examples:\n  kinotamp replay out/example\n"
        "  kinotamp replay out/example --perturb friction=0.2,mass=0.3,pose=0.002 --trials 20 --seed 0\n\n",
    )
    _add_run_argument(rl)
    rl.add_argument(
        "--perturb",
        metavar="SPEC",
        nargs="?",
        const="friction=0.2,mass=0.3,pose=0.002",
        help="relative friction and mass spreads and the start-position shift in metres "
        "(default when given alone: friction=0.2,mass=0.3,pose=0.002)",
    )
    rl.add_argument("--trials", type=_positive_int, default=20, help="perturbed replays (default 20)")
    _add_seed(rl, "seed of the perturbations")
    rl.add_argument("--json", type=Path, metavar="FILE", help="write the verdict as JSON")


def _add_bench(sub: argparse._SubParsersAction) -> None:
    """``kinotamp bench`` and ``kinotamp bench report CSV``."""
    be = _subcommand(
        sub,
        "bench",
        _cmd_bench,
        help="run the paper's benchmark protocol, or report on its results",
        description="Run domains x n x instances x methods, one process per run with a hard time limit, in "
        "parallel (local processes, or Ray tasks with --executor ray); append one row per run to "
        "DIR/results.csv (rows already there are not run again; each with the commit, the configuration's "
        "hash and the versions) and keep each run's folder under DIR/runs/DOMAIN/INSTANCE/METHOD, then write "
        "DIR/table.md (laid out like the paper's Table I, the paper's numbers beside ours) and DIR/plot.png. "
        "'kinotamp bench report CSV' writes the table and the plot for an existing results file.",
        epilog="examples:\n"
        "  kinotamp bench --domain blocksworld --n 3 --instances 2 --methods ours --out out/bench\n"
        "  kinotamp bench --domain blocksworld --n 3 --instances 2 --executor ray --jobs 2 "
        "--out out/bench-ray\n"
        "  kinotamp bench report out/bench/results.csv --out out/bench\n\n",
    )
    be.add_argument("words", nargs="*", metavar="report CSV", help="'report' and a results.csv to report on")
    _add_bench_instance_options(be)
    _add_bench_run_options(be)
    _add_vlm_endpoint(be, helped=False)
    be.add_argument(
        "--paper", type=Path, metavar="CSV", help="the paper's table1.csv (default: beside the instances)"
    )
    be.add_argument("--out", type=Path, default=Path("out/bench"), metavar="DIR")


def _add_bench_instance_options(be: argparse.ArgumentParser) -> None:
    """Which trials ``bench`` runs: domains, sizes, instances, the paper's set or generated ones."""
    from kinotamp.domains import DOMAINS

    be.add_argument(
        "--domain",
        nargs="+",
        choices=[*sorted(DOMAINS), "all", "both"],
        default=["all"],
        metavar="DOMAIN",
        help="domains of 'kinotamp domains' (default all: with --set paper the domains with trials "
        "in the instances folder, with --set generated every domain with a generator)",
    )
    be.add_argument(
        "--n", type=_positive_int, nargs="+", default=[3, 4, 5, 6], help="sizes (default 3 4 5 6)"
    )
    be.add_argument("--instances", type=_positive_int, default=10, help="instances per n (default 10)")
    be.add_argument(
        "--set",
        dest="instance_set",
        choices=("paper", "generated"),
        default="paper",
        help="the paper's own trials (default) or seeded fresh instances",
    )
    be.add_argument(
        "--seed-start",
        type=_seed,
        default=0,
        metavar="S",
        help="with --set generated: instance seeds S..S+instances-1 (default 0)",
    )
    be.add_argument(
        "--instances-dir", type=Path, metavar="DIR", help="where the paper's converted trials are"
    )
    be.add_argument(
        "--extra-distractors",
        type=_nonneg_int,
        default=0,
        metavar="K",
        help="with --set generated: K more distractors, for a domain with a clutter hook",
    )


def _add_bench_run_options(be: argparse.ArgumentParser) -> None:
    """How ``bench`` runs them: methods, time limit, executor, robustness replays."""
    from kinotamp.bench.methods import METHODS

    be.add_argument(
        "--methods",
        default="ours,ours-bfs,sequencing-first",
        help=f"comma-separated: {', '.join(METHODS)}",
    )
    be.add_argument(
        "--timeout", type=_positive_float, default=600.0, metavar="S", help="per run (default 600)"
    )
    be.add_argument(
        "--jobs",
        type=_positive_int,
        help="runs in parallel (default: one per core; with --executor ray --address: the cluster's CPUs)",
    )
    be.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local: processes on this machine (default); ray: Ray tasks, one worker process "
        "each, on a local Ray runtime or the cluster at --address "
        "(needs pip install -e '.[ray]')",
    )
    be.add_argument(
        "--address",
        metavar="ADDR",
        help="with --executor ray: a running cluster's head, HOST:PORT (of 'ray start --head'), "
        "ray://HOST:PORT or auto (default: start a local Ray runtime for the sweep)",
    )
    be.add_argument(
        "--robustness",
        type=_nonneg_int,
        default=0,
        metavar="N",
        help="replay every solved plan N more times under random perturbations and record the "
        "fraction that reach the goal (default 0: none)",
    )
    be.add_argument(
        "--perturb",
        default="friction=0.2,mass=0.3,pose=0.002",
        metavar="SPEC",
        help="the perturbations of --robustness (default friction=0.2,mass=0.3,pose=0.002)",
    )


def _add_robots(sub: argparse._SubParsersAction) -> None:
    """``kinotamp robots``."""
    _subcommand(
        sub,
        "robots",
        _cmd_robots,
        help="list the robots a scene can name",
        description="One line per robot, shipped or installed (entry-point group kinotamp.robots): "
        "NAME  SOURCE  summary. A scene's robot may also be the path of a robot file (.toml).",
        epilog="example:\n  kinotamp robots\n\n",
    )


def _add_report(sub: argparse._SubParsersAction) -> None:
    """``kinotamp report``."""
    rp = _subcommand(
        sub,
        "report",
        _cmd_report,
        help="write report.html for a finished solve run",
        description="Write DIR/report.html, one self-contained page (images embedded, no network): the "
        "problem, the state graph with the path taken, the hybrid tree (every node's views, edges coloured "
        "by outcome, details on click, search), the plan with per-action timings and the stats.",
        epilog="example:\n  kinotamp report out/k2\n\n",
    )
    _add_run_argument(rp)


def _add_render_plan(sub: argparse._SubParsersAction) -> None:
    """``kinotamp render-plan``."""
    rv = _subcommand(
        sub,
        "render-plan",
        _cmd_render_plan,
        help="replay a finished solve run's plan as a video",
        description="Replay the executed plan in the simulator from one camera at real time and write "
        "DIR/plan.mp4 (DIR/plan.gif where no video encoder is installed).",
        epilog="example:\n  kinotamp render-plan out/k2 --camera front --fps 25\n\n",
    )
    _add_run_argument(rv)
    rv.add_argument("--camera", default="front", help="front, top, left or right (default front)")
    rv.add_argument(
        "--fps", type=_positive_float, default=25.0, help="frames per second of robot time (default 25)"
    )


def _write_text(path: Path, text: str) -> None:
    """Write all or nothing; a path that cannot be written is bad input."""
    if path.exists() and path.is_dir():
        raise _BadOutput(f"{path}: is a directory, expected a file path")
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise _BadOutput(f"{path}: cannot write: {exc.strerror}") from None


class _BadOutput(KinoTampError):
    pass


def _cmd_generate(args: argparse.Namespace) -> int:
    from kinotamp.domains import get_domain

    spec = get_domain(args.domain)
    if args.out.exists() and not args.out.is_dir():
        raise _BadOutput(f"{args.out}: exists and is not a folder")
    inst = spec.generate(args.n, args.seed)
    _write_text(args.out / "domain.pddl", spec.domain_text())
    _write_text(args.out / "problem.pddl", inst.to_pddl())
    print(f"wrote {args.out / 'domain.pddl'} and {args.out / 'problem.pddl'} ({inst.name})")
    return ExitCode.OK


def _cmd_graph(args: argparse.Namespace) -> int:
    from kinotamp.symbolic import load_task, plan_state_graph

    start = time.perf_counter()
    task = load_task(args.domain_file, args.problem_file)
    result = plan_state_graph(task, k=args.k, timeout=args.timeout)
    graph = result.graph
    seconds = time.perf_counter() - start
    if args.json:
        _write_text(args.json, graph.to_json())
    if args.dot:
        _write_text(args.dot, graph.to_dot())
    shortest = min(len(p) for p in graph.plans)
    note = " (time limit reached, partial)" if result.topk.status.value == "timeout" else ""
    print(f"problem     {task.name} ({len(task.actions)} ground actions)")
    print(
        f"plans       {len(graph.plans)} of k={args.k}{note}, lengths "
        f"{shortest}..{max(len(p) for p in graph.plans)}"
    )
    print(f"nodes       {len(graph)}")
    print(f"edges       {len(graph.edges)}")
    print(f"goal nodes  {len(graph.goal_nodes)}")
    print(f"init dist   {graph.distance[graph.init]}")
    print(f"seconds     {seconds:.2f} (planner {result.topk.seconds:.2f})")
    for path in (args.json, args.dot):
        if path:
            print(f"wrote       {path}")
    return ExitCode.OK


def _given_scene(args: argparse.Namespace):
    """``scene --scene FILE --problem FILE [--domain-dir DIR | --domain-file FILE]``: the scene,
    checked against its problem, and the domain and problem texts to write beside it."""
    from kinotamp.domains import DomainSpec, get_domain, load_domain_dir
    from kinotamp.domains.registry import check_scene_against
    from kinotamp.symbolic.pddl import load_task
    from kinotamp.world import load_scene

    if args.domain or args.n:
        raise _BadOutput("give either DOMAIN --n N or --scene FILE --problem FILE, not both")
    if args.problem is None:
        raise _BadOutput("--scene needs --problem FILE (the problem the scene belongs to)")
    if args.domain_dir is not None and args.domain_file is not None:
        raise _BadOutput("give --domain-dir DIR or --domain-file FILE, not both")
    scene = load_scene(args.scene)
    spec: DomainSpec | None = None
    if args.domain_dir is not None:
        spec = load_domain_dir(args.domain_dir)
        scene = spec.stamp(scene)
    else:
        spec = get_domain(scene.domain) if scene.domain else None
    domain_file = args.domain_file
    if domain_file is None:
        if spec is None:
            raise _BadOutput(f"{args.scene}: the scene names no domain; give --domain-dir or --domain-file")
        domain_file = Path(spec.binding.pddl_file)
    task = load_task(domain_file, args.problem)
    check_scene_against(scene, task, spec)
    return scene, domain_file.read_text(encoding="utf-8"), args.problem.read_text(encoding="utf-8")


def _cmd_scene(args: argparse.Namespace) -> int:
    from kinotamp.domains import get_domain
    from kinotamp.domains.registry import build_scene_for
    from kinotamp.world import build_world
    from kinotamp.world.render import VIEWS, Renderer, composite, save_png

    if args.out.exists() and not args.out.is_dir():
        raise _BadOutput(f"{args.out}: exists and is not a folder")
    if args.scene is not None:
        scene, domain_text, problem_text = _given_scene(args)
    else:
        if args.domain is None or args.n is None:
            raise _BadOutput("give DOMAIN --n N, or --scene FILE --problem FILE")
        spec = get_domain(args.domain)
        inst = spec.generate(args.n, args.seed)
        scene = build_scene_for(spec, inst)
        domain_text, problem_text = spec.domain_text(), inst.to_pddl()
    world = build_world(scene)
    with Renderer(world, args.width, args.height) as r:
        views = r.views()
    args.out.mkdir(parents=True, exist_ok=True)
    for name in VIEWS:
        save_png(views[name], args.out / "views" / f"{name}.png")
    save_png(composite(views), args.out / "views.png")
    _write_text(args.out / "domain.pddl", domain_text)
    _write_text(args.out / "problem.pddl", problem_text)
    _write_text(args.out / "scene.json", scene.to_json())
    print(
        f"scene       {scene.domain or 'custom'}: {len(scene.objects)} objects, {len(scene.fixtures)} "
        f"fixtures, robot {scene.robot}"
    )
    print(f"wrote       {args.out / 'scene.json'}, {args.out / 'views.png'} and {args.out / 'views'}/")
    return ExitCode.OK


def _solve_config(args: argparse.Namespace):
    import dataclasses

    from kinotamp.config import PlannerConfig

    cfg = PlannerConfig.from_toml(args.config) if args.config else PlannerConfig()
    over = {"seed": args.seed}
    for opt, field in (
        ("guide", "guide"),
        ("timeout", "timeout"),
        ("workers", "workers"),
        ("k", "k"),
        ("retries", "retries"),
        ("expansion", "expansion"),
    ):
        if getattr(args, opt) is not None:
            over[field] = getattr(args, opt)
    vlm = {}
    if args.vlm_base_url:
        vlm["base_url"] = args.vlm_base_url
    if args.vlm_model:
        vlm["model"] = args.vlm_model
    if args.vlm_cache:
        vlm["cache_dir"] = str(args.vlm_cache)
    if args.vlm_replay:
        vlm["replay_only"] = True
    if vlm:
        over["vlm"] = dataclasses.replace(cfg.vlm, **vlm)
    return dataclasses.replace(cfg, **over)


class _StopOnSignals:
    """While active, SIGINT and SIGTERM raise :class:`~kinotamp.search.solution.Interrupted` in
    the main thread (the planner then stops and returns its tree). Only the first signal raises:
    later ones are noted and ignored while the partial run is written, unless the writing takes
    more than ``_SECOND_SIGNAL_S`` seconds.

    The signal is also recorded (``requested``, and :data:`_SIGNALLED` for :func:`main`): an
    exception raised by a handler inside compiled code can be swallowed there or come out as
    another error, so the planner polls ``requested`` and an error after a signal is the stop."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._first = 0.0
        self._old: dict = {}

    def requested(self) -> bool:
        """Whether a signal has come."""
        return self.signum is not None

    def _handler(self, signum, frame) -> None:
        from kinotamp.search.solution import Interrupted

        now = time.monotonic()
        if self.signum is None:
            self.signum, self._first = signum, now
            _SIGNALLED[:] = [signum]
            raise Interrupted(signum)
        if now - self._first > _SECOND_SIGNAL_S:
            raise Interrupted(signum)

    def __enter__(self) -> _StopOnSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if (
                    signal.getsignal(sig) is not signal.SIG_IGN
                ):  # e.g. SIGINT of a background job stays ignored
                    self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    @property
    def name(self) -> str:
        import signal

        return signal.Signals(self.signum).name if self.signum is not None else "SIGINT"

    @property
    def exit_code(self) -> ExitCode:
        import signal

        return ExitCode.TERMINATED if self.signum == signal.SIGTERM else ExitCode.INTERRUPTED


_SECOND_SIGNAL_S = 10.0
_SIGNALLED: list[int] = []  # the signal a _StopOnSignals has stopped this process with, if any


def _cmd_solve(args: argparse.Namespace) -> int:
    from kinotamp.run.folder import RunFolder
    from kinotamp.run.solve import replay_run, resolve_source, write_extras, write_manifest, write_results

    source = resolve_source(
        args.domain, args.n, args.seed, args.domain_dir, args.domain_file, args.problem_file, args.scene
    )
    config = _solve_config(args)
    with tempfile.TemporaryDirectory(prefix="kinotamp-") as tmp:
        default_out = source.default_out()
        folder = RunFolder(args.out or default_out)  # checked (and its staging folder made) before any work
        with folder, _StopOnSignals() as stop:
            dom, prob, scene = source.materialise(tmp, config.seed)
            write_manifest(folder, getattr(args, "argv", sys.argv), config)
            start = time.perf_counter()
            sol = _search(folder, stop, dom, prob, scene, config, args.quiet)
            if sol is None:
                return stop.exit_code
            seconds = time.perf_counter() - start
            interrupted = sol.status.value == "interrupted"
            why = write_results(folder, sol, dom, prob, stop.name if interrupted else None)
            _print_solve_summary(sol, seconds, why)
            wrote = (
                f"wrote       {folder.path}/solution.json, tree.json, stats.json, graph.json, manifest.json"
            )
            if interrupted:
                folder.commit()
                print(wrote)
                print(
                    f"kinotamp: stopped by {stop.name}; the search so far is in {folder.path}",
                    file=sys.stderr,
                )
                return stop.exit_code
            replayed = None
            if sol.solved and not args.no_replay:
                replayed = replay_run(folder, video=args.report, recording=args.rerun)
                _print_replay_line(replayed.result)
            made = write_extras(folder, args.report, args.rerun, replayed, _report_progress(args.quiet))
            folder.commit()
        print(wrote + ", final.png" + (", replay.json" if replayed is not None else ""))
        if made:
            print(f"wrote       {' and '.join(str(folder.path / m.name) for m in made)}")
    if replayed is not None and not replayed.result.ok:
        return ExitCode.REPLAY_FAILED
    if sol.solved:
        return ExitCode.OK
    return ExitCode.TIMEOUT if sol.status.value == "timeout" else ExitCode.NOT_SOLVED


def _search(
    folder: Any, stop: _StopOnSignals, dom: Path, prob: Path, scene: Any, config: Any, quiet: bool
) -> Any:
    """Run the search, checkpointing into ``folder``; None (the folder discarded, a note on
    stderr) when a signal stopped it before the search began."""
    from kinotamp.search.planner import solve

    def checkpoint(tree: Any, stats: Any) -> None:
        doc = {"status": "running", **stats.to_dict()}
        folder.checkpoint(tree.to_json(), json.dumps(doc, indent=1))

    try:
        return solve(
            dom,
            prob,
            scene=scene,
            config=config,
            progress=_search_progress(quiet),
            checkpoint=checkpoint,
            stop_requested=stop.requested,
        )
    except (KeyboardInterrupt, Exception) as exc:
        # a signal before the search began, or one that came out of a library as another error
        if not isinstance(exc, KeyboardInterrupt) and not stop.requested():
            raise
        folder.discard()  # the folder keeps what it held
        print(
            f"kinotamp: stopped by {stop.name} before the search began; nothing written to {folder.path}",
            file=sys.stderr,
        )
        return None


def _search_progress(quiet: bool) -> Callable[[Any], None]:
    """The search's progress: one line on stderr per report, unless quiet."""

    def progress(p: Any) -> None:
        if not quiet:
            dist = "?" if p.distance is None else p.distance
            print(
                f"[{p.elapsed:6.1f} s] nodes {p.nodes:4d}  depth {p.depth:3d}  to goal {dist:>3}  "
                f"backtracks {p.backtracks:3d}  {p.message}",
                file=sys.stderr,
                flush=True,
            )

    return progress


def _report_progress(quiet: bool) -> Callable[[int, int], None]:
    """The report's rendering progress: every 25th node and the last on stderr, unless quiet."""

    def progress(done: int, total: int) -> None:
        if not quiet and (done == total or done % 25 == 0):
            print(f"report      rendered {done}/{total} nodes", file=sys.stderr, flush=True)

    return progress


def _print_solve_summary(sol: Any, seconds: float, why: dict | None) -> None:
    """The lines ``solve`` prints about a finished search: problem, status, plan, search, time."""
    from kinotamp.search.explain import explanation_lines

    st = sol.stats
    missing = "" if sol.solved else f" (goal atoms missing: {' '.join(sol.goal_missing)})"
    print(f"problem     {sol.task.name} ({sol.scene.robot}, {len(sol.scene.objects)} objects)")
    print(f"status      {sol.status.value}" + missing)
    robot_s = sum(s.refinement.sim_seconds for s in sol.steps)
    print(f"plan        {len(sol.steps)} actions, {robot_s:.1f} s of robot motion")
    print(
        f"search      {st.nodes} nodes, {st.refinements} refinements ({st.feasible_refinements} "
        f"feasible), {st.retries} retries, {st.backtracks} backtracks"
    )
    if st.replans or st.graph_extensions:
        print(
            f"symbolic    {st.plans} plans from the start, {st.replans} replanning calls, "
            f"{len(st.graph_extensions)} graph extensions ({st.graph_nodes} states)"
        )
    bad = ", ".join(f"{k} {v}" for k, v in st.violations.items() if v) or "none"
    print(f"violations  {bad}")
    print(
        f"seconds     {seconds:.1f} (simulation {st.stages['simulation']:.1f}, motion planning "
        f"{st.stages['motion_planning']:.1f}, symbolic {st.stages['symbolic']:.1f})"
    )
    if why is not None:
        for i, line in enumerate(explanation_lines(why)):
            print(f"{'why' if i == 0 else '':<12}{line}")


def _print_replay_line(res: Any) -> None:
    """The ``replay`` line of ``solve``: ok or FAILED, actions, robot time, the violation."""
    v = res.violation
    print(
        f"replay      {'ok' if res.ok else 'FAILED'}: {len(res.actions)} actions, "
        f"{res.sim_seconds:.1f} s of robot time in a fresh world" + ("" if v is None else f"; {v}")
    )


def _cmd_rerun(args: argparse.Namespace) -> int:
    from kinotamp.viz.recording import write_recording

    def progress(msg: str) -> None:
        print(f"rerun       {msg}", file=sys.stderr, flush=True)

    print(f"wrote       {write_recording(args.run, views=not args.no_views, progress=progress)}")
    return ExitCode.OK


def _cmd_replay(args: argparse.Namespace) -> int:
    from kinotamp.search.replay import Perturbation, load_run, replay, robustness

    perturb = Perturbation.parse(args.perturb) if args.perturb else None
    files = load_run(args.run)
    res = replay(files.scene, files.task, files.solution)
    for a in res.actions:
        mark = "ok" if a.ok else "FAILED"
        print(
            f"{a.index + 1:3d}  {a.action:<32s} {mark:6s} {a.sim_seconds:5.2f} s"
            + ("" if a.ok else f"  {a.violation}")
        )
    if res.completed:
        print(f"settle      {'ok' if res.settle is None else res.settle}")
        print(f"goal        {'holds' if not res.goal_missing else 'missing ' + ' '.join(res.goal_missing)}")
    verdict = "PASSED" if res.ok else "FAILED"
    print(
        f"verdict     {verdict}: {len(res.actions)} of {len(files.solution['actions'])} actions, "
        f"{res.sim_seconds:.1f} s of robot time"
    )
    doc = {"replay": res.to_dict()}
    if perturb is not None:

        def progress(k: int, r) -> None:
            print(
                f"perturbed   {k}/{args.trials} {'goal' if r.goal_reached else 'missed'}",
                file=sys.stderr,
                flush=True,
            )

        rob = robustness(files.scene, files.task, files.solution, perturb, args.trials, args.seed, progress)
        causes = ", ".join(f"{k} {v}" for k, v in sorted(rob.failures.items())) or "none"
        print(
            f"robustness  {rob.goal_reached}/{rob.trials} reach the goal ({rob.fraction:.0%}) under "
            f"{perturb}, "
            f"seed {args.seed}; {rob.clean} with no violation; first violations: {causes}"
        )
        doc["robustness"] = rob.to_dict()
    if args.json:
        _write_text(args.json, json.dumps(doc, indent=1))
    return ExitCode.OK if res.ok else ExitCode.REPLAY_FAILED


def _bench_report(csv_path: Path, out: Path, paper_csv: Path | None) -> tuple[Path, Path]:
    from kinotamp.bench.report import markdown_table, plot, read_paper, read_rows

    if not csv_path.is_file():
        raise _BadOutput(f"{csv_path}: no such results file")
    rows = read_rows(csv_path)
    if not rows:
        raise _BadOutput(f"{csv_path}: has no rows yet")
    paper = read_paper(paper_csv) if paper_csv and paper_csv.is_file() else None
    out.mkdir(parents=True, exist_ok=True)
    _write_text(out / "table.md", markdown_table(rows, paper))
    return out / "table.md", plot(rows, out / "plot.png", paper)


def _bench_domains(args: argparse.Namespace) -> list[str]:
    """The domains a benchmark runs: those named, or for 'all' (and the older 'both') the domains
    with trials in the instances folder (--set paper) or with a generator (--set generated)."""
    from kinotamp.bench.runner import default_instances_dir
    from kinotamp.domains import DOMAINS

    out: list[str] = []
    for d in args.domain:
        if d in ("all", "both"):
            if args.instance_set == "paper":
                root = args.instances_dir or default_instances_dir()
                names = sorted(p.parent.name for p in Path(root).glob("*/index.json"))
            else:
                names = sorted(n for n, s in DOMAINS.items() if s.binding.hook("generator") is not None)
            out += [n for n in names if n not in out]
        elif d not in out:
            out.append(d)
    return out


def _cmd_domains(args: argparse.Namespace) -> int:
    from kinotamp.domains import catalogue

    rows = [
        (n, s.robot, s.summary + ("" if s.origin == "shipped" else f" [{s.origin}]"))
        for n, s in sorted(catalogue().items())
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, robot, summary in rows:
        print(f"{name:<{w0}}  {robot:<{w1}}  {summary}")
    return ExitCode.OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from kinotamp.bench.runner import RunSpec, check_results_file, default_instances_dir, run_benchmark
    from kinotamp.search.replay import Perturbation

    paper_csv = args.paper or (args.instances_dir or default_instances_dir()) / "table1.csv"
    if args.words:
        if len(args.words) != 2 or args.words[0] != "report":
            raise _BadOutput(f"expected 'kinotamp bench report RESULTS.csv', got '{' '.join(args.words)}'")
        table, png = _bench_report(Path(args.words[1]), args.out, paper_csv)
        print(table.read_text(), end="")
        print(f"wrote       {table} and {png}")
        return ExitCode.OK
    methods, vlm = _bench_methods(args)
    instances = _bench_instances(args, _bench_domains(args))
    Perturbation.parse(args.perturb)  # refused here, before any run, if malformed
    specs = [RunSpec(i, m, args.timeout, args.robustness, args.perturb) for i in instances for m in methods]
    csv_path = args.out / "results.csv"
    check_results_file(csv_path)  # before any cluster is started or reached
    if args.address and args.executor != "ray":
        raise _BadOutput("--address goes with --executor ray")
    t0 = time.perf_counter()
    executor, where = _bench_executor(args)
    print(
        f"benchmark   {len(specs)} runs ({len(instances)} instances x {len(methods)} methods), "
        f"{executor.slots} at a time on {where}, timeout {args.timeout:g} s -> {csv_path}",
        file=sys.stderr,
    )
    t1 = time.perf_counter()
    try:
        with _StopOnSignals():  # SIGINT and SIGTERM end every run going on (rows written so far are kept)
            ran, skipped = run_benchmark(specs, csv_path, executor.slots, vlm, _bench_progress, executor)
    finally:
        t2 = time.perf_counter()
        executor.close()
    wall = time.perf_counter() - t0
    table, png = _bench_report(csv_path, args.out, paper_csv)
    print(table.read_text(), end="")
    print(f"runs        {ran} run now, {skipped} already in {csv_path}")
    print(
        f"wall        {wall:.1f} s on {where}: {t2 - t1:.1f} s running trials, "
        f"{wall - (t2 - t1):.1f} s starting and stopping the executor"
    )
    print(f"wrote       {csv_path}, {table}, {png} and {args.out / 'runs'}/")
    return ExitCode.OK


def _bench_methods(args: argparse.Namespace) -> tuple[list[str], dict[str, str]]:
    """The methods to run (those needing a model endpoint left out, with a note, when none is
    set) and the endpoint options."""
    from kinotamp.bench.methods import METHODS, endpoint_missing, needs_endpoint
    from kinotamp.config import VLMConfig

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise _BadOutput(f"unknown method '{bad[0]}'; valid: {', '.join(METHODS)}")
    vlm = {k: v for k, v in (("base_url", args.vlm_base_url), ("model", args.vlm_model)) if v}
    missing = endpoint_missing(VLMConfig(**vlm))
    for m in [m for m in methods if needs_endpoint(m)]:
        if missing:
            print(f"kinotamp: skipping {m}: {missing}", file=sys.stderr)
            methods.remove(m)
    if not methods:
        raise _BadOutput("no method left to run")
    return methods, vlm


def _bench_instances(args: argparse.Namespace, domains: list[str]) -> list:
    """The instances of every domain: the paper's trials, or generated ones (each domain at the
    sizes it has, for 'all')."""
    from kinotamp.bench.runner import generated_instances, paper_instances
    from kinotamp.domains import DOMAINS

    instances = []
    for d in domains:
        if args.instance_set == "paper":
            if args.extra_distractors:
                raise _BadOutput("--extra-distractors goes with --set generated")
            instances += paper_instances(d, args.n, args.instances, args.instances_dir)
        else:
            ns = args.n
            rng_ = DOMAINS[d].binding.n_range if d in DOMAINS else None
            if rng_ is not None and any(x in args.domain for x in ("all", "both")):
                ns = [n for n in ns if rng_[0] <= n <= rng_[1]]  # 'all': each domain at the sizes it has
            instances += generated_instances(
                d, ns, args.instances, args.out / "instances", args.extra_distractors, args.seed_start
            )
    return instances


def _bench_executor(args: argparse.Namespace) -> tuple[Executor, str]:
    """The executor of ``--executor`` and where it runs, in words."""
    import os

    if args.executor == "ray":
        from kinotamp.bench.executors import RayExecutor

        where = f"Ray {'local runtime' if args.address is None else 'cluster at ' + args.address}"
        return RayExecutor(args.address, args.jobs), where
    from kinotamp.bench.executors import LocalExecutor

    return LocalExecutor(args.jobs or os.cpu_count() or 1), "local processes"


def _bench_progress(done: int, total: int, eta: float, spec: Any, row: dict) -> None:
    """One progress bar line per finished run, on stderr."""
    bar = "#" * int(30 * done / total) + "." * (30 - int(30 * done / total))
    print(
        f"[{bar}] {done}/{total} ETA {eta / 60:5.1f} min  {spec.instance.name} {spec.method}: "
        f"{row.get('status')} {float(row.get('planning_time_s', 0)):.1f} s",
        file=sys.stderr,
        flush=True,
    )


def _cmd_report(args: argparse.Namespace) -> int:
    from kinotamp.viz.html import write_report

    print(f"wrote       {write_report(args.run)}")
    return ExitCode.OK


def _cmd_robots(args: argparse.Namespace) -> int:
    from kinotamp.world.robot_registry import robot_catalogue

    entries = robot_catalogue()
    wn = max(len(e.name) for e in entries)
    ws = max(len(e.source) for e in entries)
    for e in entries:
        print(f"{e.name:<{wn}}  {e.source:<{ws}}  {e.summary}")
    return ExitCode.OK


def _cmd_render_plan(args: argparse.Namespace) -> int:
    from kinotamp.viz.video import render_plan

    print(f"wrote       {render_plan(args.run, args.camera, args.fps)}")
    return ExitCode.OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``kinotamp`` command line ``argv`` (default: ``sys.argv``); its exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse prints its own usage message
        return ExitCode.OK if exc.code == 0 else ExitCode.USAGE
    args.argv = ["kinotamp", *argv] if argv is not None else list(sys.argv)
    with warnings.catch_warnings():
        warnings.simplefilter("always", KinoTampWarning)
        warnings.showwarning = _show_warning
        return _run(args)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A :class:`KinoTampWarning` as one line on stderr; any other warning as Python shows it."""
    if issubclass(category, KinoTampWarning):
        print(f"kinotamp: warning: {message}", file=sys.stderr)
    else:
        print(warnings.formatwarning(message, category, filename, lineno, line), end="", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    """The chosen command, its errors mapped to the documented exit codes."""
    try:
        return int(args.func(args))
    except (
        PDDLError,
        DomainError,
        PlanError,
        SceneError,
        RobotModelError,
        ConfigError,
        GuideError,
        _BadOutput,
        ReplayError,
    ) as exc:
        print(f"kinotamp: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except UnsolvableError as exc:
        print(f"kinotamp: unsolvable: {exc}", file=sys.stderr)
        return ExitCode.UNSOLVABLE
    except PlannerTimeoutError as exc:
        print(f"kinotamp: timeout: {exc}", file=sys.stderr)
        return ExitCode.TIMEOUT
    except PlannerCrashError as exc:
        print(f"kinotamp: planner failed: {exc}", file=sys.stderr)
        return ExitCode.PLANNER_FAILED
    except KinoTampError as exc:
        print(f"kinotamp: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except KeyboardInterrupt as exc:
        return _stopped(getattr(exc, "signum", None))
    except Exception:
        if not _SIGNALLED:
            raise
        return _stopped(_SIGNALLED[0])  # the signal's exception came out as another error
    finally:
        _SIGNALLED.clear()


def _stopped(signum: int | None) -> int:
    """Say that a signal stopped the command; its exit code."""
    import signal

    term = signum == signal.SIGTERM
    print(f"kinotamp: stopped by {'SIGTERM' if term else 'SIGINT'}", file=sys.stderr)
    return ExitCode.TERMINATED if term else ExitCode.INTERRUPTED


def entry() -> None:
    """The console-script entry point: run :func:`main` and exit with its code."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
