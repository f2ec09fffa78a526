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

This module is the loop and its set-up; the planner's bookkeeping (nodes, counts, progress,
checkpoints, views) is :mod:`kinotamp.search.bookkeeping`, its replanning from failure
:mod:`kinotamp.search.replanning`, and what it returns :mod:`kinotamp.search.solution`.
"""

from __future__ import annotations

import time
import warnings
from collections import Counter
from collections.abc import Callable
from functools import partial
from pathlib import Path

from kinotamp.config import PlannerConfig
from kinotamp.domains.registry import (
    check_scene_against,
    domain_for_pddl,
    get_binding,
    robot_mismatch,
    scene_for_task,
)
from kinotamp.errors import KinoTampWarning, PlannerTimeoutError, SceneError
from kinotamp.model import Choice, Guide, GuideContext, HybridNode, HybridTree, Margins
from kinotamp.search.expand import RefineJob, job_seed, make_expander
from kinotamp.search.replanning import Replanning
from kinotamp.search.solution import (
    Interrupted,
    PlanStep,
    Progress,
    SearchStats,
    Solution,
    SolveStatus,
    goal_missing,
    solution_document,
)
from kinotamp.stopwatch import Stopwatch
from kinotamp.symbolic.graph import StateGraph, start_state_graph
from kinotamp.symbolic.pddl import Task, load_task
from kinotamp.world.abstraction import disagreement
from kinotamp.world.mujoco_world import World
from kinotamp.world.scene import Scene

# The solution's types are defined in kinotamp.search.solution and importable from here too.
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


class Planner(Replanning):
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
        self._topk_job = None  # K* still running in the background (see start_state_graph)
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
        self._asked = set()  # (graph node, ReplanQuery) pairs already put to the replanner
        self._state_nodes = Counter()  # discrete state -> nodes of the tree in it
        # place pattern -> the most objects geometry found room for there (see _learn_capacity)
        self._capacity = {}
        self._renderer = None
        self._views = {}
        self._goal_views = None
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

    # -- the search -----------------------------------------------------------------------------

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
        levels: dict[tuple[bool, int], list] = {}
        for e in edges:
            levels.setdefault(self._level(node, e), []).append(e)
        batches = []
        for key in sorted(levels):
            level = levels[key]
            size = self.config.lazy_batch or len(level)
            batches += [level[i : i + size] for i in range(0, len(level), size)]
        return batches

    def _level(self, node: HybridNode, edge) -> tuple[bool, int]:
        """An out-edge's place in a lazy expansion at ``node``: (deferred there, its target's
        distance to a goal; unreachable ones last)."""
        d = self.graph.distance[edge.target]
        return edge.action in node.deferred, 10**9 if d is None else d

    def _expand(self, node: HybridNode, batches: list[list]) -> list[HybridNode]:
        """One expansion round at ``node``: refine the candidate actions batch by batch until a
        batch gives a consistent successor; the children made."""
        cfg = self.config
        round_ = node.total_rounds
        # the nearest level alone this round, while the node has rounds left to try a farther one
        if cfg.lazy and node.rounds < min(cfg.lazy_patience - 1, cfg.retries):
            nearest = self._level(node, batches[0][0])
            batches = [b for b in batches if self._level(node, b[0]) == nearest]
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
        self._charge_motion_stages(outcomes, wall)
        children = self._record_outcomes(node, outcomes)
        self.clock.lap("bookkeeping")
        return children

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
            self.stats.margins = Margins.worst(s.refinement.margins for s in steps if s.refinement.margins)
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
