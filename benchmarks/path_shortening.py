"""How RRT-Connect's paths are shortened: collision checks spent against the time the path takes.

Runs one real search (``kinotamp.search.solve`` on a generated instance, in this process) and, at
every RRT-Connect path it finds, shortens copies of the raw path with each strategy below before
the planner's own shortening goes on as usual (so the search is the one the planner makes). Per
strategy it sums the collision checks, seconds, joint-space length, states and the execution time
of the path under the planner's stop-at-corners timing (``MotionConfig.speed``).

    .venv/bin/python benchmarks/path_shortening.py --n 20 --seed 8002 --timeout 30
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

import kinotamp.motion.rrt as rrt
from kinotamp.config import MotionConfig, PlannerConfig
from kinotamp.domains.registry import build_scene_for, get_domain
from kinotamp.motion.timing import time_parameterise
from kinotamp.search import solve

OMPL_BUDGET = 1500  # the check budget the planner gave OMPL's simplify before


def _strategies(checker, kinotamp_shorten) -> dict[str, Callable[[Any, Any], object]]:
    def budget(n: int) -> Any:
        c0 = checker.checks
        return ob.PlannerTerminationCondition(lambda: checker.checks - c0 >= n)

    return {
        "ompl simplify (1500-check budget)": lambda ps, p: ps.simplify(p, budget(OMPL_BUDGET)),
        "reduce vertices": lambda ps, p: ps.reduceVertices(p),
        "reduce, partial shortcut, reduce (kinotamp)": kinotamp_shorten,
        "rope shortcut": lambda ps, p: ps.ropeShortcutPath(p),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain", default="blocksworld")
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=8002)
    ap.add_argument("--timeout", type=float, default=30.0, help="search seconds (default 30)")
    ap.add_argument("--json", help="also write the sums here")
    args = ap.parse_args()

    motion = MotionConfig()
    sums: dict[str, np.ndarray] = {}
    current: dict[str, Any] = {}
    planner_shorten = rrt._shorten
    planner_rrt = rrt._rrt_connect

    def recording_rrt(query, checker, valid, start, goal, deadline):
        current["checker"] = checker
        return planner_rrt(query, checker, valid, start, goal, deadline)

    def recording_shorten(simplifier, path) -> None:
        checker = current["checker"]
        robot = checker.world.robot
        dof = len(robot.vel_limits)
        for name, fn in _strategies(checker, planner_shorten).items():
            p = og.PathGeometric(path)
            c0, t0 = checker.checks, time.perf_counter()
            fn(simplifier, p)
            seconds = time.perf_counter() - t0
            q = np.array([[p.getState(k)[i] for i in range(dof)] for k in range(p.getStateCount())])
            run = time_parameterise(
                q, np.array(robot.vel_limits), np.array(robot.acc_limits), motion.control_dt, motion.speed
            )
            row = np.array([1, checker.checks - c0, seconds, p.length(), p.getStateCount(), run.duration])
            sums[name] = sums.get(name, 0) + row
        planner_shorten(simplifier, path)

    rrt._rrt_connect, rrt._shorten = recording_rrt, recording_shorten
    spec = get_domain(args.domain)
    inst = spec.generate(args.n, args.seed)
    with tempfile.TemporaryDirectory(prefix="path-shortening-") as tmp:
        dom, prob = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
        dom.write_text(spec.domain_text(), encoding="utf-8")
        prob.write_text(inst.to_pddl(), encoding="utf-8")
        scene = build_scene_for(spec, inst)
        solve(dom, prob, scene, PlannerConfig(timeout=args.timeout, workers=1, seed=args.seed))
    out = {
        name: dict(zip(("paths", "checks", "seconds", "length_rad", "states", "execution_s"), map(float, v)))
        for name, v in sums.items()
    }
    print(f"{args.domain} n={args.n} seed {args.seed}, {args.timeout:g} s of search")
    print(
        f"{'strategy':45s} {'paths':>5s} {'checks':>8s} {'s':>6s} {'rad':>7s} {'states':>6s} {'exec s':>7s}"
    )
    for name, r in out.items():
        print(
            f"{name:45s} {r['paths']:5.0f} {r['checks']:8.0f} {r['seconds']:6.2f} {r['length_rad']:7.1f} "
            f"{r['states']:6.0f} {r['execution_s']:7.1f}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
