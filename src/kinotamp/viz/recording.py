"""``run.rrd``: a Rerun recording of a finished run, to scrub through in 3-D.

Open it with ``rerun DIR/run.rrd`` on a desktop, or drop it into Rerun's web viewer. It holds:

- ``world/<body>/<geom>``: the robot's and the objects' meshes and boxes (static; the world body's
  own under ``world/fixed``), and under ``world/<body>`` each moving body's pose over the timeline
  ``robot_time`` (seconds), from the one continuous open-loop replay of ``solution.json`` in a fresh
  world (:func:`kinotamp.search.replay.replay`); a body with nothing to draw is left out;
- ``plan/joints/<joint>``: the arm's joint positions over ``robot_time`` as executed in the replay,
  ``plan/commanded/<joint>`` the planned trajectory samples, ``plan/gripper/opening`` and
  ``plan/gripper/commanded`` the finger opening executed and commanded, ``plan/fixtures/<drawer>``
  each drawer's slide joint (m out) as executed, ``plan/action`` a text line
  at the start of every action, ``plan/tcp_path/<i>`` the tool's path of every action in 3-D (a
  colour per action, no label);
- ``tree`` and ``graph``: the hybrid tree (each node named ``h<k>``, labelled with the action that
  led to it) and the discrete state graph (the path taken labelled), as graph views;
- ``views/<camera>``: every node's four camera views, on the timeline ``node`` (its number), and
  the plan's nodes also on ``robot_time`` from when the replay reaches them;
- ``attempts/...``: every refinement attempt on the timeline ``attempt``: the sampled grasp or
  placement pose as a point, the violation as a text line and, for an unplanned contact, a red point
  where the geoms touched, labelled with their names.

It is sent with a layout (:func:`blueprint`): the scene in 3-D seen from the plan video's framing
camera, one plot of the joints and the finger opening, the tree and the graph, the node views and
the plan's log, on the ``robot_time`` timeline.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kinotamp.errors import KinoTampError, RenderError

if TYPE_CHECKING:
    from kinotamp.search.replay import ReplayResult, RunFiles
    from kinotamp.world.mujoco_world import World

__all__ = ["write_recording", "PoseRecorder", "FRAME_DT", "blueprint", "eye"]

FRAME_DT = 0.04  # s of robot time between recorded body poses (25 per second)


def _jpeg(image: np.ndarray, quality: int = 80) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def _quat_xyzw(q_wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


def _shown_bodies(m) -> set[int]:
    """The bodies with something to draw (a geom other than a plane): only they are recorded, so
    that no entity is an empty frame (a caster, a camera mount)."""
    import mujoco

    return {
        int(m.geom_bodyid[g]) for g in range(m.ngeom) if int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_PLANE
    }


def _moving_bodies(m) -> list[int]:
    """The shown bodies whose pose can change: those not welded to the world."""
    shown = _shown_bodies(m)
    return [b for b in range(1, m.nbody) if b in shown and (m.body_weldid[b] != 0 or m.body_mocapid[b] >= 0)]


def _body_path(m, b: int) -> str:
    """``world/<body>``; the world body's own geoms (the floor, the table) under ``world/fixed``."""
    return f"world/{m.body(b).name}" if b else "world/fixed"


