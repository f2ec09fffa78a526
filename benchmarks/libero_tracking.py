"""How closely robosuite's JOINT_POSITION controller, as LIBERO's judge drives it, follows a moving
joint target: the lag of each arm joint on a ramp at a given speed, for a set of gains and of
velocity leads (the action ``(target - q) / 0.05 + lead * v / 0.05``, clipped to +-1).

Run with the judge environment's Python (it imports LIBERO, not kinotamp), on a libero_90 task
(tuning only):

    .venv-libero/bin/python benchmarks/libero_tracking.py --task 0 --kp 400 1000 --lead 0 0.075 \
        --speed 0.4 0.7 --out benchmarks/results/libero-tracking/tracking.csv

Each row: kp, lead (s), joint, speed (rad/s), the largest and the final |target - q| during the
ramp (rad), and the steps after the ramp's end until the joint is within 0.01 rad.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

DT = 0.05
SCALE = 0.05  # rad per unit action (the controller's output_max)
RAMP = 0.8  # rad each joint is moved


def _env(task: int):
    from libero.libero import benchmark, get_libero_path
    from libero.libero.envs.env_wrapper import ControlEnv

    suite = benchmark.get_benchmark_dict()["libero_90"]()
    t = suite.get_task(task)
    path = os.path.join(get_libero_path("bddl_files"), t.problem_folder, t.bddl_file)
    env = ControlEnv(
        bddl_file_name=path,
        use_camera_obs=False,
        has_renderer=False,
        has_offscreen_renderer=False,
        controller="JOINT_POSITION",
    )
    return env, suite.get_task_init_states(task)[0]


def _ramp(env, state, kp: float, lead: float, joint: int, speed: float) -> list:
    env.reset()
    env.set_init_state(state)
    ctrl = env.env.robots[0].controller
    ctrl.kp = np.full(7, kp)
    ctrl.kd = 2 * np.sqrt(ctrl.kp)
    qidx = env.env.robots[0]._ref_joint_pos_indexes
    for _ in range(10):
        env.step(np.array([0.0] * 7 + [-1.0]))
    q0 = env.sim.data.qpos[qidx].copy()
    sign = -1.0 if q0[joint] > 0 else 1.0
    n = int(np.ceil(RAMP / speed / DT))
    targets = [q0.copy() for _ in range(n + 40)]
    for k in range(n + 40):
        targets[k][joint] = q0[joint] + sign * min(RAMP, speed * DT * (k + 1))
    worst, prev, settled = 0.0, q0, None
    for k, tgt in enumerate(targets):
        q = env.sim.data.qpos[qidx].copy()
        v = (tgt - prev) / DT
        a = np.clip((tgt - q + lead * v) / SCALE, -1, 1)
        env.step(np.array([*a, -1.0]))
        prev = tgt
        err = abs(float(env.sim.data.qpos[qidx][joint] - tgt[joint]))
        if k < n:
            worst = max(worst, err)
            at_end = err
        elif settled is None and err < 0.01:
            settled = k - n + 1
    return [kp, lead, joint, speed, round(worst, 4), round(at_end, 4), settled]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", type=int, default=0)
    p.add_argument("--kp", type=float, nargs="+", default=[400.0])
    p.add_argument("--lead", type=float, nargs="+", default=[0.0])
    p.add_argument("--speed", type=float, nargs="+", default=[0.5])
    p.add_argument("--joints", type=int, nargs="+", default=list(range(7)))
    p.add_argument("--out", required=True)
    a = p.parse_args()
    env, state = _env(a.task)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["kp", "lead_s", "joint", "speed", "max_lag", "lag_at_end", "settle_steps"])
        for kp in a.kp:
            for lead in a.lead:
                for speed in a.speed:
                    for j in a.joints:
                        row = _ramp(env, state, kp, lead, j, speed)
                        w.writerow(row)
                        print(*row, file=sys.stderr, flush=True)
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
