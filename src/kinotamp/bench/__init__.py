"""The paper's benchmark protocol (``kinotamp bench``): runner, executors, methods and baselines, report."""

from kinotamp.bench.errors import BenchError
from kinotamp.bench.executors import LocalExecutor, RayExecutor
from kinotamp.bench.methods import METHODS, MethodResult, run_method
from kinotamp.bench.report import markdown_table, plot, summarise
from kinotamp.bench.runner import (
    COLUMNS,
    Instance,
    RunSpec,
    generated_instances,
    paper_instances,
    run_benchmark,
)
from kinotamp.bench.trial import TrialJob, TrialResult, run_trial

__all__ = [
    "METHODS",
    "MethodResult",
    "run_method",
    "markdown_table",
    "plot",
    "summarise",
    "COLUMNS",
    "Instance",
    "RunSpec",
    "generated_instances",
    "paper_instances",
    "run_benchmark",
    "BenchError",
    "LocalExecutor",
    "RayExecutor",
    "TrialJob",
    "TrialResult",
    "run_trial",
]
