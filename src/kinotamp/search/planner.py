"""The hybrid state tree search (the paper's Sec. IV-B and IV-C) and ``kinotamp.solve``.

From the root h0 = (s0, x0) it expands the current node (refining the outgoing actions of s_t in
the state graph: all of them, or nearest-to-goal first until one is consistent), lets the guide
pick one consistent successor, and goes on. When a node has no
successor, its refinement is retried (new samples) up to ``retries`` times; then the guide picks a
node to back up to and the search resumes there with a fresh retry budget. It stops at a node of
a goal state whose simulated state satisfies the PDDL goal (solved), when no node can be resumed
any more (exhausted), at the timeout, or when it is interrupted (``KeyboardInterrupt``, or a signal
the caller turns into :class:`Interrupted`): then it closes its workers and returns the tree it has
grown, with the status ``interrupted``.

Time: the whole run, K* included, is held to ``PlannerConfig.timeout``. K* gets at most the time
left, each batch of refinement jobs the time left (a job still running then is abandoned and its
worker process ended), and a guide the deadline (``GuideContext.deadline``) for its model calls.
An optional ``checkpoint(tree, stats)`` callback is called with the search so far every
``checkpoint_every`` seconds, between expansions.
"""

from __future__ import annotations

import time
import warnings
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from kinotamp.config import PlannerConfig
from kinotamp.domains.registry import (
    check_scene_against,
    domain_for_pddl,
    get_binding,
    goal_scene_for_task,
    robot_mismatch,
    scene_for_task,
)
from kinotamp.errors import KinoTampWarning, PlannerTimeoutError, SceneError
from kinotamp.model import (
    STAGES,
    Atom,
    Attempt,
    Choice,
    Guide,
    GuideContext,
    HybridNode,
    HybridTree,
    Refinement,
    ViolationKind,
)
from kinotamp.search.expand import RefineJob, job_seed, make_expander
from kinotamp.stopwatch import Stopwatch
from kinotamp.symbolic.graph import StateGraph, merge_plans, start_state_graph
from kinotamp.symbolic.pddl import Task, load_task
from kinotamp.world.abstraction import disagreement
from kinotamp.world.mujoco_world import World
from kinotamp.world.scene import Scene

if TYPE_CHECKING:
    from kinotamp.domains.binding import Binding
    from kinotamp.model import Snapshot
    from kinotamp.symbolic.replan import ReplanQuery
    from kinotamp.symbolic.topk import TopKJob, TopKResult
    from kinotamp.world.render import Renderer

__all__ = [
    "SolveStatus",
    "PlanStep",
    "SearchStats",
    "Solution",
    "Progress",
    "Planner",
    "solve",
    "make_guide",
    "goal_missing",
    "solution_document",
    "Interrupted",
]

MAIN_STAGES = ("setup", "symbolic", *STAGES, "guide", "render", "bookkeeping")


class SolveStatus(str, Enum):
    """How a search ended."""

    SOLVED = "solved"
    TIMEOUT = "timeout"  # the time limit came first
    EXHAUSTED = "exhausted"  # no node could be resumed any more
    INTERRUPTED = "interrupted"  # stopped from outside (SIGINT, SIGTERM); the tree is what was grown


class Interrupted(KeyboardInterrupt):
    """A stop asked for from outside the search, e.g. raised by a signal handler; ``signum``
    names the signal. The planner treats it like ``KeyboardInterrupt``: it stops and returns."""

    def __init__(self, signum: int = 2) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


@dataclass(slots=True)
class PlanStep:
    """One action of a solution: the tree node it leads to and its refinement."""

    index: int
    action: str
    node: int  # the tree node it leads to
    refinement: Refinement

    def to_dict(self) -> dict:
        """The step as JSON data for solution.json (continuous parameters and timed trajectories)."""
        r = self.refinement
        return {
            "index": self.index,
            "action": self.action,
            "node": f"h{self.node}",
            **r.to_dict(trajectories=True),
        }


