"""The paper's benchmark protocol (``kinotamp bench``): runner, methods and baselines, report."""

from kinotamp.bench.methods import METHODS, MethodResult, run_method
from kinotamp.bench.report import markdown_table, plot, summarise
from kinotamp.bench.runner import COLUMNS, Instance, RunSpec, generated_instances, paper_instances, run_benchmark

__all__ = [
    "METHODS", "MethodResult", "run_method", "markdown_table", "plot", "summarise", "COLUMNS", "Instance", "RunSpec",
    "generated_instances", "paper_instances", "run_benchmark",
]  # fmt: skip
