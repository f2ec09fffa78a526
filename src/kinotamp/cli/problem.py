"""``kinotamp generate``, ``kinotamp graph`` and ``kinotamp scene``: a problem's inputs made and
looked at before any search (an instance's PDDL, the discrete state graph, the simulated scene)."""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

from kinotamp.cli.common import (
    BadOutput,
    ExitCode,
    add_domain_argument,
    add_out_folder,
    add_seed,
    positive_float,
    positive_int,
    subcommand,
    write_text,
)

__all__ = ["add_generate", "add_graph", "add_scene"]


def add_generate(sub: argparse._SubParsersAction) -> None:
    """``kinotamp generate``."""
    g = subcommand(
        sub,
        "generate",
        _cmd_generate,
        help="write a random instance of a shipped domain",
        description="Write DIR/domain.pddl and DIR/problem.pddl for a seeded random instance.",
        epilog="example:\n  kinotamp generate kitchen --n 4 --seed 3 --out out/k4\n\n",
    )
    add_domain_argument(g, optional=False)
    g.add_argument(
        "--n", type=positive_int, required=True, help="the instance's size (blocks, foods to cook, boxes)"
    )
    add_seed(g, "random seed")
    add_out_folder(g)


def add_graph(sub: argparse._SubParsersAction) -> None:
    """``kinotamp graph``."""
    gr = subcommand(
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
    gr.add_argument("-k", type=positive_int, default=30, help="number of plans (default 30)")
    gr.add_argument(
        "--timeout",
        type=positive_float,
        default=60.0,
        metavar="S",
        help="planner time limit in seconds (default 60)",
    )
    gr.add_argument("--json", type=Path, metavar="FILE", help="write the graph as JSON")
    gr.add_argument("--dot", type=Path, metavar="FILE", help="write the graph as Graphviz DOT")


def add_scene(sub: argparse._SubParsersAction) -> None:
    """``kinotamp scene``."""
    sc = subcommand(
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
    add_domain_argument(sc, optional=True)
    sc.add_argument("--n", type=positive_int, help="the instance's size")
    add_seed(sc, "random seed")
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
    sc.add_argument("--width", type=positive_int, default=320)
    sc.add_argument("--height", type=positive_int, default=240)
    add_out_folder(sc)


def _cmd_generate(args: argparse.Namespace) -> int:
    from kinotamp.domains import get_domain

    spec = get_domain(args.domain)
    if args.out.exists() and not args.out.is_dir():
        raise BadOutput(f"{args.out}: exists and is not a folder")
    inst = spec.generate(args.n, args.seed)
    write_text(args.out / "domain.pddl", spec.domain_text())
    write_text(args.out / "problem.pddl", inst.to_pddl())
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
        write_text(args.json, graph.to_json())
    if args.dot:
        write_text(args.dot, graph.to_dot())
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
    from kinotamp.domains.registry import check_scene_against, robot_mismatch
    from kinotamp.errors import KinoTampWarning
    from kinotamp.symbolic.pddl import load_task
    from kinotamp.world import load_scene

    if args.domain or args.n:
        raise BadOutput("give either DOMAIN --n N or --scene FILE --problem FILE, not both")
    if args.problem is None:
        raise BadOutput("--scene needs --problem FILE (the problem the scene belongs to)")
    if args.domain_dir is not None and args.domain_file is not None:
        raise BadOutput("give --domain-dir DIR or --domain-file FILE, not both")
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
            raise BadOutput(f"{args.scene}: the scene names no domain; give --domain-dir or --domain-file")
        domain_file = Path(spec.binding.pddl_file)
    task = load_task(domain_file, args.problem)
    check_scene_against(scene, task, spec)
    mismatch = robot_mismatch(scene, spec) if spec is not None else None
    if mismatch:
        warnings.warn(mismatch, KinoTampWarning, stacklevel=2)
    return scene, domain_file.read_text(encoding="utf-8"), args.problem.read_text(encoding="utf-8")


def _cmd_scene(args: argparse.Namespace) -> int:
    from kinotamp.domains import get_domain
    from kinotamp.domains.registry import build_scene_for
    from kinotamp.world import build_world
    from kinotamp.world.render import VIEWS, Renderer, composite, save_png

    if args.out.exists() and not args.out.is_dir():
        raise BadOutput(f"{args.out}: exists and is not a folder")
    if args.scene is not None:
        scene, domain_text, problem_text = _given_scene(args)
    else:
        if args.domain is None or args.n is None:
            raise BadOutput("give DOMAIN --n N, or --scene FILE --problem FILE")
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
    write_text(args.out / "domain.pddl", domain_text)
    write_text(args.out / "problem.pddl", problem_text)
    write_text(args.out / "scene.json", scene.to_json())
    print(
        f"scene       {scene.domain or 'custom'}: {len(scene.objects)} objects, {len(scene.fixtures)} "
        f"fixtures, robot {scene.robot}"
    )
    print(f"wrote       {args.out / 'scene.json'}, {args.out / 'views.png'} and {args.out / 'views'}/")
    return ExitCode.OK
