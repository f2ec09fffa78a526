"""The bookkeeping of one search: the nodes it makes and what it counts of them, the progress
reports, the checkpoints, the rendered views a guide asks for, and the time left.

:class:`Bookkeeping` is the base of :class:`~kinotamp.search.planner.Planner`, whose set-up
gives it the attributes declared below; it holds no search decision. The loop that makes the
decisions is :mod:`kinotamp.search.planner`, the replanning :mod:`kinotamp.search.replanning`.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from kinotamp.config import PlannerConfig
from kinotamp.domains.registry import DomainSpec, goal_scene_for_task
from kinotamp.model import STAGES, Attempt, Guide, HybridNode, HybridTree
from kinotamp.search.expand import RefineOutcome
from kinotamp.search.solution import Progress, SearchStats
from kinotamp.stopwatch import Stopwatch
from kinotamp.symbolic.graph import StateGraph
from kinotamp.symbolic.pddl import Task
from kinotamp.world.mujoco_world import World
from kinotamp.world.scene import Scene

if TYPE_CHECKING:
    from kinotamp.world.render import Renderer

__all__ = ["Bookkeeping"]


class Bookkeeping:
    """The records of one search: its tree, its stats and clock, its progress reports,
    checkpoints and views. The planner's set-up assigns every attribute declared here."""

    config: PlannerConfig
    task: Task
    scene: Scene
    domain: DomainSpec
    graph: StateGraph
    world: World
    tree: HybridTree
    guide: Guide
    stats: SearchStats
    clock: Stopwatch
    t0: float
    deadline: float
    progress: Callable[[Progress], None] | None
    checkpoint: Callable[[HybridTree, SearchStats], None] | None
    checkpoint_every: float
    stop_requested: Callable[[], bool] | None
    _last_checkpoint: float
    _state_nodes: Counter[int]  # discrete state -> nodes of the tree in it
    _renderer: Renderer | None
    _views: dict[int, dict]
    _goal_views: dict | None

    def time_left(self) -> float:
        """Seconds left before the search's deadline (negative once past it)."""
        return self.deadline - time.perf_counter()

    # -- views ----------------------------------------------------------------------------------

    def _render(self, snapshot) -> dict:
        from kinotamp.world.render import Renderer

        renderer = self._renderer
        if renderer is None:
            v = self.config.vlm
            renderer = self._renderer = Renderer(self.world, v.image_width, v.image_height)
        self.world.restore(snapshot)
        return renderer.views()

    def _node_views(self, node: HybridNode) -> dict:
        if node.id not in self._views:
            t = time.perf_counter()
            self._views[node.id] = self._render(node.snapshot)
            self.stats.stages["render"] += time.perf_counter() - t
            self.stats.stages["guide"] -= time.perf_counter() - t  # rendered while the guide waits
        return self._views[node.id]

    def _goal_scene_views(self):
        if self._goal_views is None:
            from kinotamp.world.render import Renderer

            t = time.perf_counter()
            gs = goal_scene_for_task(self.domain, self.task, self.scene)
            if gs is None:
                return None
            w = World(gs)
            v = self.config.vlm
            with Renderer(w, v.image_width, v.image_height) as r:
                self._goal_views = r.views()
            self.stats.stages["render"] += time.perf_counter() - t
            self.stats.stages["guide"] -= time.perf_counter() - t
        return self._goal_views

    # -- nodes and counts -------------------------------------------------------------------

    def _make_node(self, state: int, snapshot, parent: HybridNode | None, action: str | None, params: dict):
        w = self.world
        w.restore(snapshot)
        node = HybridNode(
            id=len(self.tree),
            state=state,
            atoms=self.graph.states[state],
            objects={n: w.object_poses()[n].tolist() for n in w.object_names},
            robot=w.arm_q.tolist(),
            gripper=w.finger_opening,
            fixtures=w.drawer_positions(),
            parent=None if parent is None else parent.id,
            action=action,
            params=params,
            depth=0 if parent is None else parent.depth + 1,
            distance=self.graph.distance[state],
            snapshot=snapshot,
        )
        self._state_nodes[state] += 1
        self.stats.node_seconds.append(time.perf_counter() - self.t0)
        return self.tree.add(node)

    def _notify(self, node: HybridNode, message: str) -> None:
        if self.progress is not None:
            self.progress(
                Progress(
                    time.perf_counter() - self.t0,
                    len(self.tree),
                    node.depth,
                    node.distance,
                    self.stats.backtracks,
                    message,
                )
            )

    def _closed_states(self, node: HybridNode) -> set[int]:
        """The discrete states the tree does not enter from ``node``: those its branch has been in
        more than ``max_revisits`` times, and those holding ``max_state_nodes`` nodes already
        (goals excepted, where a settled scene may still be missing)."""
        cfg = self.config
        seen = Counter(n.state for n in self.tree.path_to(node.id))
        closed = {s for s, c in seen.items() if c > cfg.max_revisits}
        if cfg.max_state_nodes:
            closed |= {
                s
                for s, c in self._state_nodes.items()
                if c >= cfg.max_state_nodes and not self.graph.is_goal(s)
            }
        return closed

    def _charge_motion_stages(self, outcomes: Sequence[RefineOutcome], wall: float) -> None:
        """Split ``wall``, the time a batch of refinements took, over the motion stages in
        proportion to the CPU time the refinements spent in each."""
        self.stats.stages["simulation"] -= wall
        cpu: defaultdict[str, float] = defaultdict(float)
        for o in outcomes:
            for k, v in o.refinement.times.items():
                cpu[k] += v
        total = sum(cpu.values()) or 1.0
        for k in STAGES:
            self.stats.refinement_cpu[k] += cpu[k]
            self.stats.stages[k] += wall * cpu[k] / total

    def _record_outcomes(self, node: HybridNode, outcomes: Sequence[RefineOutcome]) -> list[HybridNode]:
        """Record every outcome as an attempt at ``node`` and make a child of each consistent one."""
        children = []
        for o in outcomes:
            ref = o.refinement
            self.stats.refinements += 1
            self.stats.sim_seconds += ref.sim_seconds
            att = Attempt(
                o.job.action,
                o.job.target_state,
                o.job.round,
                ref.params,
                ref.violation,
                motion_cost=ref.motion_cost,
                sim_seconds=ref.sim_seconds,
            )
            node.attempts.append(att)
            if ref.ok:
                self.stats.feasible_refinements += 1
                child = self._make_node(o.job.target_state, o.snapshot, node, o.job.action, ref.params)
                child.refinement = ref
                att.child = child.id
                children.append(child)
            elif ref.violation is not None:
                self.stats.violations[ref.violation.kind.value] += 1
                self.stats.failure_seconds[ref.violation.kind.value] += sum(ref.times.values())
        return children

    def _stats_now(self) -> SearchStats:
        self.stats.nodes = len(self.tree)
        self.stats.wall = time.perf_counter() - self.t0
        self.stats.guide = {"name": self.guide.name, **self.guide.stats.to_dict()}
        return self.stats

    def _stop_asked(self) -> bool:
        """Whether a stop was asked for from outside (see ``stop_requested``)."""
        return self.stop_requested is not None and bool(self.stop_requested())

    def _maybe_checkpoint(self, force: bool = False) -> None:
        if self.checkpoint is None:
            return
        now = time.perf_counter()
        if force or now - self._last_checkpoint >= self.checkpoint_every:
            self.clock.lap("bookkeeping")
            self.checkpoint(self.tree, self._stats_now())
            self._last_checkpoint = time.perf_counter()
            self.clock.lap("bookkeeping")
