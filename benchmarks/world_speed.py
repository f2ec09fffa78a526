"""Physics steps per second for both scenes and the median time to render the four views.

    .venv/bin/python benchmarks/world_speed.py [--n 6] [--renders 30]

Target (issue 3): four 320x240 views in under 100 ms median on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

from kinotamp.domains import DOMAINS  # isort: skip  (kinotamp.world picks MUJOCO_GL before mujoco loads)
from kinotamp.world import build_world  # isort: skip

import mujoco

from kinotamp.domains.registry import build_scene_for
from kinotamp.world.render import Renderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--renders", type=int, default=30)
    args = ap.parse_args()
    rows = []
    for domain in ("blocksworld", "kitchen"):
        world = build_world(build_scene_for(domain, DOMAINS[domain].generate(args.n, 0)))
        t = time.perf_counter()
        world.step(args.steps)
        sps = args.steps / (time.perf_counter() - t)
        times = []
        with Renderer(world) as r:
            r.views()  # warm-up: GL context and textures
            for _ in range(args.renders):
                t = time.perf_counter()
                r.views()
                times.append(time.perf_counter() - t)
        rows.append(
            {
                "domain": domain,
                "n": args.n,
                "robot": world.robot.name,
                "steps_per_s": round(sps),
                "realtime_factor": round(sps * world.model.opt.timestep, 1),
                "four_views_median_ms": round(1000 * statistics.median(times), 1),
                "four_views_p90_ms": round(1000 * sorted(times)[int(0.9 * len(times)) - 1], 1),
                "mujoco": mujoco.__version__,
                "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            }
        )
    for row in rows:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
