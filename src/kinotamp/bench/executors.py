"""Where a sweep's trials run: local processes, or Ray tasks on a cluster.

An executor takes :class:`TrialJob` values and yields ``(index, TrialResult)`` as trials finish;
every trial, whichever executor runs it, is :func:`run_trial`: its own worker process with the
same hard limit, so a trial gives the same row either way. A trial that fails inside the
executor (a Ray worker that died, a node lost) yields a row that says so, never nothing.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Protocol

from kinotamp.bench.errors import BenchError
from kinotamp.bench.procs import kill_tree
from kinotamp.bench.provenance import provenance
from kinotamp.bench.trial import TrialJob, TrialResult, run_trial

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "RAY_INSTALL", "EXECUTORS"]

EXECUTORS = ("local", "ray")
RAY_INSTALL = "pip install -e '.[ray]'"
CONNECT_TIMEOUT = 30.0  # s to reach a cluster before the sweep is refused
ADDRESS_HELP = "give the address of a running Ray head (HOST:PORT of 'ray start --head', or auto)"
RAY_SLACK = 120.0  # s past a trial's own limit before the driver gives up on its Ray task


class Executor(Protocol):
    """Runs trial jobs somewhere (local processes, Ray tasks) and yields their results as they finish."""

    name: str
    slots: int  # trials at a time

    def run(self, jobs: list[TrialJob]) -> Iterator[tuple[int, TrialResult]]:
        """Run ``jobs``; yield (index into ``jobs``, result) in the order they finish."""

    def close(self) -> None:
        """Release what the executor holds (a Ray runtime it started); safe to call twice."""


def _failed(job: TrialJob, status: str, detail: str, wall: float = 0.0) -> TrialResult:
    row = {
        "success": False,
        "status": status,
        "planning_time_s": wall,
        "detail": detail[:300],
        **provenance(),
        "config_hash": job.config_hash,
    }
    return TrialResult(row, {}, wall)


class LocalExecutor:
    """Trials as processes on this machine, ``jobs`` at a time."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.slots = max(1, jobs)

    def run(self, jobs: list[TrialJob]) -> Iterator[tuple[int, TrialResult]]:
        """Run ``jobs`` as local worker processes, ``slots`` at a time; yield (index, result) as each ends."""
        with ThreadPoolExecutor(self.slots) as pool:
            futures = {pool.submit(run_trial, j): i for i, j in enumerate(jobs)}
            try:
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        yield i, fut.result()
                    except Exception as e:  # the trial could not be started (no temporary folder, ...)
                        yield i, _failed(jobs[i], "error", f"trial not run: {type(e).__name__}: {e}")
            except BaseException:  # stopped (Ctrl-C, SIGTERM, an error): end what runs, start nothing
                from kinotamp.bench.trial import end_all_trials

                end_all_trials()
                pool.shutdown(wait=True, cancel_futures=True)
                raise

    def close(self) -> None:
        """Nothing to release: each trial's process ends with it."""
        pass


def _split_address(address: str) -> tuple[str, int] | None:
    """(host, port) of ``HOST:PORT`` or ``ray://HOST:PORT``; None for ``auto`` and other forms."""
    rest = address.split("://", 1)[-1]
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return None
    return host.strip("[]"), int(port)


