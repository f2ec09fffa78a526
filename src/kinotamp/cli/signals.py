"""SIGINT and SIGTERM while a command runs: :class:`StopOnSignals` turns the first into
:class:`~kinotamp.search.solution.Interrupted` (the planner stops and returns its tree), and
:func:`stopped` says which signal stopped a command and gives its exit code."""

from __future__ import annotations

import sys
import time

from kinotamp.cli.common import ExitCode

__all__ = ["StopOnSignals", "SIGNALLED", "SECOND_SIGNAL_S", "stopped"]


class StopOnSignals:
    """While active, SIGINT and SIGTERM raise :class:`~kinotamp.search.solution.Interrupted` in
    the main thread (the planner then stops and returns its tree). Only the first signal raises:
    later ones are noted and ignored while the partial run is written, unless the writing takes
    more than ``SECOND_SIGNAL_S`` seconds.

    The signal is also recorded (``requested``, and :data:`SIGNALLED` for :func:`main`): an
    exception raised by a handler inside compiled code can be swallowed there or come out as
    another error, so the planner polls ``requested`` and an error after a signal is the stop."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._first = 0.0
        self._old: dict = {}

    def requested(self) -> bool:
        """Whether a signal has come."""
        return self.signum is not None

    def _handler(self, signum, frame) -> None:
        from kinotamp.search.solution import Interrupted

        now = time.monotonic()
        if self.signum is None:
            self.signum, self._first = signum, now
            SIGNALLED[:] = [signum]
            raise Interrupted(signum)
        if now - self._first > SECOND_SIGNAL_S:
            raise Interrupted(signum)

    def __enter__(self) -> StopOnSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if (
                    signal.getsignal(sig) is not signal.SIG_IGN
                ):  # e.g. SIGINT of a background job stays ignored
                    self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    @property
    def name(self) -> str:
        """The signal that came, by name (SIGINT before any came)."""
        import signal

        return signal.Signals(self.signum).name if self.signum is not None else "SIGINT"

    @property
    def exit_code(self) -> ExitCode:
        """The exit code of the signal that came (130 for SIGINT, 143 for SIGTERM)."""
        import signal

        return ExitCode.TERMINATED if self.signum == signal.SIGTERM else ExitCode.INTERRUPTED


SECOND_SIGNAL_S = 10.0


SIGNALLED: list[int] = []  # the signal a StopOnSignals has stopped this process with, if any


def stopped(signum: int | None) -> int:
    """Say that a signal stopped the command; its exit code."""
    import signal

    term = signum == signal.SIGTERM
    print(f"kinotamp: stopped by {'SIGTERM' if term else 'SIGINT'}", file=sys.stderr)
    return ExitCode.TERMINATED if term else ExitCode.INTERRUPTED
