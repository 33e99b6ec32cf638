"""Errors for bad AGC input or bad converter arguments: one line, naming the file and line or frame.

The CLI prints `str(error)` and exits with code 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class AgcError(Exception):
    """A user-facing error: bad input data, bad arguments, or an output that may not be replaced."""

    def __init__(self, message: str, path: Path | str | None = None, line: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(message, self.path, line)

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = f"{self.path}:{self.line}: " if self.line is not None else f"{self.path}: "
        return where + self.message

    # Keep the (message, path, line) arguments when pickled by a worker process.
    def __reduce__(self):
        return (type(self), (self.message, self.path, self.line))


class AgcFormatError(AgcError):
    """A trajectory file or screen that does not follow the AGC format."""


class AgcInputError(AgcError):
    """A bad argument: unknown game or action, missing trajectory, output that exists."""