def _probe(address: str, timeout: float) -> None:
    """Refuse an address that does not answer as a Ray cluster within ``timeout`` s: a TCP
    connection first (a fast answer for a wrong host or port), then a ``ray.init`` in a child
    process that is killed at the limit, so that the sweep itself never hangs on it."""
    hp = _split_address(address)
    if hp is not None:
        try:
            socket.create_connection(hp, timeout=min(10.0, timeout)).close()
        except OSError as e:
            why = e.strerror or e
            where = f"{hp[0]}:{hp[1]}"
            raise BenchError(f"--address {address}: cannot reach {where} ({why}); {ADDRESS_HELP}") from None
    code = (
        "import ray, sys; ray.init(address=sys.argv[1], include_dashboard=False, logging_level='ERROR', "
        "log_to_driver=False); print(int(ray.cluster_resources().get('CPU', 0)))"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_tree(proc.pid)
        proc.communicate()
        why = f"no Ray cluster answered within {timeout:.0f} s"
        raise BenchError(f"--address {address}: {why}; {ADDRESS_HELP}") from None
    if proc.returncode != 0:
        lines = [ln for ln in err.strip().splitlines() if ln.strip()] or ["no output"]
        raise BenchError(f"--address {address}: cannot connect to Ray: {lines[-1][:200]}")


class RayExecutor:
    """Trials as Ray tasks, each running :func:`run_trial` (so each trial is still its own worker
    process with its hard limit, on whichever node Ray picks).

    With ``address`` None a local Ray runtime is started for the sweep (``jobs`` CPUs, bound to
    127.0.0.1) and shut down after it; otherwise the driver connects to the cluster at
    ``address`` (``HOST:PORT``, ``ray://HOST:PORT`` or ``auto``), which must answer within
    ``connect_timeout`` s. Every node needs kinotamp installed, at the same commit, with Ray
    (``pip install -e '.[ray]'``); the instance files travel with the tasks and the run folders
    come back to the driver."""

    name = "ray"

    def __init__(
        self, address: str | None = None, jobs: int | None = None, connect_timeout: float = CONNECT_TIMEOUT
    ) -> None:
        hp = _split_address(address) if address else None
        if hp is not None and hp[0] in ("127.0.0.1", "localhost"):
            # Ray turns a loopback address into this machine's network address before it connects
            # (ray._private.services.resolve_ip_for_localhost), which misses a head bound to
            # 127.0.0.1; with multi-node mode off for this driver, that address is 127.0.0.1 itself.
            # (Read when Ray is imported: it has no effect on a Ray imported before.)
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        try:
            import ray
        except ImportError:
            raise BenchError(
                f"--executor ray: Ray is not installed for {sys.executable}; {RAY_INSTALL}"
            ) from None
        self._ray = ray
        self._own = False
        opts = {"include_dashboard": False, "logging_level": "ERROR", "log_to_driver": False}
        if not ray.is_initialized():
            if address is None:
                cpus = jobs or os.cpu_count() or 1
                ray.init(
                    address="local",
                    num_cpus=cpus,
                    _node_ip_address="127.0.0.1",
                    object_store_memory=200 * 1024**2,
                    **opts,
                )
            else:
                _probe(address, connect_timeout)
                ray.init(address=address, **opts)
            self._own = True
        self.address = address or "local"
        self.slots = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_trial)

    def run(self, jobs: list[TrialJob]) -> Iterator[tuple[int, TrialResult]]:
        """Run ``jobs`` as Ray tasks, ``slots`` at a time; yield (index, result) as each ends."""
        ray = self._ray
        todo = list(range(len(jobs)))[::-1]
        pending: dict = {}  # ObjectRef -> (index, submitted at)
        try:
            while todo or pending:
                while todo and len(pending) < self.slots:
                    i = todo.pop()
                    pending[self._task.remote(jobs[i])] = (i, time.monotonic())
                done, _ = ray.wait(list(pending), num_returns=1, timeout=2.0)
                for ref in done:
                    i, t = pending.pop(ref)
                    try:
                        yield i, ray.get(ref)
                    except Exception as e:  # the task died: its worker crashed, its node was lost, ...
                        first = (str(e).strip().splitlines() or [""])[0]
                        yield (
                            i,
                            _failed(
                                jobs[i], "error", f"ray: {type(e).__name__}: {first}", time.monotonic() - t
                            ),
                        )
                now = time.monotonic()
                for ref, (i, t) in list(pending.items()):
                    if now - t > jobs[i].limit + RAY_SLACK:  # never hang on a task that does not come back
                        ray.cancel(ref, force=True)
                        del pending[ref]
                        yield (
                            i,
                            _failed(
                                jobs[i],
                                "killed",
                                f"ray: no result within {jobs[i].limit + RAY_SLACK:.0f} s "
                                "of submitting the task; cancelled",
                                now - t,
                            ),
                        )
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shut down the Ray runtime if this executor started it."""
        if self._own and self._ray.is_initialized():
            self._ray.shutdown()
