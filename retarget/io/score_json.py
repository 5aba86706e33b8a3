"""The canonical score file: versioned JSON, validated on read (DESIGN.md, "Canonical file").

``{"format": "retarget.score", "version": 1, "parts": {part: [entry, ...]}, "meta": {...}}`` where a direction
part's entry is ``{"start", "end", "direction", "level"}`` and the torso's ``{"start", "end", "rotation_deg"}``;
times in seconds, finite, end >= start, ends non-decreasing within a part; parts are the canonical names
(retarget.notation.PARTS); directions and levels the snake_case Labanotation words. Rotation keeps the sign
of zero (-0.0 is LabanEditor's "ToRight 0"), so LabanEditor -> retarget -> LabanEditor gives the same file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import InputError
from ..notation import PARTS, ROTATION_PARTS, Direction, Entry, Level, Score, Symbol

FORMAT = "retarget.score"
VERSION = 1
_DIRECTION_KEYS = ("start", "end", "direction", "level")
_ROTATION_KEYS = ("start", "end", "rotation_deg")


def _number(value: object, path: Path, field: str) -> float:
    """A finite JSON number (not a boolean)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"expected a number, got {json.dumps(value)[:60]}", path=path, field=field)
    if not math.isfinite(value):
        raise InputError(f"expected a finite number, got {value}", path=path, field=field)
    return float(value)


def _entry(item: object, part: str, path: Path, field: str) -> Entry:
    """One validated entry of a part."""
    keys = _ROTATION_KEYS if part in ROTATION_PARTS else _DIRECTION_KEYS
    if not isinstance(item, dict):
        raise InputError(f"expected an object with {', '.join(keys)}", path=path, field=field)
    for key in keys:
        if key not in item:
            raise InputError("missing", path=path, field=f"{field}.{key}")
    extra = [k for k in item if k not in keys]
    if extra:
        raise InputError(f"unknown key '{extra[0]}' (expected {', '.join(keys)})", path=path, field=f"{field}.{extra[0]}")
    start = _number(item["start"], path, f"{field}.start")
    end = _number(item["end"], path, f"{field}.end")
    if end < start:
        raise InputError(f"end {end} is before start {start}", path=path, field=f"{field}.end")
    if part in ROTATION_PARTS:
        return Entry(start, end, rotation_deg=_number(item["rotation_deg"], path, f"{field}.rotation_deg"))
    try:
        direction = Direction(item["direction"])
    except ValueError:
        raise InputError(f"unknown direction {json.dumps(item['direction'])[:40]} (expected one of "
                         f"{', '.join(d.value for d in Direction)})", path=path, field=f"{field}.direction") from None
    try:
        level = Level(item["level"])
    except ValueError:
        raise InputError(f"unknown level {json.dumps(item['level'])[:40]} (expected high, middle or low)",
                         path=path, field=f"{field}.level") from None
    return Entry(start, end, symbol=Symbol(direction, level))


def parse(data: object, path: str | Path) -> Score:
    """A Score from a parsed canonical document; raises InputError naming the file and field."""
    path = Path(path)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"not a {FORMAT} document", path=path, field="format")
    if "version" not in data:
        raise InputError(f"missing (this retarget reads version {VERSION})", path=path, field="version")
    version = data["version"]
    if version != VERSION or isinstance(version, bool):
        raise InputError(f"unsupported version {json.dumps(version)[:20]} (this retarget reads version {VERSION})",
                         path=path, field="version")
    extra = [k for k in data if k not in ("format", "version", "parts", "meta")]
    if extra:
        raise InputError("unknown key", path=path, field=extra[0])
    parts_data = data.get("parts")
    if not isinstance(parts_data, dict):
        raise InputError("expected an object of parts", path=path, field="parts")
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise InputError("expected an object", path=path, field="meta")
    parts: dict[str, list[Entry]] = {}
    for part, items in parts_data.items():
        if part not in PARTS:
            raise InputError(f"unknown part '{part}' (expected one of {', '.join(PARTS)})",
                             path=path, field=f"parts.{part}")
        if not isinstance(items, list):
            raise InputError("expected a list of entries", path=path, field=f"parts.{part}")
        entries = [_entry(item, part, path, f"parts.{part}[{i}]") for i, item in enumerate(items)]
        for i in range(1, len(entries)):
            if entries[i].end < entries[i - 1].end:
                raise InputError(f"ends must not decrease ({entries[i].end} after {entries[i - 1].end})",
                                 path=path, field=f"parts.{part}[{i}].end")
        parts[part] = entries
    return Score(parts=parts, meta=dict(meta))


def _entry_data(part: str, e: Entry) -> dict:
    """The JSON object of one entry."""
    values = [e.start, e.end] + ([e.rotation_deg] if e.rotation_deg is not None else [])
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"a {part} entry has a non-finite time or rotation ({e})", field=part)
    if part in ROTATION_PARTS:
        if e.rotation_deg is None:
            raise InputError(f"a {part} entry needs rotation_deg", field=part)
        return {"start": float(e.start), "end": float(e.end), "rotation_deg": float(e.rotation_deg)}
    if e.symbol is None:
        raise InputError(f"a {part} entry needs a symbol", field=part)
    return {"start": float(e.start), "end": float(e.end), "direction": e.symbol.direction.value,
            "level": e.symbol.level.value}


def _jsonable(value: object) -> object:
    """numpy scalars and arrays in meta (parameters, say) as plain JSON values."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"meta value of type {type(value).__name__} is not JSON")


def dumps(score: Score) -> str:
    """Canonical JSON text: one entry per line, parts in canonical order."""
    unknown = [p for p in score.parts if p not in PARTS]
    if unknown:
        raise InputError(f"unknown part '{unknown[0]}' (expected one of {', '.join(PARTS)})", field=unknown[0])
    blocks = []
    for part in (p for p in PARTS if p in score.parts):
        rows = [json.dumps(_entry_data(part, e), allow_nan=False) for e in score.parts[part]]
        body = "".join(f"\n      {row}," for row in rows).rstrip(",")
        blocks.append(f'    {json.dumps(part)}: [{body}\n    ]' if rows else f"    {json.dumps(part)}: []")
    parts_text = "{\n" + ",\n".join(blocks) + "\n  }" if blocks else "{}"
    meta_text = json.dumps(score.meta, indent=2, allow_nan=False, default=_jsonable).replace("\n", "\n  ")
    return (f'{{\n  "format": "{FORMAT}",\n  "version": {VERSION},\n  "parts": {parts_text},\n'
            f'  "meta": {meta_text}\n}}\n')
