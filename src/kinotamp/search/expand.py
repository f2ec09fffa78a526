"""Expansion of a hybrid node: refine candidate actions, keep the consistent results.

At node h_t the outgoing edges of s_t in the state graph are the candidate actions (the planner
decides which of them, and in which batches: ``PlannerConfig.expansion``). Each becomes a
:class:`RefineJob` (the node's snapshot, the action, the symbolic successor state and a seed
derived from the run's seed, the node, the action and the round), and an expander runs the jobs:

- :class:`LocalExpander` in this process, on the planner's own world;
- :class:`PoolExpander` in worker processes, each with its own world built from the scene.

A job is a pure function of its inputs (the world is restored from the snapshot, every random
draw comes from the job's seed), so both give the same outcomes in the same order.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from kinotamp.motion.feedback import Violation, ViolationKind
from kinotamp.motion.refine import MotionConfig, Refinement, Refiner
from kinotamp.world.abstraction import consistent
from kinotamp.world.mujoco_world import Snapshot, World
from kinotamp.world.scene import Scene

__all__ = ["RefineJob", "RefineOutcome", "LocalExpander", "PoolExpander", "job_seed", "make_expander"]


def job_seed(run_seed: int, node: int, action: str, round_: int) -> int:
    """A seed for one refinement that does not depend on which process runs it."""
    ss = np.random.SeedSequence([run_seed, node, round_, zlib.crc32(action.encode())])
    return int(ss.generate_state(1)[0])


@dataclass(frozen=True, slots=True)
class RefineJob:
    node: int
    action: str
    target_state: int
    target_atoms: frozenset[str]
    snapshot: Snapshot
    seed: int
    round: int
    place_at: tuple[float, float] | None = None  # narrow a table put-down to a square around this


@dataclass(slots=True)
class RefineOutcome:
    job: RefineJob
    refinement: Refinement
    snapshot: Snapshot | None  # the world after a consistent refinement
    wall: float  # seconds the job took where it ran

    @property
    def ok(self) -> bool:
        return self.refinement.ok


def _atom_objects(atoms: list[str]) -> tuple[str, ...]:
    out: list[str] = []
    for a in atoms:
        for part in a.lstrip("+-").strip("()").split()[1:]:
            if part not in out:
                out.append(part)
    return tuple(out)


class _Worker:
    """A world, its refiner and its domain binding: runs jobs one at a time."""

    def __init__(self, world: World, binding, config: MotionConfig) -> None:
        self.world = world
        self.binding = binding
        self.refiner = Refiner(world, config)

    def run(self, job: RefineJob) -> RefineOutcome:
        t0 = time.perf_counter()
        w = self.world
        w.restore(job.snapshot)
        primitive = self.binding.primitive(job.action, w)
        if job.place_at is not None and primitive.target is not None and primitive.target.kind == "area":
            spot = dataclasses.replace(primitive.target, center=tuple(job.place_at), half=(0.06, 0.06), pack="none")
            primitive = dataclasses.replace(primitive, target=spot)
        ref = self.refiner.refine(primitive, np.random.default_rng(job.seed))
        snap = None
        if ref.ok:
            t1 = time.perf_counter()
            off = consistent(w, job.target_atoms, self.binding)
            ref.times["simulation"] += time.perf_counter() - t1
            if off:
                ref.violation = Violation(
                    ViolationKind.EXECUTION_VIOLATION,
                    f"after '{job.action}' the simulated state disagrees with its symbolic effect: {', '.join(off)}",
                    _atom_objects(off),
                )
            else:
                snap = w.snapshot()
        ref.segments = ref.segments if ref.ok else []
        return RefineOutcome(job, ref, snap, time.perf_counter() - t0)


class LocalExpander:
    """Runs the jobs in this process, one after another."""

    workers = 1

    def __init__(self, world: World, binding, config: MotionConfig) -> None:
        self._worker = _Worker(world, binding, config)

    def run(self, jobs: list[RefineJob]) -> list[RefineOutcome]:
        return [self._worker.run(j) for j in jobs]

    def close(self) -> None:
        pass


_WORKER: _Worker | None = None


def _init_worker(scene_dict: dict, domain: str, config: MotionConfig) -> None:
    global _WORKER
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from kinotamp.domains.registry import get_binding

    _WORKER = _Worker(World(Scene.from_dict(scene_dict)), get_binding(domain), config)


def _run_job(job: RefineJob) -> RefineOutcome:
    assert _WORKER is not None
    return _WORKER.run(job)


class PoolExpander:
    """Runs the jobs in ``workers`` processes, each building its own world from the scene.

    Workers are forked where the platform can (fast, and a caller's script needs no
    ``if __name__ == "__main__"`` guard); elsewhere they are spawned. The pool is made before the
    planner opens any GL context or thread."""

    def __init__(self, scene: Scene, domain: str, config: MotionConfig, workers: int) -> None:
        self.workers = workers
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                         initargs=(scene.to_dict(), domain, config))  # fmt: skip

    def run(self, jobs: list[RefineJob]) -> list[RefineOutcome]:
        return list(self._pool.map(_run_job, jobs))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def make_expander(world: World, scene: Scene, domain: str, binding, config: MotionConfig, workers: int):
    if workers <= 1:
        return LocalExpander(world, binding, config)
    return PoolExpander(scene, domain, config, workers)