def _log_geometry(rr, rec, world) -> list[int]:
    """Static meshes and boxes of every visible geom under its body; returns the bodies that move."""
    import mujoco

    m = world.model
    moving = _moving_bodies(m)
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        t = int(m.geom_type[g])
        name = world.geom_label(g).replace("/", "_")
        path = f"{_body_path(m, b)}/{name}_{g}"
        rgba = (np.clip(m.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        if t == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        rec.log(
            path,
            rr.Transform3D(translation=m.geom_pos[g], quaternion=_quat_xyzw(m.geom_quat[g])),
            static=True,
        )
        size = m.geom_size[g]
        if t == mujoco.mjtGeom.mjGEOM_BOX:
            rec.log(path, rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid"), static=True)
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            rec.log(
                path,
                rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid"),
                static=True,
            )
        elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
            rec.log(path, rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba]), static=True)
        elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            rec.log(path, rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba]), static=True)
        elif t == mujoco.mjtGeom.mjGEOM_MESH:
            k = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
            rec.log(
                path,
                rr.Mesh3D(
                    vertex_positions=m.mesh_vert[v0 : v0 + nv],
                    triangle_indices=m.mesh_face[f0 : f0 + nf],
                    albedo_factor=rgba,
                ),
                static=True,
            )
    shown = _shown_bodies(m)
    for b in range(1, m.nbody):
        if b in shown and b not in moving:  # welded to the world: its pose never changes
            rec.log(
                _body_path(m, b),
                rr.Transform3D(translation=world.data.xpos[b], quaternion=_quat_xyzw(world.data.xquat[b])),
                static=True,
            )
    return moving


def _log_graphs(rr, rec, tree: dict, graph: dict, solution: dict) -> None:
    nodes = tree["nodes"]
    on_path = {a.get("node") for a in solution.get("actions", [])} | {"h0"}
    rec.log(
        "tree",
        rr.GraphNodes(
            node_ids=[n["name"] for n in nodes],
            labels=[f"{n['name']}: {n['action'] or 'start'}" for n in nodes],
            colors=[(220, 40, 40) if n["name"] in on_path else (120, 120, 120) for n in nodes],
        ),
        static=True,
    )
    rec.log(
        "tree",
        rr.GraphEdges(
            edges=[(f"h{n['parent']}", n["name"]) for n in nodes if n["parent"] is not None],
            graph_type="directed",
        ),
        static=True,
    )
    states_on_path = {n["discrete_state"]["graph_node"] for n in nodes if n["name"] in on_path}
    gnodes = graph["nodes"]
    rec.log(
        "graph",
        rr.GraphNodes(
            node_ids=[f"s{n['id']}" for n in gnodes],
            labels=[f"s{n['id']} (to goal {n['distance']})" for n in gnodes],
            colors=[
                (220, 40, 40)
                if n["id"] in states_on_path
                else ((40, 160, 40) if n["goal"] else (120, 120, 120))
                for n in gnodes
            ],
        ),
        static=True,
    )
    rec.log(
        "graph",
        rr.GraphEdges(
            edges=[(f"s{e['source']}", f"s{e['target']}") for e in graph["edges"]], graph_type="directed"
        ),
        static=True,
    )


def _log_attempts(rr, rec, tree: dict) -> int:
    k = 0
    for n in tree["nodes"]:
        for e in n.get("edges", []):
            rec.set_time("attempt", sequence=k)
            params = e.get("params") or {}
            pose = (params.get("grasp") or {}).get("tcp") or (params.get("placement") or {}).get("tcp")
            v = e.get("violation")
            label = f"{n['name']}: {e['action']} ({'ok' if v is None else v['kind']})"
            if pose is not None:
                rec.log(
                    "attempts/pose",
                    rr.Points3D(
                        [pose["pos"]],
                        radii=0.008,
                        labels=[label],
                        colors=[(40, 160, 40) if v is None else (230, 140, 20)],
                    ),
                )
            rec.log(
                "attempts/log",
                rr.TextLog(
                    label if v is None else f"{label}: {v['detail']}", level="INFO" if v is None else "WARN"
                ),
            )
            where = (v or {}).get("where") or {}
            if where.get("pos") is not None:
                rec.log(
                    "attempts/contact",
                    rr.Points3D(
                        [where["pos"]],
                        radii=0.012,
                        colors=[(230, 30, 30)],
                        labels=[" touched ".join(where.get("geoms", []))],
                    ),
                )
            k += 1
    return k


