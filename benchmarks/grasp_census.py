"""How many of a pick's sampled grasps pass the planner's checks, and what the others strike.

Draws grasps of one object of a scene with the pick's own sampler (``PickRefiner._grasp_samples``:
the robot's hand, the parts near the object's top), each one or its half-turned twin as the pick
takes them, and for each runs what the pick runs before planning a path to it: IK of the
pre-grasp and the grasp, the collision checks of both and of the approach between them, and the
lift (straight back, or out from under what it strikes: ``PickRefiner._lift_contact``). Prints
the count of each outcome, the contacts met most often, and where around the object the free
grasps are (the bearing of the tool from the object's centre, deg, and the tilt of the approach
from straight down, deg).

    .venv/bin/python benchmarks/grasp_census.py RUN/scene.json OBJECT [--samples 300] [--seed 0]

(``RUN`` a ``kinotamp libero solve`` folder, for instance: its scene names its own robot file.)
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

import kinotamp  # noqa: F401  (sets MUJOCO_GL before anything imports MuJoCo)
from kinotamp.geometry import Pose
from kinotamp.motion.refine import Refiner
from kinotamp.motion.refine.pick import _turned_grasp
from kinotamp.world import build_world
from kinotamp.world.scene import load_scene


def _draws(refiner: Refiner, obj: str, here: Pose, rng: np.random.Generator, n: int):
    """``n`` top-grasp samples (grasp pose, pre-grasp pose, payload) drawn by the pick's own
    sampler (``PickRefiner._grasp_samples``, a round's worth at a time); fewer where none fits."""
    while n > 0:
        got = 0
        for sample in refiner._grasp_samples(obj, here, rng, ("top",)):
            yield sample
            got, n = got + 1, n - 1
            if n == 0:
                return
        if got == 0:
            return


def census(scene_path: str, obj: str, samples: int, seed: int) -> tuple[Counter, Counter, list]:
    """(outcomes, the contacts of the refused, (bearing, tilt) of each free grasp)."""
    world = build_world(load_scene(scene_path))
    refiner = Refiner(world)
    pos, quat = world.object_pose(obj)
    here = Pose.from_pos_quat(pos, quat)
    allow = tuple((obj, s) for s in world.resting_under(obj))
    rng = np.random.default_rng(seed)
    outcomes, contacts, free = Counter(), Counter(), []
    for sample in _draws(refiner, obj, here, rng, samples):
        _, _, payload, pre = refiner._pre_solution(sample, world.arm_q, rng, _turned_grasp)
        g = payload["grasp"]  # the grasp turned half a turn where the arm reaches that sooner
        at = refiner.ik.solve(g.tcp, pre.q, rng, 1) if pre.converged else None
        if at is None or not at.converged:
            outcomes["no IK"] += 1
            continue
        refiner.checker.set_query(None, payload["opening"], allow)
        c = refiner.checker
        hit = c.contact(at.q) or c.contact(pre.q) or c.segment_contact(pre.q, at.q)
        kind = "grasp or approach in collision"
        if hit is None:
            hit = refiner._lift_contact(obj, allow, rng, at.q, pre.q, {"grasp": g}, 0.0)
            kind = "lift in collision"
        if hit is not None:
            outcomes[kind] += 1
            contacts[(hit.a, hit.b)] += 1
            continue
        outcomes["free"] += 1
        t = g.tcp.pos - here.pos
        free.append(
            (
                round(float(np.degrees(np.arctan2(t[1], t[0])))),
                round(float(np.degrees(np.arccos(-g.tcp.rot[2, 2])))),
            )
        )
    return outcomes, contacts, free


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("object")
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    outcomes, contacts, free = census(a.scene, a.object, a.samples, a.seed)
    print(
        f"{sum(outcomes.values())} grasps of {a.object}: "
        + ", ".join(f"{k} {v}" for k, v in outcomes.most_common())
    )
    for (x, y), n in contacts.most_common(8):
        print(f"  {n:4d}  {x} - {y}")
    print("free (bearing deg, tilt deg):", sorted(free))


if __name__ == "__main__":
    main()
