"""``plan.mp4``: the executed plan replayed in the simulator from one camera, at real time.

Each action is replayed from its tree node's continuous state (from ``tree.json``) with the timed
trajectories of ``solution.json`` (interpolated back to the control period), and a frame is taken
every 1/fps seconds of robot time: a plan whose motions last T seconds gives floor(T * fps) + 1
frames. The first frame shows the initial state and the last the final state exactly. Written
through ``imageio`` (H.264 with its ffmpeg); where no encoder is present, a GIF.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np

from kinotamp.errors import KinoTampError, RenderError

__all__ = ["render_plan", "plan_duration"]


def plan_duration(solution: dict) -> float:
    return sum(s["trajectory"]["duration"] for a in solution["actions"] for s in a.get("segments", []))


def _frames(run: Path, camera: str, fps: float, width: int, height: int):
    import kinotamp.world  # noqa: F401
    from kinotamp.viz.state import pose_world
    from kinotamp.world.mujoco_world import World
    from kinotamp.world.render import Renderer
    from kinotamp.world.scene import load_scene

    sol = json.loads((run / "solution.json").read_text())
    tree = {n["name"]: n for n in json.loads((run / "tree.json").read_text())["nodes"]}
    scene = load_scene(run / "scene.json")
    if camera not in {c.name for c in scene.cameras}:
        raise KinoTampError(f"no camera '{camera}' in {run / 'scene.json'}; cameras: {', '.join(c.name for c in scene.cameras)}")
    world = World(scene)
    m, d = world.model, world.data
    lead = np.array(world.robot.kv) / np.array(world.robot.kp)
    total = plan_duration(sol)
    count = int(math.floor(total * fps + 1e-9)) + 1
    dt = float(sol["control_dt"])
    steps = max(1, int(round(dt / m.opt.timestep)))
    frames = []
    with Renderer(world, width, height) as r:
        pose_world(world, tree["h0"]["continuous_state"])
        world.command_arm(world.arm_q)
        frames.append(r.render(camera))
        clock = 0.0  # robot time replayed so far
        parent = "h0"
        for a in sol["actions"]:
            segs = a.get("segments", [])
            if segs:
                pose_world(world, tree[parent]["continuous_state"])
                world.command_arm(world.arm_q)
            for seg in segs:
                tr = seg["trajectory"]
                t = np.asarray(tr["t"], float)
                q = np.asarray(tr["q"], float)
                qd = np.asarray(tr["qd"], float)
                world.command_gripper(seg["gripper"])
                n = int(round(tr["duration"] / dt))
                for i in range(1, n + 1):
                    ti = min(i * dt, t[-1])
                    qi = np.array([np.interp(ti, t, q[:, j]) for j in range(q.shape[1])])
                    qdi = np.array([np.interp(ti, t, qd[:, j]) for j in range(q.shape[1])])
                    world.command_arm(np.clip(qi + lead * qdi, world.arm_limits[:, 0], world.arm_limits[:, 1]))
                    mujoco.mj_step(m, d, nstep=steps)
                    now = clock + ti
                    while len(frames) < count - 1 and now + 1e-9 >= len(frames) / fps:
                        frames.append(r.render(camera))
                clock += tr["duration"]
            parent = a["node"]
        while len(frames) < count - 1:
            frames.append(r.render(camera))
        pose_world(world, tree[parent]["continuous_state"])
        last = r.render(camera)
        if len(frames) < count:
            frames.append(last)
        else:
            frames[-1] = last
    return frames


def render_plan(run: str | Path, camera: str = "front", fps: float = 25.0, width: int = 320, height: int = 240,
                out: str | Path | None = None) -> Path:  # fmt: skip
    """Write ``run/plan.mp4`` (``plan.gif`` without an encoder); returns its path."""
    import imageio.v2 as imageio

    run = Path(run)
    for f in ("solution.json", "tree.json", "scene.json"):
        if not (run / f).is_file():
            raise KinoTampError(f"{run / f}: missing; is {run} the output folder of 'kinotamp solve'?")
    if not fps > 0:
        raise KinoTampError(f"fps must be positive, got {fps}")
    frames = _frames(run, camera, fps, width, height)
    try:
        import imageio_ffmpeg  # noqa: F401

        path = Path(out) if out is not None else run / "plan.mp4"
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=8, macro_block_size=8,
                                ffmpeg_log_level="error") as w:  # fmt: skip
            for f in frames:
                w.append_data(f)
    except ImportError:
        path = Path(out) if out is not None else run / "plan.gif"
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        imageio.mimsave(tmp, frames, duration=1.0 / fps)
    except Exception as e:  # pragma: no cover - an encoder that fails at run time
        raise RenderError(f"cannot write the video {path}: {e}") from None
    tmp.replace(path)
    return path