@dataclass(slots=True)
class SearchStats:
    """Counts and times of one search (stats.json)."""

    wall: float = 0.0
    stages: dict[str, float] = field(default_factory=lambda: dict.fromkeys(MAIN_STAGES, 0.0))
    refinement_cpu: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    nodes: int = 0
    expansions: int = 0
    refinements: int = 0
    feasible_refinements: int = 0
    retries: int = 0
    backtracks: int = 0
    replans: int = 0  # symbolic replanning calls from reached states
    graph_extensions: list[dict] = field(default_factory=list)
    violations: dict[str, int] = field(default_factory=lambda: {k.value: 0 for k in ViolationKind})
    sim_seconds: float = 0.0
    plans: int = 0
    graph_nodes: int = 0
    graph_edges: int = 0
    workers: int = 1
    guide: dict = field(default_factory=dict)
    interrupted_by: str | None = None  # the error a stop came out as, where it did not come as one
    refused_actions: dict[str, str] = field(default_factory=dict)  # taken out before planning: why
    warnings: list[str] = field(default_factory=list)  # what the search went on despite

    @property
    def accounted(self) -> float:
        """The fraction of the wall time the stages account for."""
        return sum(self.stages.values()) / self.wall if self.wall > 0 else 1.0

    def to_dict(self) -> dict:
        """The stats as JSON data."""
        return {
            "wall_s": round(self.wall, 4),
            "stages_s": {k: round(v, 4) for k, v in self.stages.items()},
            "accounted_fraction": round(self.accounted, 4),
            "refinement_cpu_s": {k: round(v, 4) for k, v in self.refinement_cpu.items()},
            "nodes": self.nodes,
            "expansions": self.expansions,
            "refinements": self.refinements,
            "feasible_refinements": self.feasible_refinements,
            "retries": self.retries,
            "backtracks": self.backtracks,
            "replans": self.replans,
            "graph_extensions": list(self.graph_extensions),
            "violations": dict(self.violations),
            "simulated_s": round(self.sim_seconds, 3),
            "plans": self.plans,
            "graph_nodes": self.graph_nodes,
            "graph_edges": self.graph_edges,
            "workers": self.workers,
            "guide": self.guide,
            **({"interrupted_by": self.interrupted_by} if self.interrupted_by else {}),
            **({"refused_actions": dict(self.refused_actions)} if self.refused_actions else {}),
            **({"warnings": list(self.warnings)} if self.warnings else {}),
        }


@dataclass(slots=True)
class Solution:
    """What a search returns: status, plan steps, tree, stats and the inputs it used."""

    status: SolveStatus
    steps: list[PlanStep]
    tree: HybridTree
    stats: SearchStats
    final_node: int | None
    goal_missing: list[str]  # goal atoms the final simulated state lacks (empty when solved)
    task: Task
    scene: Scene
    graph: StateGraph
    config: PlannerConfig

    @property
    def solved(self) -> bool:
        """True when the search reached the goal."""
        return self.status is SolveStatus.SOLVED

    @property
    def actions(self) -> list[str]:
        """The plan's ground actions in order."""
        return [s.action for s in self.steps]

    def to_dict(self) -> dict:
        """``solution.json``: every action with its continuous parameters, timed joint
        trajectories and gripper commands, ready for a robot executor."""
        final = None if self.final_node is None else self.tree[self.final_node]
        return solution_document(
            self.task,
            self.scene,
            self.config,
            self.status.value,
            [(s.action, s.refinement, s.node) for s in self.steps],
            None if final is None else final.to_dict()["continuous_state"],
            self.goal_missing,
        )


def solution_document(
    task: Task,
    scene: Scene,
    config: PlannerConfig,
    status: str,
    steps: Iterable[tuple],
    final_state: Snapshot | None,
    missing: Iterable[str],
) -> dict:
    """The ``solution.json`` document: ``steps`` are (action, Refinement[, tree node]) tuples."""
    robot = scene.robot
    actions = []
    for i, step in enumerate(steps):
        action, ref = step[0], step[1]
        node = {"node": f"h{step[2]}"} if len(step) > 2 else {}
        actions.append({"index": i, "action": action, **node, **ref.to_dict(trajectories=True)})
    return {
        "format": "kinotamp-solution/1",
        "status": status,
        "domain": task.domain_name,
        "problem": task.name,
        "robot": robot,
        "arm_joints": list(_arm_joints(robot)),
        "gripper": "finger opening per finger, m (0 closes with a bounded force)",
        "control_dt": config.motion.control_dt,
        "seed": config.seed,
        "actions": actions,
        "final_state": final_state,
        "goal_missing": missing,
    }


def _arm_joints(robot: str) -> tuple[str, ...]:
    from kinotamp.world.robots import robot_spec

    return robot_spec(robot).arm_joints


@dataclass(frozen=True, slots=True)
class Progress:
    """One progress report of a running search."""

    elapsed: float
    nodes: int
    depth: int
    distance: int | None
    backtracks: int
    message: str