def _log_views(
    rr, rec, world, tree: dict, width: int, height: int, max_nodes: int, reached: dict[str, float]
) -> None:
    """Every node's four views on the timeline ``node``; the plan's nodes also on ``robot_time``,
    from when the replay reaches them, so that the views follow the robot's motion."""
    from kinotamp.viz.state import pose_world
    from kinotamp.world.render import Renderer

    with Renderer(world, width, height) as r:
        for n in tree["nodes"][:max_nodes]:
            pose_world(world, n["continuous_state"])
            rec.reset_time()
            rec.set_time("node", sequence=int(n["id"]))
            if n["name"] in reached:
                rec.set_time("robot_time", duration=reached[n["name"]])
            for cam, img in r.views().items():
                rec.log(f"views/{cam}", rr.EncodedImage(contents=_jpeg(img), media_type="image/jpeg"))


class PoseRecorder:
    """Samples the moving bodies' poses and the arm's joints from a replay every ``FRAME_DT``: pass
    :meth:`on_step` as the replay's ``on_step`` (alone, or with other recorders)."""

    def __init__(self) -> None:
        self.moving: list[int] | None = None
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self.quats: list[np.ndarray] = []
        self.joints: list[np.ndarray] = []
        self.gripper: list[float] = []
        self.fixtures: list[dict[str, float]] = []  # every drawer's slide joint, m out

    def on_step(self, w: World, t: float) -> None:
        """Record the moving bodies' poses and the arm's joints at time ``t``, every ``FRAME_DT``."""
        if self.moving is None:
            m = w.model
            self.moving = _moving_bodies(m)
        if self.times and t + 1e-9 < self.times[-1] + FRAME_DT:
            return
        self.times.append(t)
        self.poses.append(w.data.xpos[self.moving].copy())
        self.quats.append(w.data.xquat[self.moving].copy())
        self.joints.append(w.arm_q)
        self.gripper.append(w.finger_opening)
        self.fixtures.append(w.drawer_positions())


def write_recording(
    run: str | Path,
    out: str | Path | None = None,
    views: bool = True,
    max_view_nodes: int = 200,
    progress: Callable[[str], None] | None = None,
    recorder: PoseRecorder | None = None,
    result: ReplayResult | None = None,
) -> Path:
    """Write ``run/run.rrd`` (or ``out``) for a finished run folder; returns its path. With
    ``recorder`` and ``result`` (a :class:`PoseRecorder` that watched a replay already run, and
    that replay's :class:`~kinotamp.search.replay.ReplayResult`) no second replay is run."""
    try:
        import rerun as rr
    except ImportError:  # pragma: no cover - a declared dependency
        raise RenderError("rerun-sdk is not installed; run 'pip install -e .' in the project") from None
    from kinotamp.search.replay import load_run, replay
    from kinotamp.world.mujoco_world import World

    run = Path(run)
    files = load_run(run)
    tree, graph = _tree_and_graph(run)
    path = Path(out) if out is not None else run / "run.rrd"
    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream("kinotamp", recording_id=f"{files.task.name}-{files.solution.get('seed', 0)}")
    world = World(files.scene)
    rec.save(str(tmp), default_blueprint=blueprint(world, files.solution))
    rec.set_log_time_enabled(False)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    moving = _log_geometry(rr, rec, world)
    _log_graphs(rr, rec, tree, graph, files.solution)
    if progress:
        progress("geometry and graphs")
    # the one continuous replay: body poses, joints, action starts
    if recorder is None or result is None:
        recorder = PoseRecorder()
        result = replay(
            files.scene, files.task, files.solution, on_step=recorder.on_step, stop_at_violation=False
        )
    _log_replay(rr, rec, world, moving, recorder, run)
    names = world.robot.arm_joints
    # the planned samples, action by action, and each action's tool path
    reached = _log_plan(rr, rec, files, result, names)
    if progress:
        progress(_replay_words(recorder, result))
    rec.reset_time()
    attempts = _log_attempts(rr, rec, tree)
    if progress:
        progress(f"{attempts} refinement attempts")
    if views:
        _log_views(rr, rec, World(files.scene), tree, 320, 240, max_view_nodes, reached)
        if progress:
            progress("node views")
    rec.flush()
    rec.disconnect()
    tmp.replace(path)
    return path


