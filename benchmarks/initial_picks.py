"""Can the arm pick each stack's bottom block of a generated Blocksworld scene where it stands,
with every other stack still standing around it? One row per instance.

For each stack, the blocks above its bottom block are taken out of the scene (a plan takes them
off first) and the real pick is tried (grasp sampling, IK, collision checks, RRT-Connect,
execution in MuJoCo) up to ``--tries`` times. A bottom block no pick reaches makes the instance
unsolvable wherever the goal moves it, or its stack needs it to leave.

    .venv/bin/python benchmarks/initial_picks.py --n 20 --seeds 500 501 502
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from kinotamp.config import MotionConfig
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.world import build_world


def bottom_picks(n: int, seed: int, tries: int, motion: MotionConfig = MotionConfig()) -> dict:
    """Per stack bottom block: picked (True) or the last failure's kind and detail."""
    inst = DOMAINS["blocksworld"].generate(n, seed)
    scene = build_scene_for("blocksworld", inst)
    out: dict = {"n": n, "seed": seed, "stacks": len(inst.init), "unpickable": []}
    for stack in inst.init:
        bottom, above = stack[0], set(stack[1:])
        objs = tuple(o for o in scene.objects if o.name not in above)
        world = build_world(dataclasses.replace(scene, objects=objs))
        refiner = Refiner(world, motion)
        rng = np.random.default_rng(seed)
        snap = world.snapshot()
        why = ""
        for _ in range(tries):
            world.restore(snap)
            ref = refiner.refine(Primitive(PrimitiveKind.PICK, bottom, support="table"), rng)
            if ref.ok:
                break
            why = f"{ref.violation.kind.value}: {ref.violation.detail}"
        else:
            pos = next(o.pos for o in scene.objects if o.name == bottom)
            out["unpickable"].append(
                {"block": bottom, "at": [round(p, 3) for p in pos[:2]], "why": why[:120]}
            )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[20])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(500, 510)))
    ap.add_argument("--tries", type=int, default=3)
    ap.add_argument("--collision-restarts", type=int, default=MotionConfig().ik_collision_restarts)
    args = ap.parse_args(argv)
    motion = MotionConfig(ik_collision_restarts=args.collision_restarts)
    for n in args.n:
        for seed in args.seeds:
            print(json.dumps(bottom_picks(n, seed, args.tries, motion)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