def goal_missing(
    task: Task, binding: Binding, world: World, snapshot: Snapshot | None, atoms: frozenset[str]
) -> list[str]:
    """Goal atoms that the simulated state ``snapshot`` (for geometric predicates) or the discrete
    state ``atoms`` (for the others) does not satisfy; empty when the goal holds."""
    assert snapshot is not None  # a node of this search, not one read from JSON
    world.restore(snapshot)
    observed = binding.abstract(world)
    geometric = set(binding.GEOMETRIC)

    def holds(atom: str) -> bool:
        pred = Atom.parse(atom).pred
        return atom in (observed if pred in geometric else atoms)

    missing = [a for a in sorted(task.goal_pos) if not holds(a)]
    missing += [f"(not {a})" for a in sorted(task.goal_neg) if holds(a)]
    return missing


def make_guide(config: PlannerConfig) -> Guide:
    """The guide ``config.guide`` names: heuristic, bfs, vlm, or an installed one."""
    if config.guide == "heuristic":
        from kinotamp.guide.heuristic import HeuristicGuide

        return HeuristicGuide()
    if config.guide == "bfs":
        from kinotamp.guide.bfs import BFSGuide

        return BFSGuide()
    if config.guide != "vlm":  # an installed guide: its entry point names a Guide class
        from importlib.metadata import entry_points

        from kinotamp.config import GUIDE_ENTRY_POINTS

        (ep,) = [e for e in entry_points(group=GUIDE_ENTRY_POINTS) if e.name == config.guide]
        return ep.load()()
    from kinotamp.guide.vlm import VLMGuide

    return VLMGuide(config.vlm)


