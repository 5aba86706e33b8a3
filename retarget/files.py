"""Plain file helpers, at the ground of the import graph: reading text, JSON and TOML inputs with one clear error
(file, line) for a missing, unreadable or malformed file, and atomic output (write to a temporary file beside
the target, then rename, so no half-written file remains)."""

from __future__ import annotations

import json
import math
import os
import re
import sqlite3
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator

from .errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_text(path: str | Path, errors: str = "strict") -> str:
    """A file's UTF-8 text; InputError if it is missing or unreadable."""
    try:
        return Path(path).read_text(encoding="utf-8", errors=errors)
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read ({exc})", path=path) from None


def read_json(path: str | Path) -> Any:
    """A JSON file's content; InputError naming the line where it is malformed."""
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg})", path=path, line=exc.lineno) from None


def read_toml(path: str | Path) -> dict:
    """A TOML file's content; InputError naming the line where it is malformed."""
    try:
        return tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"line (\d+)", str(exc))
        raise InputError(f"malformed TOML ({exc})", path=path,
                         line=int(found.group(1)) if found else None) from None


def finite_number(text: str, path: str | Path | None = None, line: int | None = None,
                  field: str | None = None) -> float:
    """A finite float from a text field; InputError naming the file, line and field otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"not a number: {text.strip()!r}", path=path, line=line, field=field) from None
    if not math.isfinite(value):
        raise InputError(f"not a finite number: {text.strip()!r}", path=path, line=line, field=field)
    return value


@contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file for writing; on success it replaces `path`, on error it is removed."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not an output file", path=path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here ({exc.strerror})", path=path) from None
    try:
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise InputError(f"cannot write ({exc.strerror})", path=path) from None
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write `text` to `path` atomically."""
    with atomic_open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def open_sqlite(path: str | Path, schema: str, meta: dict[str, str], readonly: bool, what: str,
                missing: str) -> tuple[sqlite3.Connection, dict[str, str]]:
    """An SQLite file with a `meta(key, value)` table, and that table as a dict.

    Read-only: the file must exist (else InputError `missing`). Read-write: autocommit (a writer takes its locks
    itself) in WAL mode, `schema` run and `meta` inserted where the file is new. A file SQLite cannot read is an
    InputError "not a <what>" naming it."""
    path = Path(path)
    if readonly and not path.is_file():
        raise InputError(missing, path=path)
    try:
        if readonly:
            db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            db = sqlite3.connect(path, timeout=30.0, isolation_level=None)
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(schema)
            db.executemany("INSERT OR IGNORE INTO meta (key, value) VALUES (?, ?)", list(meta.items()))
        return db, dict(db.execute("SELECT key, value FROM meta").fetchall())
    except sqlite3.DatabaseError as exc:
        raise InputError(f"not a {what} ({exc})", path=path) from None
