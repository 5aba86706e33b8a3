"""A score drawn as a Labanotation staff (SVG): time runs upward, one column per body part.

Direction is the symbol's shape (rectangle = place, triangles = left/right, notched blocks =
forward/backward, cut corners = diagonals); level is its fill (hatched = high, dot = middle,
black = low), as in Labanotation. Each symbol's length spans start -> end of its movement.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

from ..notation import PARTS, Direction, Level, Score

# Shapes in a unit box (x 0..1 left->right, y 0..1 bottom->top), as polygons.
_SHAPES: dict[Direction, list[tuple[float, float]]] = {
    Direction.PLACE: [(0, 0), (1, 0), (1, 1), (0, 1)],
    Direction.FORWARD: [(0, 0), (1, 0), (1, 1), (0.5, 0.8), (0, 1)],
    Direction.BACKWARD: [(0, 0.2), (0.5, 0), (1, 0.2), (1, 1), (0, 1)],
    Direction.LEFT: [(1, 0), (1, 1), (0, 0.5)],
    Direction.RIGHT: [(0, 0), (1, 0.5), (0, 1)],
    Direction.LEFT_FORWARD: [(0, 0), (1, 0), (1, 1), (0, 0.6)],
    Direction.RIGHT_FORWARD: [(0, 0), (1, 0), (1, 0.6), (0, 1)],
    Direction.LEFT_BACKWARD: [(0, 0.4), (1, 0), (1, 1), (0, 1)],
    Direction.RIGHT_BACKWARD: [(0, 0), (1, 0.4), (1, 1), (0, 1)],
}
_COL_W, _SYM_W, _PX_PER_S, _MARGIN = 46, 30, 120, 40


def score_svg(score: Score, title: str = "") -> str:
    """SVG text of the score's staff."""
    parts = [p for p in PARTS if score.parts.get(p)]
    height = _MARGIN * 2 + max(score.duration, 0.5) * _PX_PER_S
    width = _MARGIN * 2 + _COL_W * len(parts)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height + 30:.0f}" '
           f'font-family="sans-serif" font-size="9">',
           '<defs><pattern id="hatch" width="4" height="4" patternUnits="userSpaceOnUse" '
           'patternTransform="rotate(45)"><line x1="0" y1="0" x2="0" y2="4" stroke="black"/></pattern></defs>',
           f'<text x="{_MARGIN}" y="14" font-size="12">{escape(title)}</text>']

    def y_of(t: float) -> float:
        return height - _MARGIN + 10 - t * _PX_PER_S

    for i, part in enumerate(parts):
        x0 = _MARGIN + i * _COL_W
        out.append(f'<line x1="{x0}" y1="{y_of(0):.1f}" x2="{x0}" y2="{y_of(score.duration):.1f}" '
                   'stroke="#bbb"/>')
        out.append(f'<text x="{x0 + 2}" y="{y_of(0) + 14:.1f}">{escape(part.replace("_", " "))}</text>')
        for entry in score.parts[part]:
            top, bottom = y_of(entry.end), y_of(entry.start) - 2
            if bottom - top < 8:
                top = bottom - 8
            if entry.symbol is None:
                out.append(f'<text x="{x0 + 6}" y="{(top + bottom) / 2:.1f}">{entry.rotation_deg:+.0f}°</text>')
                continue
            sx = x0 + (_COL_W - _SYM_W) / 2
            pts = " ".join(f"{sx + u * _SYM_W:.1f},{bottom - v * (bottom - top):.1f}"
                           for u, v in _SHAPES[entry.symbol.direction])
            fill = {Level.HIGH: "url(#hatch)", Level.MIDDLE: "white", Level.LOW: "black"}[entry.symbol.level]
            out.append(f'<polygon points="{pts}" fill="{fill}" stroke="black"/>')
            if entry.symbol.level is Level.MIDDLE:
                out.append(f'<circle cx="{sx + _SYM_W / 2:.1f}" cy="{(top + bottom) / 2:.1f}" r="2"/>')
    for k in range(int(score.duration) + 1):
        out.append(f'<text x="4" y="{y_of(k):.1f}">{k}s</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"
