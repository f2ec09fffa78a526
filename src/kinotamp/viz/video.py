"""``plan.mp4``: the plan as one continuous replay in the simulator, from one camera, at real time.

The frames come from :func:`kinotamp.replay.replay`: a fresh world built from ``scene.json``
executes ``solution.json`` open loop from the initial state (nothing is re-posed between actions),
and a frame is taken every 1/fps seconds of robot time: a plan whose motions last T seconds gives
floor(T * fps) + 1 frames, the first at the initial state, the last when the motion ends. Written
through ``imageio`` (H.264 with its ffmpeg); where no encoder is present, a GIF.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from kinotamp.errors import KinoTampError, RenderError

__all__ = ["render_plan", "plan_duration"]


def plan_duration(solution: dict) -> float:
    return sum(s["trajectory"]["duration"] for a in solution["actions"] for s in a.get("segments", []))


def _frames(run: Path, camera: str, fps: float, width: int, height: int):
    from kinotamp.replay import load_run, replay
    from kinotamp.world.render import Renderer

    files = load_run(run)
    scene, sol = files.scene, files.solution
    if camera not in {c.name for c in scene.cameras}:
        raise KinoTampError(f"no camera '{camera}' in {run / 'scene.json'}; cameras: {', '.join(c.name for c in scene.cameras)}")
    total = plan_duration(sol)
    count = int(math.floor(total * fps + 1e-9)) + 1
    frames: list = []
    state: dict = {"renderer": None, "last": None}

    def on_step(world, t: float) -> None:
        if state["renderer"] is None:
            state["renderer"] = Renderer(world, width, height)
        r = state["renderer"]
        while len(frames) < count - 1 and t + 1e-9 >= len(frames) / fps:
            frames.append(r.render(camera))
        if t + 1e-9 >= total and state["last"] is None:
            state["last"] = r.render(camera)  # the moment the plan's motion ends

    try:
        replay(scene, files.task, sol, on_step=on_step, stop_at_violation=False)
        r = state["renderer"]
        if r is not None and state["last"] is None:
            state["last"] = r.render(camera)
    finally:
        if state["renderer"] is not None:
            state["renderer"].close()
    while len(frames) < count - 1:
        frames.append(state["last"])
    frames.append(state["last"])
    return frames[:count]


def render_plan(run: str | Path, camera: str = "front", fps: float = 25.0, width: int = 320, height: int = 240,
                out: str | Path | None = None) -> Path:  # fmt: skip
    """Write ``run/plan.mp4`` (``plan.gif`` without an encoder); returns its path."""
    import imageio.v2 as imageio

    run = Path(run)
    for f in ("solution.json", "scene.json"):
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