class Planner:
    """One search, set up (task, graph, world, guide, workers) before it runs."""

    def __init__(
        self,
        task: Task,
        scene: Scene,
        config: PlannerConfig = PlannerConfig(),
        graph: StateGraph | None = None,
        guide: Guide | None = None,
        progress: Callable[[Progress], None] | None = None,
        domain_text: str = "",
        problem_text: str = "",
        started: float | None = None,
        checkpoint: Callable[[HybridTree, SearchStats], None] | None = None,
        checkpoint_every: float = 5.0,
        stop_requested: Callable[[], bool] | None = None,
    ) -> None:
        self._topk_job: TopKJob | None = None  # K* still running in the background (see start_state_graph)
        self.t0 = time.perf_counter() if started is None else started
        self.deadline = self.t0 + config.timeout
        self.checkpoint = checkpoint
        self.checkpoint_every = checkpoint_every
        self.stop_requested = stop_requested
        self._last_checkpoint = -1e18
        self.stats = SearchStats()
        self.clock = Stopwatch(self.stats.stages, start=self.t0)  # reading the files counts as set-up
        self.task, self.scene, self.config = task, scene, config
        self.domain = domain_for_pddl(task.domain_name, scene.domain)
        self.binding = get_binding(self.domain, task)
        check_scene_against(scene, task, self.domain)
        mismatch = robot_mismatch(scene, self.domain)
        if mismatch:
            self.stats.warnings.append(mismatch)
            warnings.warn(mismatch, KinoTampWarning, stacklevel=2)
        # refused before any sampling: ground actions no motion can carry out (a body on itself)
        self.task = task = task.without(self.binding.impossible_actions(task))
        self.stats.refused_actions = dict(task.refused)
        self.clock.lap("setup")
        if graph is None:
            graph = self._start_topk()
        try:
            self._set_up(graph, guide, progress, domain_text, problem_text)
        except BaseException:
            if self._topk_job is not None:  # nothing of the planner outlives a failed set-up
                self._topk_job.cancel()
            raise

    def _start_topk(self) -> StateGraph:
        """Start K* (in the background where it takes longer than ``topk_wait``); the graph of its
        first plans, or of a satisficing plan where K* has not finished within the wait."""
        config = self.config
        left = self.time_left()
        if left <= 0:
            raise PlannerTimeoutError(f"the time limit of {config.timeout:g} s was spent before K* ran")
        budget = min(config.topk_timeout, left)
        wait = min(config.topk_wait, budget)
        # a satisficing plan where K* has not finished within the wait: with what time is left
        first, self._topk_job = start_state_graph(
            self.task, config.k, budget, wait, satisficing=max(0.0, min(30.0, left - wait))
        )
        return first.graph

    def _set_up(
        self,
        graph: StateGraph,
        guide: Guide | None,
        progress: Callable[[Progress], None] | None,
        domain_text: str,
        problem_text: str,
    ) -> None:
        """The rest of the set-up: the world (checked against :init), the guide, the tree, the
        guide's context and the expander."""
        task, scene, config = self.task, self.scene, self.config
        self.graph = graph
        self.stats.plans = len(graph.plans)
        self.stats.graph_nodes = len(graph)
        self.stats.graph_edges = len(graph.edges)
        self.clock.lap("symbolic")
        self.world = World(scene)
        off = disagreement(self.binding.abstract(self.world), task.init, self.binding.GEOMETRIC)
        if off:
            raise SceneError(
                f"{scene.source or 'scene'}: the initial scene disagrees with the problem's :init on "
                f"{', '.join(off)} (+: true in the scene only, -: in the problem only)"
            )
        self.guide = guide if guide is not None else make_guide(config)
        self.progress = progress
        self.tree = HybridTree()
        self._asked: set = set()  # (graph node, ReplanQuery) pairs already put to the replanner
        self._state_nodes: Counter[int] = Counter()  # discrete state -> nodes of the tree in it
        # place pattern -> the most objects geometry found room for there (see _learn_capacity)
        self._capacity: dict[str, int] = {}
        self._renderer: Renderer | None = None
        self._views: dict[int, dict] = {}
        self._goal_views: dict | None = None
        self.ctx = GuideContext(
            self.tree,
            graph,
            domain_text,
            problem_text,
            self._node_views,
            self._goal_scene_views,
            frozenset(self.world.object_names),
            self.deadline,
        )
        self.expander = make_expander(
            self.world, scene, self.domain, self.binding, config.motion, config.worker_count
        )
        self.stats.workers = config.worker_count if config.worker_count > 1 else 1
        self.clock.lap("setup")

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

    # -- the search -----------------------------------------------------------------------------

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
            parent=None if parent is None else parent.id,
            action=action,
            params=params,
            depth=0 if parent is None else parent.depth + 1,
            distance=self.graph.distance[state],
            snapshot=snapshot,
        )
        self._state_nodes[state] += 1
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

    def goal_missing(self, node: HybridNode) -> list[str]:
        """The goal atoms ``node``'s simulated and discrete states do not satisfy."""
        return goal_missing(self.task, self.binding, self.world, node.snapshot, node.atoms)

    def _settled_goal_missing(self, node: HybridNode) -> list[str]:
        """A goal node counts only once its scene has settled (``SETTLE_S`` under the execution
        monitors, every object at rest) and the goal holds in the settled state."""
        from kinotamp.motion.execute import SETTLE_S, settle

        assert node.snapshot is not None  # a node of this search, not one read from JSON
        self.world.restore(node.snapshot)
        v, log = settle(self.world, SETTLE_S)
        self.stats.sim_seconds += log.sim_seconds
        if v is not None:
            self.stats.violations[v.kind.value] += 1
            node.notes.append(f"the final scene did not settle: {v.detail}")
            return [f"(settled: {v.cause.value if v.cause else v.kind.value})"]
        return goal_missing(self.task, self.binding, self.world, self.world.snapshot(), node.atoms)

    def _candidates(self, node: HybridNode) -> list[list]:
        """The out-edges of ``node``'s discrete state worth refining, in the batches they are
        refined in: one batch with ``expansion="all"``; when lazy, nearest-to-goal first (the
        actions a guide deferred here last), ``lazy_batch`` edges of a distance level at a time
        (0: the whole level). An edge back into a discrete state this branch has already been in
        often enough goes round a loop (stack, unstack, stack...) and is left out, and so is one into
        a discrete state that already holds ``max_state_nodes`` nodes of the tree."""
        closed = self._closed_states(node)
        edges = [e for e in self.graph.out_edges(node.state) if e.target not in closed]
        if not self.config.lazy:
            return [edges] if edges else []
        far = 10**9
        levels: dict[tuple[bool, int], list] = {}
        for e in edges:
            d = self.graph.distance[e.target]
            levels.setdefault((e.action in node.deferred, far if d is None else d), []).append(e)
        batches = []
        for key in sorted(levels):
            level = levels[key]
            size = self.config.lazy_batch or len(level)
            batches += [level[i : i + size] for i in range(0, len(level), size)]
        return batches

    def _expand(self, node: HybridNode, batches: list[list]) -> list[HybridNode]:
        """One expansion round at ``node``: refine the candidate actions batch by batch until a
        batch gives a consistent successor; the children made."""
        cfg = self.config
        round_ = node.total_rounds
        node.rounds += 1
        node.total_rounds += 1
        self.stats.expansions += 1
        children = []
        for k, batch in enumerate(batches):
            if k and self.time_left() <= 0:  # the time limit, held inside an expansion too
                break
            assert node.snapshot is not None
            jobs = [
                RefineJob(
                    node.id,
                    e.action,
                    e.target,
                    self.graph.states[e.target],
                    node.snapshot,
                    job_seed(cfg.seed, node.id, e.action, round_),
                    round_,
                )
                for e in batch
            ]
            children += self._refine(node, jobs)
            if children:
                break
        self.stats.nodes = len(self.tree)
        return children

    def _refine(self, node: HybridNode, jobs: list[RefineJob]) -> list[HybridNode]:
        """Run ``jobs`` from ``node``, record every attempt, and make a child of each consistent one."""
        self.clock.lap("bookkeeping")
        outcomes = self.expander.run(jobs, self.deadline)
        wall = self.clock.lap("simulation")  # provisional: split over the motion stages below
        self.stats.stages["simulation"] -= wall
        cpu: defaultdict[str, float] = defaultdict(float)
        for o in outcomes:
            for k, v in o.refinement.times.items():
                cpu[k] += v
        total = sum(cpu.values()) or 1.0
        for k in STAGES:
            self.stats.refinement_cpu[k] += cpu[k]
            self.stats.stages[k] += wall * cpu[k] / total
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
        self.clock.lap("bookkeeping")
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

    def run(self) -> Solution:
        """Run the search to its end (solved, exhausted, out of time, interrupted); the solution."""
        cfg = self.config
        abandon = True  # unless the search ends by itself in time, jobs still running are not waited for
        try:
            try:
                status, final, missing = self._search()
                abandon = self.time_left() <= 0
            except KeyboardInterrupt:
                if not len(self.tree):
                    raise
                status, final, missing = SolveStatus.INTERRUPTED, None, []
            except Exception as exc:
                # A signal handler's exception raised inside a compiled library can come out as
                # another error (numpy, for one, can swallow it mid-conversion and the caller then
                # fails on what it got back). Once a stop was asked for, any error is taken to be
                # the stop; without a stop request an error stays an error.
                if not self._stop_asked() or not len(self.tree):
                    raise
                self.stats.interrupted_by = f"{type(exc).__name__}: {exc}"
                status, final, missing = SolveStatus.INTERRUPTED, None, []
            if final is None and status is not SolveStatus.SOLVED:
                best = min(
                    self.tree.nodes, key=lambda n: (n.distance if n.distance is not None else 10**6, -n.depth)
                )
                missing = self.goal_missing(best)
                final = best.id
            steps = []
            if status is SolveStatus.SOLVED and final is not None:
                for i, n in enumerate(self.tree.path_to(final)[1:]):
                    assert n.action is not None and n.refinement is not None  # every node but the root
                    steps.append(PlanStep(i, n.action, n.id, n.refinement))
            self.clock.lap("bookkeeping")
        finally:
            if self._topk_job is not None:
                self._topk_job.cancel()
            self.expander.close(abandon=abandon)
            if self._renderer is not None:
                self._renderer.close()
            self.clock.lap("bookkeeping")
        self._stats_now()
        return Solution(
            status, steps, self.tree, self.stats, final, missing, self.task, self.scene, self.graph, cfg
        )

    def _search(self) -> tuple[SolveStatus, int | None, list[str]]:
        """The search loop; returns (status, final node or None, goal atoms missing)."""
        root = self._make_node(self.graph.init, self.world.snapshot(), None, None, {})
        current = root
        missing: list[str] = []
        self._notify(root, f"search starts: {len(self.graph)} discrete states, {self.stats.plans} plans")
        self._maybe_checkpoint(force=True)
        while True:
            if self.time_left() <= 0:
                return SolveStatus.TIMEOUT, None, missing
            if self._stop_asked():  # a stop whose exception some library swallowed
                return SolveStatus.INTERRUPTED, None, missing
            self._maybe_checkpoint()
            self._poll_topk()
            node = current
            if self.graph.is_goal(node.state):
                missing = self._settled_goal_missing(node)
                self.clock.lap("simulation")
                if not missing:
                    self._notify(node, f"goal reached at {node.name}")
                    return SolveStatus.SOLVED, node.id, missing
                node.exhausted = True
                node.backtracked_to = self.config.max_backtracks
            else:
                batches = self._candidates(node)
                children = self._expand(node, batches) if batches else []
                if self.time_left() <= 0:
                    return SolveStatus.TIMEOUT, None, missing
                after = self._after_expansion(node, bool(batches), children)
                if after is not None:
                    current = after
                    continue
            back = self._backtrack_from(node)
            if back is None:
                return SolveStatus.EXHAUSTED, None, missing
            current = back

    def _after_expansion(
        self, node: HybridNode, had_candidates: bool, children: list[HybridNode]
    ) -> HybridNode | None:
        """Where the search goes after expanding ``node``: the successor the guide chooses among
        ``children``; ``node`` again for a retry or after a replanning that gave it a new edge;
        None (``node`` exhausted) to backtrack."""
        cfg = self.config
        if children:
            choice = self._ask(
                partial(self.guide.choose_successor, self.ctx, node, children),
                partial(_nearest_child, children),
            )
            current = self.tree[choice.node]
            fb = " (fallback)" if choice.fallback else ""
            current.notes.append(
                f"successor chosen by {self.guide.name}{fb} among "
                f"{', '.join(c.name for c in children)}: {choice.reason}"
            )
            self._notify(current, f"{current.action}  -> {current.name}")
            return current
        if had_candidates and node.rounds <= cfg.retries:
            self.stats.retries += 1
            self._notify(node, f"no successor at {node.name}: retry {node.rounds}/{cfg.retries}")
            return node
        if self._replan_from(node, "its actions failed in every retry"):
            return node
        node.exhausted = True
        return None

    def _backtrack_from(self, node: HybridNode) -> HybridNode | None:
        """The node the guide backtracks to from ``node`` (reset for new rounds), or where no node
        is left to backtrack to, the one a replanning from anywhere resumes; None when neither."""
        cfg = self.config
        candidates = [
            n
            for n in self.tree.nodes
            if n.id != node.id
            and n.backtracked_to < cfg.max_backtracks
            and not (self.graph.is_goal(n.state) and n.exhausted)
        ]
        if not candidates:
            return self._replan_anywhere()
        feedback = [
            a.violation for a in node.attempts if a.violation is not None and a.round == node.total_rounds - 1
        ]
        choice = self._ask(
            partial(self.guide.choose_backtrack, self.ctx, node, candidates, feedback),
            partial(_deepest_node, candidates),
        )
        back = self.tree[choice.node]
        fb = " (fallback)" if choice.fallback else ""
        back.notes.append(f"backtracked to from {node.name} by {self.guide.name}{fb}: {choice.reason}")
        back.backtracked_to += 1
        back.deferred += [a for a in choice.avoid if a not in back.deferred]
        back.rounds = 0
        back.exhausted = False
        self.stats.backtracks += 1
        self._notify(back, f"backtrack from {node.name} to {back.name}: {choice.reason}")
        return back

    # -- replanning from failure ---------------------------------------------------------------

    def _replan_from(self, node: HybridNode, why: str) -> bool:
        """Ask the symbolic layer for a plan from ``node``'s discrete state whose first action is
        none of those tried from there; merge it into the graph. True when it added an edge at
        ``node`` (the node is then resumable); at most ``config.replans`` times per node."""
        cfg = self.config
        left = self.time_left()
        if len(node.replans) >= cfg.replans or self.graph.is_goal(node.state) or left < 1.0:
            return False
        tried = frozenset(a.action for a in node.attempts)
        queries = self._replan_queries(node, tried)
        node.replans.append({"why": why})  # counts towards the limit even where nothing is asked
        asked = self._ask_replanner(node, queries)
        if asked is None:
            return False
        q, result = asked
        record = node.replans[-1]
        record.update(
            {
                "forbidden_first": sorted(q.not_first),
                "forbidden": sorted(q.never),
                "blocked": sorted(q.blocked),
                "blocked_by": {a: sorted(o) for a, o in q.blocked_by},
                "capacity": dict(q.capacity),
                "status": result.status.value,
                "seconds": round(result.seconds, 3),
                "plan_length": len(result.plans[0]) if result.plans else 0,
            }
        )
        if not result.plans or not result.plans[0]:
            node.notes.append(
                f"replanning from here found no plan avoiding {len(tried)} tried actions "
                f"({result.status.value}: {result.detail})"
            )
            return False
        return self._extend_graph_at(node, why, result.plans[0], result.seconds, record)

    def _replan_queries(self, node: HybridNode, tried: frozenset[str]) -> list[ReplanQuery]:
        """The replanning queries from ``node``, strictest first."""
        from kinotamp.symbolic.replan import ReplanQuery

        # What geometry refused here (tried, never refined): first asked to be avoided everywhere in
        # the new plan, since forbidding it only as the first step invites a detour that comes
        # straight back to it (stack b c, unstack b c, the same put-down); where that leaves no plan
        # (the goal needs the action), only as the first step.
        refused = frozenset(a for a in tried if not any(b.feasible for b in node.attempts if b.action == a))
        here = self.graph.states[node.state]
        tried = tried | self._loops_back(node)
        self._learn_capacity(node, here, refused)
        caps = tuple(sorted(self._capacity.items()))
        queries = [ReplanQuery(here, not_first=tried, never=refused, capacity=caps)]
        if refused:
            # refused while the objects they ran into stand where they stood (where the failures
            # name any), or until something is taken from where they put things; then first only
            blockers = self._blockers(node, refused)
            if blockers:
                queries.append(ReplanQuery(here, not_first=tried, blocked_by=blockers, capacity=caps))
            queries += [
                ReplanQuery(here, not_first=tried, blocked=refused, capacity=caps),
                ReplanQuery(here, not_first=tried, capacity=caps),
            ]
        if caps:  # a cap learned on another branch may be too tight here: last, the plain question
            queries.append(ReplanQuery(here, not_first=tried))
        return queries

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

    def _loops_back(self, node: HybridNode) -> frozenset[str]:
        """The actions from ``node``'s discrete state into one the tree does not enter from there
        (:meth:`_closed_states`; they are not refined, see :meth:`_candidates`): not wanted as a new
        plan's first step either."""
        here = self.graph.states[node.state]
        closed = {self.graph.states[s] for s in self._closed_states(node)}
        return frozenset(a.name for a in self.task.actions if a.applicable(here) and a.apply(here) in closed)

    def _ask_replanner(
        self, node: HybridNode, queries: list[ReplanQuery]
    ) -> tuple[ReplanQuery, TopKResult] | None:
        """Put the queries not yet asked at ``node`` to the replanner until one gives a plan; the
        last query looked at and the last result, or None when none was asked."""
        from kinotamp.symbolic.replan import replan

        result = None
        q = queries[-1]
        for q in queries:
            if (node.state, q) in self._asked or self.time_left() < 1.0:
                continue
            self._asked.add((node.state, q))
            self.clock.lap("bookkeeping")
            result = replan(self.task, q, min(self.config.replan_timeout, self.time_left() / 4))
            self.clock.lap("symbolic")
            self.stats.replans += 1
            if node.replans:  # every question put, in order: its kind, the answer and its time
                node.replans[-1].setdefault("asked", []).append(
                    {
                        "query": _query_kind(q),
                        "status": result.status.value,
                        "seconds": round(result.seconds, 3),
                    }
                )
            if result.plans and result.plans[0]:
                break
        return None if result is None else (q, result)

    def _extend_graph_at(
        self, node: HybridNode, why: str, plan: Sequence[str], seconds: float, record: dict
    ) -> bool:
        """Merge a replanned ``plan`` from ``node`` into the graph; True (``node`` made resumable)
        when that gave ``node`` a new out-edge."""
        before = len(self.graph.out_edges(node.state))
        ext = self.graph.extend(node.state, plan, f"{why} at {node.name}", seconds)
        self.stats.graph_extensions.append({"node": node.id, **ext.to_dict()})
        record.update(new_edges=ext.new_edges, new_states=ext.new_states, first=plan[0])
        self._graph_grew()
        if len(self.graph.out_edges(node.state)) == before:
            return False
        node.notes.append(
            f"graph extended here ({why}): a {len(plan)}-action plan starting "
            f"'{plan[0]}', {ext.new_states} new states, {ext.new_edges} new edges"
        )
        node.exhausted, node.rounds = False, 0
        node.backtracked_to = min(node.backtracked_to, self.config.max_backtracks - 1)
        self._notify(node, f"replanned from {node.name}: {len(plan)} actions, first '{plan[0]}'")
        return True

    def _learn_capacity(self, node: HybridNode, state: frozenset[str], refused: frozenset[str]) -> None:
        """Remember, per place pattern, the fewest objects a fixed support held where putting one
        more there found no free pose in most tries (:func:`~kinotamp.symbolic.replan.capacity_after`)."""
        from kinotamp.symbolic.replan import capacity_after

        names = frozenset(self.world.object_names)
        for a in sorted(refused):
            fails = [t.violation.kind for t in node.attempts if t.action == a and t.violation is not None]
            if not fails or 2 * fails.count(ViolationKind.NO_GOAL_SAMPLE) < len(fails):
                continue
            for pattern, cap in capacity_after(self.task, state, a, names):
                self._capacity[pattern] = min(cap, self._capacity.get(pattern, cap))

    def _blockers(self, node: HybridNode, refused: frozenset[str]) -> tuple[tuple[str, frozenset[str]], ...]:
        """For each refused action, the scene objects its failures at ``node`` ran into (not the
        object it handles)."""
        names = set(self.world.object_names)
        out = []
        for a in sorted(refused):
            handled = set(Atom.parse(a).args[:1])
            hit = {
                o
                for t in node.attempts
                if t.action == a and t.violation is not None
                for o in t.violation.objects
                if o in names and o not in handled
            }
            if hit:
                out.append((a, frozenset(hit)))
        return tuple(out)

    def _poll_topk(self) -> None:
        """Merge K*'s plans into the graph once it finishes in the background."""
        job = self._topk_job
        if job is None:
            return
        result = job.poll()
        if result is None:
            return
        self._topk_job = None
        if result.plans:
            self.clock.lap("bookkeeping")
            merge_plans(self.graph, result.plans, "K* finished in the background", result.seconds)
            self.clock.lap("symbolic")
            self.stats.plans = len(self.graph.plans)
            self.stats.graph_extensions.append({"node": 0, **self.graph.extensions[-1].to_dict()})
            self._graph_grew()
            self._notify(self.tree.root, f"K* finished: {len(result.plans)} plans join the graph")

    def _graph_grew(self) -> None:
        self.stats.graph_nodes, self.stats.graph_edges = len(self.graph), len(self.graph.edges)
        for n in self.tree.nodes:  # new plans may bring nodes closer to the goal
            n.distance = self.graph.distance[n.state]

    def _replan_anywhere(self) -> HybridNode | None:
        """With the whole tree exhausted: replan from the reached nodes nearest the goal (deepest
        first among equals) until one gains an edge; that node, or None."""
        order = sorted(
            (
                n
                for n in self.tree.nodes
                if len(n.replans) < self.config.replans and not self.graph.is_goal(n.state)
            ),
            key=lambda n: (10**6 if n.distance is None else n.distance, -n.depth, n.id),
        )
        for n in order:
            if self.time_left() < 1.0:
                return None
            if self._replan_from(n, "the whole tree was exhausted"):
                return n
        return None

    def _ask(self, call, fallback) -> Choice:
        self.clock.lap("bookkeeping")
        choice = call()
        self.clock.lap("guide")
        if not 0 <= choice.node < len(self.tree):  # a guide must name a node of the tree
            choice = Choice(fallback(), f"guide named unknown node {choice.node}", True)
        return choice


