"""A run folder: checked before any work, written whole, checkpointed while the search runs.

``RunFolder(path)`` refuses a target that cannot hold a run before anything is computed (a path
that is a file, a parent that is a file or cannot be made, a folder that cannot be written, a
folder that holds files that are not a kinotamp run). Everything a run writes goes into a staging
folder beside the target (``.NAME.staging-PID``, on the same file system), and :meth:`commit`
moves it into place: the previous run is renamed aside, the staging folder renamed to the target,
the previous run removed. A reader therefore sees the old run or the new one, never a mixture,
and a folder never holds files of two runs.

:meth:`checkpoint` writes ``tree.json`` and ``stats.json`` into the staging folder during the
search; :meth:`abort` (an error, a signal) publishes what the staging folder holds when a
checkpoint or a result was written there, so a stopped search can still be looked at, and
otherwise discards it. :func:`manifest` says how a run was made.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from kinotamp.errors import KinoTampError
from kinotamp.fileio import write_text_atomic

__all__ = ["RunFolder", "RunFolderError", "RUN_FILES", "manifest", "source_commit"]

# What ``kinotamp solve`` (and its --report) writes, and what the other commands that write a run
# folder's inputs write: a folder holding only these names is taken for an earlier run.
RUN_FILES = frozenset(
    {
        "solution.json",
        "tree.json",
        "stats.json",
        "graph.json",
        "manifest.json",
        "replay.json",
        "scene.json",
        "domain.pddl",
        "problem.pddl",
        "final.png",
        "final",
        "views.png",
        "views",
        "report.html",
        "plan.mp4",
        "plan.gif",
    }
)
# Any one of these marks a folder as a run of kinotamp solve: all of its files are that run's.
RUN_MARKERS = ("manifest.json", "stats.json", "tree.json", "solution.json")


class RunFolderError(KinoTampError):
    """An output folder that cannot hold a run: names the path, why, and what would do."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunFolder:
    """The output folder of one run. Checks the target when made; see the module text."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(os.path.abspath(Path(path).expanduser()))
        self.staging = self.path.parent / f".{self.path.name}.staging-{os.getpid()}"
        self._old = self.path.parent / f".{self.path.name}.old-{os.getpid()}"
        self._checked = False
        self._written = False  # a checkpoint or a result is in staging
        self._done = False
        self.check()

    # -- before any work ------------------------------------------------------------------------

    def check(self) -> None:
        """Raise :class:`RunFolderError` unless a run can be written to ``path`` and moved there."""
        p = self.path
        if p.name in ("", ".", ".."):
            raise RunFolderError(f"{p}: cannot be a run folder; give a folder name, e.g. out/run1")
        if p.exists() and not p.is_dir():
            raise RunFolderError(f"{p}: exists and is not a folder; give a new or an earlier run's folder")
        # the nearest folder that exists: the staging folder is made below it
        base = p.parent
        while not base.exists():
            if base.parent == base:
                break
            base = base.parent
        if base.exists() and not base.is_dir():
            raise RunFolderError(f"{p}: cannot be made: {base} is not a folder")
        if p.is_dir():
            self._check_previous(p)
            if not os.access(p, os.W_OK | os.X_OK):
                raise RunFolderError(f"{p}: is not writable; give a folder you can write to")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFolderError(f"{p}: its parent folder cannot be made: {exc.strerror or exc}") from None
        if not os.access(p.parent, os.W_OK | os.X_OK):
            raise RunFolderError(f"{p}: {p.parent} is not writable; give a folder you can write to")
        self._remove_stale()
        try:  # the real test: make the staging folder and write into it
            if self.staging.exists():
                shutil.rmtree(self.staging)
            self.staging.mkdir()
            write_text_atomic(self.staging / ".probe", "")
            (self.staging / ".probe").unlink()
        except OSError as exc:
            shutil.rmtree(self.staging, ignore_errors=True)
            why = exc.strerror or exc
            raise RunFolderError(f"{p}: cannot write beside it in {p.parent}: {why}") from None
        self._checked = True

    @staticmethod
    def _check_previous(p: Path) -> None:
        try:
            names = {e.name for e in p.iterdir()}
        except OSError as exc:
            raise RunFolderError(f"{p}: cannot be read: {exc.strerror or exc}") from None
        if not names or any(m in names for m in RUN_MARKERS):
            return
        other = sorted(n for n in names if n not in RUN_FILES and not n.startswith("."))
        if other:
            shown = ", ".join(other[:3]) + (", ..." if len(other) > 3 else "")
            raise RunFolderError(
                f"{p}: holds files that are not a kinotamp run ({shown}) and would be replaced; "
                "give a new folder, an empty one or an earlier run's"
            )

    def _remove_stale(self) -> None:
        """Staging and set-aside folders of this target left by runs that were killed."""
        for q in self.path.parent.glob(f".{self.path.name}.*-*"):
            kind, _, pid = q.name[len(self.path.name) + 2 :].rpartition("-")
            if kind not in ("staging", "old") or not pid.isdigit() or int(pid) == os.getpid():
                continue
            if not _pid_alive(int(pid)):
                shutil.rmtree(q, ignore_errors=True)

    # -- writing --------------------------------------------------------------------------------

    def file(self, name: str) -> Path:
        """Where ``name`` goes in the staging folder (its parents made)."""
        self._written = True
        out = self.staging / name
        out.parent.mkdir(parents=True, exist_ok=True)
        return out

    def write_text(self, name: str, text: str) -> Path:
        """Write ``name`` into the staging folder, all or nothing; its path."""
        try:
            return write_text_atomic(self.file(name), text)
        except OSError as exc:
            raise RunFolderError(f"{self.path / name}: cannot write: {exc.strerror or exc}") from None

    def checkpoint(self, tree_json: str, stats_json: str) -> None:
        """``tree.json`` and ``stats.json`` of the search so far, into the staging folder."""
        self.write_text("tree.json", tree_json)
        self.write_text("stats.json", stats_json)

    # -- finishing ------------------------------------------------------------------------------

    def commit(self) -> Path:
        """Move the staging folder into place, replacing any earlier run; returns the path."""
        if self._done:
            return self.path
        p = self.path
        try:
            if p.exists():
                shutil.rmtree(self._old, ignore_errors=True)
                os.rename(p, self._old)
                try:
                    os.rename(self.staging, p)
                except OSError:
                    os.rename(self._old, p)  # put the earlier run back
                    raise
                shutil.rmtree(self._old, ignore_errors=True)
            else:
                os.rename(self.staging, p)
        except OSError as exc:
            raise RunFolderError(f"{p}: cannot move the run into place: {exc.strerror or exc}") from None
        self._done = True
        return p

    def discard(self) -> None:
        """Drop the staging folder; the target keeps what it held."""
        if not self._done:
            shutil.rmtree(self.staging, ignore_errors=True)
            self._done = True

    def abort(self) -> bool:
        """After an error or a signal: publish what was written (True), or discard it (False)."""
        if self._done:
            return False
        if self._written and (self.staging / "tree.json").is_file():
            try:
                self.commit()
                return True
            except RunFolderError:
                pass
        self.discard()
        return False

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
        else:
            self.discard()  # a run that was not committed leaves the target as it was


def source_commit(where: str | Path | None = None, timeout: float = 2.0) -> dict:
    """The git commit of the source tree kinotamp runs from, and whether it has changes;
    ``{"commit": "unknown", "dirty": None}`` outside a git checkout or without git."""
    where = Path(where) if where is not None else Path(__file__).resolve().parent
    unknown = {"commit": "unknown", "dirty": None}
    try:
        head = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=timeout
        )
        if head.returncode != 0:
            return unknown
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except (OSError, subprocess.SubprocessError):
        return unknown
    commit = head.stdout.strip()
    dirty = None if status.returncode != 0 else bool(status.stdout.strip())
    return {"commit": commit or "unknown", "dirty": dirty}


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


def manifest(argv: list[str], config: dict, seed: int, extra: dict | None = None) -> dict:
    """``manifest.json``: the command line, the configuration, the seed, the versions of kinotamp,
    MuJoCo, OMPL and Python, and the source commit."""
    from kinotamp import __version__

    return {
        "format": "kinotamp-manifest/1",
        "command": list(argv),
        "config": config,
        "seed": seed,
        "versions": {
            "kinotamp": __version__,
            "kinotamp_dist": _version("kinotamp"),
            "mujoco": _version("mujoco"),
            "ompl": _version("ompl"),
            "python": platform.python_version(),
        },
        "source": source_commit(),
        "python_executable": sys.executable,
        **(extra or {}),
    }
