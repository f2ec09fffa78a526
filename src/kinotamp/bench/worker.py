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
    res = run_method(job["method"], job["domain_file"], job["problem_file"], load_scene(job["scene_file"]),
                     int(job["seed"]), float(job["timeout"]), VLMConfig(**job.get("vlm", {})))  # fmt: skip
    row = {
        "success": res.success, "status": res.status, "planning_time_s": res.planning_time, "nodes": res.nodes,
        "retries": res.retries, "backtracks": res.backtracks, "actions": res.actions, "guide_calls": res.guide_calls,
        "detail": res.detail,
        **{f"viol_{k}": v for k, v in res.violations.items()},
        **{f"t_{k}_s": round(v, 4) for k, v in res.stages.items()},
    }  # fmt: skip
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
