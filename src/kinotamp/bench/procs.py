"""Ending a trial's processes: the worker, its process group, and every process it started.

A trial's worker runs in a session of its own, so ``killpg`` ends it and the processes that stay
in its group (refinement workers). The K* planner starts a session of its own as well, so it is
not in that group: :func:`kill_tree` therefore also walks the worker's descendants through
``/proc`` (stopping each before it can start more) and kills them all.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

__all__ = ["descendants", "kill_tree"]


def _children() -> dict[int, list[int]]:
    """parent pid -> child pids, from ``/proc/PID/stat`` (empty where there is no ``/proc``)."""
    out: dict[int, list[int]] = {}
    for d in Path("/proc").glob("[0-9]*"):
        try:
            stat = (d / "stat").read_text()
        except OSError:  # it ended meanwhile
            continue
        # the command name in parentheses may itself hold spaces or parentheses
        fields = stat[stat.rfind(")") + 2 :].split()
        out.setdefault(int(fields[1]), []).append(int(d.name))
    return out


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children, ...), nearest first."""
    tree = _children()
    found: list[int] = []
    todo = [pid]
    while todo:
        for c in tree.get(todo.pop(), []):
            if c not in found:
                found.append(c)
                todo.append(c)
    return found


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def kill_tree(pid: int) -> int:
    """SIGKILL ``pid``, its process group (when it leads one) and all its descendants; returns
    how many processes were signalled. Each is stopped first, so that none starts another between
    the walk and the kill."""
    seen: list[int] = []
    try:
        if os.getpgid(pid) == pid:
            os.killpg(pid, signal.SIGSTOP)
    except (ProcessLookupError, PermissionError):
        pass
    _signal(pid, signal.SIGSTOP)
    for _ in range(10):  # until a walk finds nothing new
        new = [p for p in descendants(pid) if p not in seen]
        if not new:
            break
        for p in new:
            _signal(p, signal.SIGSTOP)
        seen += new
    for p in [pid, *seen]:
        _signal(p, signal.SIGKILL)
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    return 1 + len(seen)
