"""Where a benchmark row came from: the code's commit, the planner configuration's hash, the
machine and the versions that ran it.

Computed in the process that runs the trial (on a cluster: on the node that ran it), once per
process.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["PROVENANCE_COLUMNS", "provenance", "code_version", "config_hash"]

PROVENANCE_COLUMNS = (
    "commit",
    "dirty",
    "kinotamp",
    "config_hash",
    "host",
    "machine",
    "cpus",
    "python",
    "mujoco",
    "ompl",
)


def _dist_version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return ""


def _cpu_model() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return cpu


@functools.cache
def code_version() -> dict:
    """The git commit of the checkout the ``kinotamp`` package is imported from, and whether its
    source (the package folder) has uncommitted changes; empty strings when it is not a git
    checkout (an installed wheel) or git is missing."""
    import kinotamp

    pkg = Path(kinotamp.__file__).resolve().parent

    def git(*args: str) -> str:
        p = subprocess.run(["git", "-C", str(pkg), *args], capture_output=True, text=True, timeout=30)
        if p.returncode != 0:
            raise OSError(p.stderr.strip())
        return p.stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--", "."))
    except (OSError, subprocess.SubprocessError):
        return {"commit": "", "dirty": ""}
    return {"commit": commit, "dirty": dirty}


@functools.cache
def _machine() -> dict:
    import kinotamp

    return {
        "kinotamp": kinotamp.__version__,
        "host": socket.gethostname(),
        "machine": _cpu_model(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": _dist_version("mujoco"),
        "ompl": _dist_version("ompl"),
    }


def provenance() -> dict:
    """Every provenance column but ``config_hash`` (which depends on the trial)."""
    return {**code_version(), **_machine()}


def config_hash(config: object) -> str:
    """The first 16 hex digits of the SHA-256 of a frozen configuration (a dataclass, nested ones
    included) as sorted JSON; equal configurations give equal hashes on every machine."""
    data = (
        dataclasses.asdict(config)
        if dataclasses.is_dataclass(config) and not isinstance(config, type)
        else config
    )
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
