"""One benchmark run in its own process: a JSON job on stdin, a JSON result line on stdout."""

from __future__ import annotations

import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> int:
    import kinotamp  # noqa: F401
    from kinotamp.bench.methods import run_method
    from kinotamp.config import VLMConfig
    from kinotamp.world.scene import load_scene

    job = json.loads(sys.stdin.read())
    scene = load_scene(job["scene_file"])
    res = run_method(job["method"], job["domain_file"], job["problem_file"], scene,
                     int(job["seed"]), float(job["timeout"]), VLMConfig(**job.get("vlm", {})))  # fmt: skip
    judged = judge(res, scene, job)
    row = {
        "success": res.success, "status": res.status, "planning_time_s": res.planning_time, "nodes": res.nodes,
        "retries": res.retries, "backtracks": res.backtracks, "actions": res.actions, "guide_calls": res.guide_calls,
        "detail": res.detail, **judged,
        **{f"viol_{k}": v for k, v in res.violations.items()},
        **{f"t_{k}_s": round(v, 4) for k, v in res.stages.items()},
    }  # fmt: skip
    if res.success and not judged["replay_ok"]:
        row["success"] = False
        row["status"] = "replay_failed"
        row["detail"] = judged.get("replay_detail", "")
    print(json.dumps(row))
    return 0


def judge(res, scene, job: dict) -> dict:
    """The simulator's verdict on a solved run: one continuous open-loop replay in a fresh world
    (``replay_ok``), and with ``job["robustness"]`` = N, the fraction of N perturbed replays that
    reach the goal."""
    import time

    from kinotamp.replay import Perturbation, replay, robustness
    from kinotamp.symbolic.pddl import load_task

    out: dict = {"replay_ok": "", "replay_s": "", "robustness": ""}
    if not res.success or res.solution is None:
        return out
    task = load_task(job["domain_file"], job["problem_file"])
    t = time.perf_counter()
    r = replay(scene, task, res.solution)
    out["replay_ok"] = r.ok
    out["replay_s"] = round(time.perf_counter() - t, 3)
    if not r.ok:
        out["replay_detail"] = f"replay: {r.violation}"[:300]
    trials = int(job.get("robustness", 0))
    if trials:
        rob = robustness(scene, task, res.solution, Perturbation.parse(job.get("perturb", "")), trials,
                         int(job.get("seed", 0)))  # fmt: skip
        out["robustness"] = round(rob.fraction, 4)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
