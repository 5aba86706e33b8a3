"""Compact text tables: a score as time rows x part columns, and per-part error tables."""

from __future__ import annotations

from ..notation import PARTS, Entry, Score

_SHORT = {"right_upper_arm": "R.upper", "right_forearm": "R.fore", "right_hand": "R.hand",
          "left_upper_arm": "L.upper", "left_forearm": "L.fore", "left_hand": "L.hand",
          "head": "head", "torso": "torso"}


def _cell(entry: Entry) -> str:
    """Short text of one state: `left_forward/high`, or `+30deg` for a rotation."""
    if entry.symbol is not None:
        return str(entry.symbol)
    return f"{entry.rotation_deg:+.0f}deg"


def format_table(header: list[str], rows: list[list[str]]) -> str:
    """Left-aligned columns separated by two spaces."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [header, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def score_table(score: Score) -> str:
    """One row per time at which some part reaches a state; a cell only where that part does."""
    parts = [p for p in PARTS if score.parts.get(p)]
    rows = []
    for t in score.times():
        row = [f"{t:6.2f}s"]
        for part in parts:
            reached = [e for e in score.parts[part] if abs(e.end - t) < 1e-9]
            row.append(_cell(reached[0]) if reached else "")
        rows.append(row)
    return format_table(["time", *(_SHORT[p] for p in parts)], rows)
