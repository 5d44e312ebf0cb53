"""Project exceptions: every error a user can cause is one of these."""

from __future__ import annotations

from pathlib import Path


class PftrackError(Exception):
    """Base class of errors caused by inputs or arguments; the CLI prints them in one line."""


class ParseError(PftrackError):
    """A malformed input file, with the file and (for text files) the 1-based line number."""

    def __init__(self, path: str | Path, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")
