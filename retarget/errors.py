"""User-facing errors: one clear message naming the file, line or field; the CLI prints it in one line."""

from __future__ import annotations

from pathlib import Path


class RetargetError(Exception):
    """An error caused by the user's input or setup (bad file, unknown robot, absent port)."""


class InputError(RetargetError):
    """A malformed input file; the message names the file and, where known, the line or field."""

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None,
                 field: str | None = None) -> None:
        where = []
        if path is not None:
            where.append(str(path))
        if line is not None:
            where.append(f"line {line}")
        if field is not None:
            where.append(f"field '{field}'")
        prefix = ", ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.path = path
        self.line = line
        self.field = field
