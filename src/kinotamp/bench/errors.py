"""The benchmark's own error: a sweep that cannot start as asked (bad results file, executor)."""

from __future__ import annotations

from kinotamp.errors import ConfigError

__all__ = ["BenchError"]


class BenchError(ConfigError):
    """A benchmark that cannot run as asked: a results file with other columns, an executor that
    is not installed or a cluster that cannot be reached. The message names the value and what
    would be valid; the CLI exits with code 3 (bad input)."""
