"""Where the PR2's left arm can pick the top block of a tower: a map over the Blocksworld table.

For each spot of a grid it builds a scene with one tower of ``--height`` blocks there and tries
the real pick (grasp sampling, IK, collision checks, RRT-Connect, execution in MuJoCo) up to
``--tries`` times. Inside the region where put-down places a block's centre
(``domains/blocksworld/binding.toml``: putdown's area and reach, chosen from these maps; the
generator's stack spots: ``scene.REACH``, and past 12 blocks ``scene.REACH_LARGE``), ``#`` is a
spot where a pick succeeded and a letter one where none did, saying why the last try failed
(i: no IK, c: goal in collision, m: no motion plan, e: execution). Outside it, ``o`` is a spot
where a pick succeeded and ``-`` one where none did.

    .venv/bin/python benchmarks/reach_map.py --height 6
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

import numpy as np

from kinotamp.domains import DOMAINS
from kinotamp.domains.blocksworld import scene as bs
from kinotamp.domains.registry import build_scene_for, get_binding
from kinotamp.motion.refine import Primitive, PrimitiveKind, Refiner
from kinotamp.world import build_world
from kinotamp.world.scene import yaw_quat

NAMES = ("red", "green", "blue", "olive", "pink", "teal", "navy", "grey")
CODE = {"no_ik": "i", "goal_in_collision": "c", "no_motion_plan": "m", "execution_violation": "e"}


def tower_scene(base, x: float, y: float, height: int, yaw: float = 0.0):
    cube = base.objects[0]
    objs = tuple(
        dataclasses.replace(
            cube, name=n, pos=(x, y, bs.TABLE_TOP + bs.CUBE / 2 + i * bs.CUBE), quat=yaw_quat(yaw)
        )
        for i, n in enumerate(NAMES[:height])
    )
    return dataclasses.replace(base, objects=objs)


def in_put_down_area(x: float, y: float) -> bool:
    """Whether put-down may place a cube's centre at (x, y)."""
    putdown = get_binding("blocksworld").actions["putdown"]
    (cx, cy), (hx, hy) = putdown.area
    dx, dy, r = putdown.reach
    m = bs.CUBE / 2
    eps = 1e-9
    return abs(x - cx) <= hx - m + eps and abs(y - cy) <= hy - m + eps and np.hypot(x - dx, y - dy) <= r + eps


def pick_top(
    x: float, y: float, height: int, tries: int, seed: int, base, yaw: float = 0.0
) -> tuple[bool, str]:
    world = build_world(tower_scene(base, x, y, height, yaw))
    refiner = Refiner(world)
    rng = np.random.default_rng(seed)
    snap = world.snapshot()
    why = ""
    top, below = NAMES[height - 1], (NAMES[height - 2] if height > 1 else "table")
    for _ in range(tries):
        world.restore(snap)
        ref = refiner.refine(Primitive(PrimitiveKind.PICK, top, support=below), rng)
        if ref.ok:
            return True, ""
        why = CODE.get(ref.violation.kind.value, "?")
    return False, why


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--height", type=int, default=6, help="blocks in the tower (1..8)")
    ap.add_argument("--tries", type=int, default=3)
    ap.add_argument("--step", type=float, default=0.03, help="grid step, m")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--yaw", type=float, default=0.0, help="the tower's yaw, degrees (the generator: -45..45)"
    )
    ap.add_argument(
        "--x", type=float, nargs=2, default=(0.36, 0.725), metavar=("FROM", "TO"), help="grid x range, m"
    )
    ap.add_argument(
        "--y", type=float, nargs=2, default=(0.08, 0.625), metavar=("FROM", "TO"), help="grid y range, m"
    )
    args = ap.parse_args(argv)
    if not 1 <= args.height <= len(NAMES):
        ap.error(f"--height must be 1..{len(NAMES)}, got {args.height}")
    base = build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(3, 0))
    xs = np.arange(args.x[0], args.x[1], args.step)
    ys = np.arange(args.y[0], args.y[1], args.step + 0.01)
    print(
        f"tower of {args.height} at yaw {args.yaw:g} deg; "
        f"columns x = {xs[0]:.2f} .. {xs[-1]:.2f} step {args.step}",
        flush=True,
    )
    for y in ys:
        row = ""
        for x in xs:
            ok, why = pick_top(
                float(x), float(y), args.height, args.tries, args.seed, base, math.radians(args.yaw)
            )
            row += (
                ("#" if ok else why or ".") if in_put_down_area(float(x), float(y)) else ("o" if ok else "-")
            )
        print(f"y = {y:.2f}  {row}", flush=True)
    print(
        "#: picked inside the put-down area, i/c/m/e: failed inside it (why), "
        "o: picked outside, -: failed outside",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