def _nearest_child(children: list[HybridNode]) -> int:
    """The guide's fallback successor: the child nearest the goal (the oldest among equals)."""
    return min(children, key=lambda c: (c.distance or 0, c.id)).id


def _deepest_node(candidates: list[HybridNode]) -> int:
    """The guide's fallback backtrack target: the deepest candidate (the newest among equals)."""
    return max(candidates, key=lambda n: (n.depth, -n.id)).id


def _query_kind(q: ReplanQuery) -> str:
    """What a replanning question forbids: never, blocked_by, blocked, first (with or without capacity)."""
    if q.never:
        return "never"
    if q.blocked_by:
        return "blocked_by"
    if q.blocked:
        return "blocked"
    return "first" if q.capacity else "first, no capacity"


def solve(
    domain_file: str | Path,
    problem_file: str | Path,
    scene: Scene | str | Path | None = None,
    config: PlannerConfig = PlannerConfig(),
    progress: Callable[[Progress], None] | None = None,
    guide: Guide | None = None,
    checkpoint: Callable[[HybridTree, SearchStats], None] | None = None,
    checkpoint_every: float = 5.0,
    stop_requested: Callable[[], bool] | None = None,
) -> Solution:
    """Plan a problem end to end: parse, K* top-k, state graph, hybrid tree search in simulation.

    ``scene``: a :class:`Scene`, a scene JSON file, or None to lay one out from the problem's
    initial state (shipped domains only), seeded by ``config.seed``. ``checkpoint(tree, stats)``
    is called with the search so far every ``checkpoint_every`` seconds (see :class:`Planner`).
    ``stop_requested()`` true (a signal came) ends the search as interrupted at its next step,
    and turns an error raised after it into the interruption: a signal's exception can come out
    of a compiled library as another error, or not at all.
    """
    from kinotamp.world.scene import load_scene

    t0 = time.perf_counter()
    task = load_task(domain_file, problem_file)
    if scene is None:
        scene = scene_for_task(domain_for_pddl(task.domain_name), task, config.seed)
    elif not isinstance(scene, Scene):
        scene = load_scene(scene)
    assert isinstance(scene, Scene)
    planner = Planner(
        task,
        scene,
        config,
        guide=guide,
        progress=progress,
        domain_text=Path(domain_file).read_text(encoding="utf-8"),
        problem_text=Path(problem_file).read_text(encoding="utf-8"),
        started=t0,
        checkpoint=checkpoint,
        checkpoint_every=checkpoint_every,
        stop_requested=stop_requested,
    )
    return planner.run()
