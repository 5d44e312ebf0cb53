"""Progress bars and the ``--verbose`` log of long commands, on a text stream (stderr).

A bar is drawn only when it is enabled, by default when the stream is a
terminal: a redirected or piped stderr gets no carriage-return noise. Each bar
redraws one line in place (``\\r``) and ends it with a newline when the step
finishes::

    tracking walk1  [##########----------]  20/40 frames  3.1 s

The elapsed time comes from an injectable clock so that tests can check the
exact text. Every update also calls the optional ``check`` hook: the points where
a long job reports progress are the points where it may be stopped
(:func:`pftrack.runner.checkpoint` raises ``KeyboardInterrupt`` there after a Ctrl-C).
"""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

BAR_WIDTH = 20


def format_bar(label: str, done: int, total: int, unit: str, seconds: float, width: int = BAR_WIDTH) -> str:
    """The text of one bar (no carriage return): label, filled cells, ``done/total unit``, elapsed seconds."""
    total = max(int(total), 0)
    done = min(max(int(done), 0), total) if total else max(int(done), 0)
    fill = round(width * done / total) if total else 0
    count = f"{done}/{total}" if total else f"{done}"
    return f"{label}  [{'#' * fill}{'-' * (width - fill)}]  {count} {unit}  {seconds:.1f} s"


class ProgressBar:
    """One step's bar; call :meth:`update` with the number of items done, :meth:`close` at the end."""

    def __init__(self, stream: TextIO, label: str, total: int, unit: str = "frames",
                 clock: Callable[[], float] = time.monotonic, check: Callable[[], None] | None = None):
        self.stream, self.label, self.total, self.unit, self.clock = stream, label, int(total), unit, clock
        self.check = check
        self.start = clock()
        self.done = 0
        self._last = ""
        self._closed = False

    def update(self, done: int) -> None:
        """Redraw the bar with ``done`` items finished (a bar at its total closes itself)."""
        if self.check:
            self.check()
        if self._closed:
            return
        self.done = int(done)
        text = format_bar(self.label, self.done, self.total, self.unit, self.clock() - self.start)
        # Pad with spaces so a shorter line fully overwrites the previous one.
        self.stream.write("\r" + text + " " * max(0, len(self._last) - len(text)))
        self.stream.flush()
        self._last = text
        if self.total and self.done >= self.total:
            self.close()

    def close(self) -> None:
        """End the bar's line (once)."""
        if not self._closed:
            self._closed = True
            if self._last:
                self.stream.write("\n")
                self.stream.flush()

    def __call__(self, done: int, total: int | None = None) -> None:
        """``bar(done)`` or ``bar(done, total)``: the ``progress(done, total)`` callback convention."""
        if total is not None:
            self.total = int(total)
        self.update(done)


class NullBar:
    """A bar that draws nothing (progress disabled); it still calls ``check``."""

    def __init__(self, check: Callable[[], None] | None = None):
        self.check = check

    def update(self, done: int) -> None:
        if self.check:
            self.check()

    def close(self) -> None:
        pass

    def __call__(self, done: int, total: int | None = None) -> None:
        self.update(done)


class Progress:
    """Makes the bars of a run, and prints its ``--verbose`` log lines.

    Parameters
    ----------
    stream : text stream, optional
        Where bars and log lines go (default ``sys.stderr``, looked up when used).
    enabled : bool, optional
        Draw bars (default: when ``stream`` is a terminal).
    verbose : bool
        Print :meth:`log` lines.
    clock : callable
        Seconds, for the elapsed time shown.
    check : callable, optional
        Called at every bar update (see the module doc).
    """

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None, verbose: bool = False,
                 clock: Callable[[], float] = time.monotonic, check: Callable[[], None] | None = None):
        self._stream = stream
        self._enabled = enabled
        self.verbose = verbose
        self.clock = clock
        self.check = check

    def with_check(self, check: Callable[[], None] | None) -> "Progress":
        """The same progress whose bars call ``check`` at every update."""
        return Progress(self._stream, self._enabled, self.verbose, self.clock, check)

    @property
    def stream(self) -> TextIO:
        return self._stream if self._stream is not None else sys.stderr

    @property
    def enabled(self) -> bool:
        if self._enabled is not None:
            return self._enabled
        isatty = getattr(self.stream, "isatty", None)
        try:
            return bool(isatty and isatty())
        except (ValueError, OSError):          # a closed stream
            return False

    def bar(self, label: str, total: int, unit: str = "frames") -> ProgressBar | NullBar:
        """A new bar for a step of ``total`` items (a :class:`NullBar` when disabled)."""
        if not self.enabled:
            return NullBar(self.check)
        return ProgressBar(self.stream, label, total, unit, self.clock, self.check)

    def log(self, msg: str) -> None:
        """Print a log line when verbose."""
        if self.verbose:
            print(msg, file=self.stream, flush=True)


def for_cli(quiet: bool, verbose: bool = False, stream: TextIO | None = None) -> Progress:
    """The progress of a command: bars on a terminal unless ``--quiet``; the log with ``--verbose``."""
    return Progress(stream, enabled=False if quiet else None, verbose=verbose and not quiet)


DISABLED = Progress(enabled=False)
