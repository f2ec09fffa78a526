"""The exception tree of kinotamp.

Every error the library raises on purpose is a :class:`KinoTampError`. Each names the bad value,
where it came from and, where it helps, what would have been valid. The CLI maps each family to
one documented exit code (see :class:`kinotamp.cli.ExitCode`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "KinoTampError",
    "PDDLError",
    "PlanError",
    "PlannerError",
    "PlannerCrashError",
    "PlannerTimeoutError",
    "UnsolvableError",
    "DomainError",
    "SceneError",
    "RobotModelError",
    "RenderError",
    "ConfigError",
    "GuideError",
    "KinoTampWarning",
]


class KinoTampError(Exception):
    """Base class of every error kinotamp raises on purpose."""


class PDDLError(KinoTampError):
    """A PDDL file that cannot be read, parsed, type-checked or grounded.

    ``str(err)`` reads ``FILE:LINE:COL: message`` where the position is known.
    """

    def __init__(
        self,
        message: str,
        file: str | Path | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.column = column
        super().__init__(self._render())

    def _render(self) -> str:
        where = self.file or "<pddl>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.message}"


class PlanError(KinoTampError):
    """A symbolic plan that does not replay: an unknown or inapplicable action."""


class DomainError(KinoTampError):
    """An unknown shipped domain or a bad generator argument."""


class PlannerError(KinoTampError):
    """Base class of the top-k planner's failures."""


class UnsolvableError(PlannerError):
    """The planner proved that the problem has no plan."""


class PlannerTimeoutError(PlannerError):
    """The planner ran out of time before it found any plan."""


class PlannerCrashError(PlannerError):
    """The planner process failed (a crash, a translator error, missing binaries)."""


class SceneError(KinoTampError):
    """A scene description that cannot be used: names the field and what would be valid."""


class RobotModelError(KinoTampError):
    """A robot model that cannot be found in the installed packages or does not compile."""


class RenderError(KinoTampError):
    """Offscreen rendering is not available (no GL context could be made)."""


class ConfigError(KinoTampError):
    """A planner configuration value or file that is not valid."""


class GuideError(KinoTampError):
    """A guide that cannot run as configured (e.g. a model guide with no endpoint)."""


class KinoTampWarning(UserWarning):
    """Something kinotamp went on with but a user should know (the CLI prints it on stderr)."""