def eye(world: World, solution: dict) -> tuple[list[float], list[float]]:
    """The 3-D view's eye and the point it looks at: those of the video's framing camera
    (:func:`kinotamp.viz.video.framing_camera`), which holds the objects and their places."""
    from kinotamp.viz.video import framing_camera

    cam = framing_camera(world, solution)
    az, el = np.radians(cam.azimuth), np.radians(cam.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    target = np.asarray(cam.lookat, float)
    return (target - cam.distance * forward).tolist(), target.tolist()


def blueprint(world: World, solution: dict) -> Any:
    """The layout a recording opens with: the scene in 3-D from :func:`eye` (the tool paths in it)
    above one plot of the executed and planned joints and the finger opening, beside the hybrid
    tree, the state graph, the plan's log and the node views, on the ``robot_time`` timeline."""
    import rerun.blueprint as rrb

    from kinotamp.world.render import VIEWS

    position, target = eye(world, solution)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name="scene",
                    origin="world",
                    contents=["$origin/**", "/plan/tcp_path/**"],
                    eye_controls=rrb.EyeControls3D(position=position, look_target=target, eye_up=[0, 0, 1]),
                ),
                rrb.TimeSeriesView(
                    name="joints (executed and planned, rad) and finger opening (m)",
                    origin="plan",
                    contents=["$origin/joints/**", "$origin/commanded/**", "$origin/gripper/**"],
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.Tabs(
                    rrb.GraphView(name="hybrid tree", origin="tree"),
                    rrb.GraphView(name="state graph", origin="graph"),
                ),
                rrb.Grid(*(rrb.Spatial2DView(name=v, origin=f"views/{v}") for v in VIEWS)),
                rrb.TextLogView(name="actions", origin="plan/action"),
                row_shares=[2, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="robot_time"),
        collapse_panels=False,
    )


def _replay_words(recorder: PoseRecorder, result: ReplayResult) -> str:
    """``replay: 1701 frames, 67.0 s of robot time and 1.0 s settling``."""
    acts = sum(a.sim_seconds for a in result.actions)
    settle = max(recorder.times[-1] - acts, 0.0)
    return f"replay: {len(recorder.times)} frames, {acts:.1f} s of robot time and {settle:.1f} s settling"


def _tree_and_graph(run: Path) -> tuple[dict, dict]:
    """``run/tree.json`` and ``run/graph.json``; a missing one is a :class:`KinoTampError` naming
    the folder."""
    for f in ("tree.json", "graph.json"):
        if not (run / f).is_file():
            raise KinoTampError(f"{run / f}: missing; is {run} the output folder of 'kinotamp solve'?")
    tree = json.loads((run / "tree.json").read_text(encoding="utf-8"))
    graph = json.loads((run / "graph.json").read_text(encoding="utf-8"))
    return tree, graph


