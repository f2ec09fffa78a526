"""Pick-and-place round trips with each robot: success rate, failures by category, and the median
time per action split by stage (goal sampling, IK, collision checks, motion planning, time
parameterisation, simulation).

Blocksworld (PR2): a clear block of a 3-block scene goes to the table and then onto another
block. Kitchen (iiwa): a food goes from its slot to the free table, then to the sink, then to the
stove. Each action gets up to K=5 refinements (the planner's retry budget); a trial succeeds when
every action does and the final simulated state shows the intended facts.

    .venv/bin/python benchmarks/motion_speed.py --trials 20
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections import Counter

import numpy as np

import kinotamp
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for, get_binding
from kinotamp.motion.placements import object_top, region_top, table_area
from kinotamp.motion.refine import STAGES, Primitive, PrimitiveKind, Refiner
from kinotamp.world import build_world
from kinotamp.world.abstraction import rests_on_object

K = 5


_BW = get_binding("blocksworld").actions["putdown"]
_KB = get_binding("kitchen").actions["putdown_table"]


def _attempt(refiner: Refiner, make, rng, stats):
    """Refine the primitive ``make()`` up to K times from the same state."""
    snap = refiner.world.snapshot()
    for _ in range(K):
        ref = refiner.refine(make(), rng)
        stats["actions"].append((ref.primitive, sum(ref.times.values()), dict(ref.times), ref.ok))
        if ref.ok:
            return True
        stats["failures"][ref.violation.kind.value] += 1
        stats["examples"].setdefault(ref.violation.kind.value, str(ref.violation))
        refiner.world.restore(snap)
    return False


def blocksworld_trial(seed: int, stats) -> bool:
    world = build_world(build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, seed)))
    refiner = Refiner(world)
    rng = np.random.default_rng(seed)
    names = world.object_names
    clear = [n for n in names if not any(rests_on_object(world, o, n) for o in names)]
    a = clear[0]
    under = [n for n in names if rests_on_object(world, a, n)]
    support = under[0] if under else "table"
    b = next((n for n in clear if n != a), None)
    if b is None:  # one tower: put a on the table, then onto the block that was under it
        b = support
    steps = [
        lambda: Primitive(PrimitiveKind.PICK, a, support=support),
        lambda: Primitive(PrimitiveKind.PLACE, a, target=table_area(world, *_BW.area, reach=_BW.reach)),
        lambda: Primitive(PrimitiveKind.PICK, a, support="table"),
        lambda: Primitive(PrimitiveKind.PLACE, a, target=object_top(world, b)),
    ]
    for make in steps:
        if not _attempt(refiner, make, rng, stats):
            return False
    return rests_on_object(world, a, b)


def kitchen_trial(seed: int, stats) -> bool:
    world = build_world(build_scene_for("kitchen", DOMAINS["kitchen"].generate(3, seed)))
    refiner = Refiner(world)
    rng = np.random.default_rng(seed)
    food = world.object_names[seed % len(world.object_names)]
    steps = [
        lambda: Primitive(PrimitiveKind.PICK, food, support="table"),
        lambda: Primitive(PrimitiveKind.PLACE, food, target=table_area(world, *_KB.area)),
        lambda: Primitive(PrimitiveKind.PICK, food, support="table"),
        lambda: Primitive(PrimitiveKind.PLACE, food, target=region_top(world, "mysink")),
        lambda: Primitive(PrimitiveKind.PICK, food, support="mysink"),
        lambda: Primitive(PrimitiveKind.PLACE, food, target=region_top(world, "mystove")),
    ]
    for make in steps:
        if not _attempt(refiner, make, rng, stats):
            return False
    from kinotamp.world.abstraction import rests_in_region

    return rests_in_region(world, food, "mystove")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--domain", choices=["blocksworld", "kitchen", "both"], default="both")
    ap.add_argument("--json", help="also write the numbers here")
    args = ap.parse_args(argv)
    report = {
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "kinotamp": kinotamp.__version__,
        }
    }
    for domain, trial in (("blocksworld", blocksworld_trial), ("kitchen", kitchen_trial)):
        if args.domain not in (domain, "both"):
            continue
        stats = {"actions": [], "failures": Counter(), "examples": {}}
        ok = 0
        t0 = time.perf_counter()
        for seed in range(args.trials):
            good = bool(trial(seed, stats))
            ok += good
            print(f"{domain} seed {seed}: {'ok' if good else 'FAILED'}", file=sys.stderr)
        wall = time.perf_counter() - t0
        row = {
            "trials": args.trials,
            "succeeded": ok,
            "failed_attempts_by_category": dict(stats["failures"]),
            "failure_examples": stats["examples"],
            "wall_s": round(wall, 2),
        }
        for prim in ("pick", "place"):
            acts = [a for a in stats["actions"] if a[0] == prim]
            row[prim] = {
                "attempts": len(acts),
                "median_total_ms": round(1000 * statistics.median(a[1] for a in acts), 1),
                **{
                    f"median_{s}_ms": round(1000 * statistics.median(a[2][s] for a in acts), 2)
                    for s in STAGES
                },
            }
        report[domain] = row
        print(
            f"{domain}: {ok}/{args.trials} round trips; pick {row['pick']['median_total_ms']} ms, "
            f"place {row['place']['median_total_ms']} ms median per action",
            file=sys.stderr,
        )
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
