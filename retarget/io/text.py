"""Reading input text files with one clear error (file, line) for a missing, unreadable or malformed file."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError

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
