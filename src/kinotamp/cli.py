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
====  =====================================================================
"""

from __future__ import annotations

import argparse
import enum
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from kinotamp import __version__
from kinotamp.errors import (
    DomainError,
    SceneError,
    RobotModelError,
    KinoTampError,
    PDDLError,
    PlanError,
    PlannerCrashError,
    PlannerTimeoutError,
    UnsolvableError,
)
from kinotamp.fileio import write_text_atomic

__all__ = ["ExitCode", "main"]


class ExitCode(enum.IntEnum):
    OK = 0
    INTERNAL = 1
    USAGE = 2
    BAD_INPUT = 3
    UNSOLVABLE = 4
    TIMEOUT = 5
    PLANNER_FAILED = 6


EXIT_CODES_HELP = """exit codes:
  0  success
  1  internal error (a bug)
  2  usage error
  3  bad input (PDDL, scene or output path)
  4  unsolvable problem
  5  out of time before a plan was found
  6  the planner itself failed
"""

EXAMPLES = """examples:
  kinotamp generate blocksworld --n 6 --seed 0 --out out/bw6
  kinotamp graph out/bw6/domain.pddl out/bw6/problem.pddl -k 30 --json out/bw6/graph.json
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


def build_parser() -> argparse.ArgumentParser:
    from kinotamp.domains import DOMAINS

    parser = argparse.ArgumentParser(
        prog="kinotamp",
        description="Kinodynamic task and motion planning with a hybrid state tree.",
        epilog=EXAMPLES + "\n" + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"kinotamp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    g = sub.add_parser(
        "generate",
        help="write a random instance of a shipped domain",
        description="Write DIR/domain.pddl and DIR/problem.pddl for a seeded random instance.",
        epilog="example:\n  kinotamp generate kitchen --n 4 --seed 3 --out out/k4\n\n" + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g.add_argument("domain", choices=sorted(DOMAINS), metavar="DOMAIN", help="blocksworld or kitchen")
    g.add_argument("--n", type=_positive_int, required=True, help="blocks (blocksworld) or foods to cook (kitchen)")
    g.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    g.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    g.set_defaults(func=_cmd_generate)

    gr = sub.add_parser(
        "graph",
        help="top-k plans merged into the discrete state graph",
        description="Run K* for the top-k plans and merge them into the discrete state graph.",
        epilog="example:\n  kinotamp graph domain.pddl problem.pddl -k 30 --json graph.json --dot graph.dot\n\n"
        + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    gr.add_argument("domain_file", type=Path, metavar="DOMAIN_FILE")
    gr.add_argument("problem_file", type=Path, metavar="PROBLEM_FILE")
    gr.add_argument("-k", type=_positive_int, default=30, help="number of plans (default 30)")
    gr.add_argument("--timeout", type=_positive_float, default=60.0, metavar="S", help="planner time limit in seconds (default 60)")
    gr.add_argument("--json", type=Path, metavar="FILE", help="write the graph as JSON")
    gr.add_argument("--dot", type=Path, metavar="FILE", help="write the graph as Graphviz DOT")
    gr.set_defaults(func=_cmd_graph)

    sc = sub.add_parser(
        "scene",
        help="build and render a simulated scene",
        description="Write DIR/scene.json, DIR/domain.pddl, DIR/problem.pddl, the four views "
        "DIR/views/{front,top,left,right}.png and their composite DIR/views.png.",
        epilog="examples:\n  kinotamp scene kitchen --n 3 --seed 0 --out out/k3\n"
        "  kinotamp scene --scene out/k3/scene.json --problem out/k3/problem.pddl --out out/k3b\n\n"
        + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sc.add_argument("domain", nargs="?", choices=sorted(DOMAINS), metavar="DOMAIN", help="blocksworld or kitchen")
    sc.add_argument("--n", type=_positive_int, help="blocks or foods to cook")
    sc.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    sc.add_argument("--scene", type=Path, metavar="FILE", help="a scene.json to render instead of a generated one")
    sc.add_argument("--problem", type=Path, metavar="FILE", help="the problem the scene belongs to (with --scene)")
    sc.add_argument("--domain-file", type=Path, metavar="FILE", help="its domain (default: the shipped one named by the scene)")
    sc.add_argument("--width", type=_positive_int, default=320)
    sc.add_argument("--height", type=_positive_int, default=240)
    sc.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    sc.set_defaults(func=_cmd_scene)
    return parser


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
    print(f"plans       {len(graph.plans)} of k={args.k}{note}, lengths {shortest}..{max(len(p) for p in graph.plans)}")
    print(f"nodes       {len(graph)}")
    print(f"edges       {len(graph.edges)}")
    print(f"goal nodes  {len(graph.goal_nodes)}")
    print(f"init dist   {graph.distance[graph.init]}")
    print(f"seconds     {seconds:.2f} (planner {result.topk.seconds:.2f})")
    for path in (args.json, args.dot):
        if path:
            print(f"wrote       {path}")
    return ExitCode.OK


def _cmd_scene(args: argparse.Namespace) -> int:
    from kinotamp.domains import get_domain
    from kinotamp.domains.registry import build_scene_for, check_scene_against
    from kinotamp.symbolic.pddl import load_task
    from kinotamp.world import build_world, load_scene
    from kinotamp.world.render import VIEWS, Renderer, composite, save_png

    if args.out.exists() and not args.out.is_dir():
        raise _BadOutput(f"{args.out}: exists and is not a folder")
    if args.scene is not None:
        if args.domain or args.n:
            raise _BadOutput("give either DOMAIN --n N or --scene FILE --problem FILE, not both")
        if args.problem is None:
            raise _BadOutput("--scene needs --problem FILE (the problem the scene belongs to)")
        scene = load_scene(args.scene)
        spec = get_domain(scene.domain) if scene.domain else None
        if args.domain_file is None and spec is None:
            raise _BadOutput(f"{args.scene}: the scene names no domain; give --domain-file")
        domain_text = args.domain_file.read_text() if args.domain_file else spec.domain_text()  # type: ignore[union-attr]
        problem_text = args.problem.read_text()
        if args.domain_file is not None:
            task = load_task(args.domain_file, args.problem)
        else:
            with tempfile.TemporaryDirectory(prefix="kinotamp-") as tmp:
                shipped = Path(tmp) / "domain.pddl"
                shipped.write_text(domain_text, encoding="utf-8")
                task = load_task(shipped, args.problem)
        check_scene_against(scene, task)
    else:
        if args.domain is None or args.n is None:
            raise _BadOutput("give DOMAIN --n N, or --scene FILE --problem FILE")
        spec = get_domain(args.domain)
        inst = spec.generate(args.n, args.seed)
        scene = build_scene_for(args.domain, inst)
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
    print(f"scene       {scene.domain or 'custom'}: {len(scene.objects)} objects, {len(scene.fixtures)} fixtures, robot {scene.robot}")
    print(f"wrote       {args.out / 'scene.json'}, {args.out / 'views.png'} and {args.out / 'views'}/")
    return ExitCode.OK


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse prints its own usage message
        return ExitCode.OK if exc.code == 0 else ExitCode.USAGE
    try:
        return int(args.func(args))
    except (PDDLError, DomainError, PlanError, SceneError, RobotModelError, _BadOutput) as exc:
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
    except KeyboardInterrupt:
        print("kinotamp: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