def _log_replay(
    rr: Any, rec: Any, world: World, moving: list[int], recorder: PoseRecorder, run: Path
) -> None:
    """The replay's body poses and joint values as columns on the ``robot_time`` timeline."""
    m = world.model
    times, poses, quats, joints = recorder.times, recorder.poses, recorder.quats, recorder.joints
    if recorder.moving != moving:
        raise RenderError(f"{run}: the replay's moving bodies differ from the scene's")
    if not times:
        raise RenderError(f"{run}: the replay produced no frames")
    tcol = rr.TimeColumn("robot_time", duration=np.asarray(times))
    P, Q = np.stack(poses), np.stack(quats)[:, :, [1, 2, 3, 0]]
    for i, b in enumerate(moving):
        rec.send_columns(
            _body_path(m, b),
            indexes=[tcol],
            columns=rr.Transform3D.columns(translation=P[:, i], quaternion=Q[:, i]),
        )
    J = np.stack(joints)
    names = world.robot.arm_joints
    for j, name in enumerate(names):
        rec.send_columns(f"plan/joints/{name}", indexes=[tcol], columns=rr.Scalars.columns(scalars=J[:, j]))
    if recorder.gripper:
        rec.send_columns(
            "plan/gripper/opening",
            indexes=[tcol],
            columns=rr.Scalars.columns(scalars=np.asarray(recorder.gripper)),
        )
    for name in recorder.fixtures[0] if recorder.fixtures else ():
        rec.send_columns(
            f"plan/fixtures/{name}",
            indexes=[tcol],
            columns=rr.Scalars.columns(scalars=np.asarray([f[name] for f in recorder.fixtures])),
        )


PATH_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75), (23, 190, 207))


def _log_plan(
    rr: Any, rec: Any, files: RunFiles, result: ReplayResult, names: tuple[str, ...]
) -> dict[str, float]:
    """Each planned action: its start (with the replay's verdict), its commanded joint samples and
    finger opening, and its tool path (unlabelled, a colour per action: the action's name is in
    ``plan/action``). Returns the robot time at which the replay reaches each tree node of the plan."""
    import mujoco

    from kinotamp.search.replay import segments_from_dict
    from kinotamp.world.mujoco_world import World

    t0 = 0.0
    fk = World(files.scene)
    reached = {"h0": 0.0}
    g_t: list[float] = []
    g_v: list[float] = []
    for i, (a, verdict) in enumerate(zip(files.solution["actions"], result.actions)):
        rec.set_time("robot_time", duration=t0)
        rec.log(
            "plan/action",
            rr.TextLog(
                f"{i + 1}. {a['action']}" + ("" if verdict.ok else f": {verdict.violation}"),
                level="INFO" if verdict.ok else "WARN",
            ),
        )
        segs = segments_from_dict(a, len(names), f"actions[{i}]")
        ts, qs, tcp = [], [], []
        t = t0
        for s in segs:
            tr = s.trajectory
            ts.append(t + np.arange(len(tr.q)) * tr.dt)
            qs.append(tr.q)
            g_t += [t, t + tr.duration]
            g_v += [s.gripper, s.gripper]
            for q in tr.waypoints:
                fk.set_arm(q)
                mujoco.mj_kinematics(fk.model, fk.data)
                tcp.append(fk.tcp_pose()[0])
            t += tr.duration
        if qs:
            tq, qq = np.concatenate(ts), np.concatenate(qs)
            step = max(1, int(round(FRAME_DT / segs[0].trajectory.dt)))
            for j, name in enumerate(names):
                rec.send_columns(
                    f"plan/commanded/{name}",
                    indexes=[rr.TimeColumn("robot_time", duration=tq[::step])],
                    columns=rr.Scalars.columns(scalars=qq[::step, j]),
                )
            rec.log(
                f"plan/tcp_path/{i}",
                rr.LineStrips3D([np.asarray(tcp)], radii=0.003, colors=[PATH_COLOURS[i % len(PATH_COLOURS)]]),
                static=True,
            )
        t0 = t0 + verdict.sim_seconds if not segs else t
        if a.get("node"):
            reached[a["node"]] = t0
    _send_scalars(rr, rec, "plan/gripper/commanded", g_t, g_v)
    return reached


def _send_scalars(rr: Any, rec: Any, path: str, times: list[float], values: list[float]) -> None:
    """``values`` at ``times`` (robot time) as one scalar column, where there are any."""
    if times:
        rec.send_columns(
            path,
            indexes=[rr.TimeColumn("robot_time", duration=np.asarray(times))],
            columns=rr.Scalars.columns(scalars=np.asarray(values)),
        )
