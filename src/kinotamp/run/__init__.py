"""A run folder and what writes it: :mod:`kinotamp.run.folder` (a run folder checked before any
work, written to a staging folder and moved into place whole, with its manifest) and
:mod:`kinotamp.run.solve` (solving one problem into a run folder: the library side of
``kinotamp solve``)."""

from kinotamp.run.folder import RUN_FILES, RunFolder, RunFolderError, manifest, source_commit
from kinotamp.run.solve import (
    ProblemSource,
    RunInputError,
    RunReplay,
    config_dict,
    make_report,
    replay_run,
    resolve_source,
    write_extras,
    write_manifest,
    write_results,
)

__all__ = [
    "RUN_FILES",
    "RunFolder",
    "RunFolderError",
    "manifest",
    "source_commit",
    "ProblemSource",
    "RunInputError",
    "RunReplay",
    "config_dict",
    "make_report",
    "replay_run",
    "resolve_source",
    "write_extras",
    "write_manifest",
    "write_results",
]
