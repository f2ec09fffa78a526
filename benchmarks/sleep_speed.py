"""What MuJoCo's sleeping islands (``kinotamp.world.mujoco_world.SLEEP``) save: the cost of a
physics step in a generated Blocksworld scene with nothing moving, and, given run folders, the
wall time of replaying each solved plan in a fresh world, each with sleeping on and off.

    .venv/bin/python benchmarks/sleep_speed.py --n 6 12 20 [--runs DIR ...]

A replay is the planner's own execution (the same monitors, the same step loop), so its time is
the simulation stage of a search that needs no backtracking. Both settings replay the same
written plan; with sleeping off the result may differ from the recorded one in the last digits.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from kinotamp.domains import DOMAINS  # isort: skip  (kinotamp.world picks MUJOCO_GL before mujoco loads)
from kinotamp.world import build_world  # isort: skip

from kinotamp.domains.registry import build_scene_for
from kinotamp.world import mujoco_world


def idle_step_us(n: int, seed: int, steps: int) -> float:
    """Microseconds a physics step takes with the scene at rest (after 0.5 s of settling)."""
    world = build_world(build_scene_for("blocksworld", DOMAINS["blocksworld"].generate(n, seed)))
    world.simulate(0.5)
    t = time.perf_counter()
    world.step(steps)
    return 1e6 * (time.perf_counter() - t) / steps


def replay_s(run: Path) -> tuple[float, bool, float]:
    """(wall seconds, replay ok, robot seconds) of one replay of ``run``'s plan."""
    from kinotamp.search.replay import load_run, replay

    files = load_run(run)
    t = time.perf_counter()
    res = replay(files.scene, files.task, files.solution)
    return time.perf_counter() - t, res.ok, res.sim_seconds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="*", default=[6, 12, 20])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--runs", type=Path, nargs="*", default=[], help="solved run folders to replay")
    args = ap.parse_args(argv)
    for n in args.n:
        row: dict = {"n": n, "seed": args.seed}
        for sleep in (True, False):
            mujoco_world.SLEEP = sleep
            row[f"idle_step_us_sleep_{'on' if sleep else 'off'}"] = round(
                idle_step_us(n, args.seed, args.steps), 1
            )
        print(json.dumps(row), flush=True)
    for run in args.runs:
        row = {"run": str(run)}
        for sleep in (True, False):
            mujoco_world.SLEEP = sleep
            wall, ok, robot = replay_s(run)
            key = "on" if sleep else "off"
            row.update({f"replay_s_sleep_{key}": round(wall, 2), f"replay_ok_sleep_{key}": ok})
        row["robot_s"] = round(robot, 1)
        print(json.dumps(row), flush=True)
    mujoco_world.SLEEP = True
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
