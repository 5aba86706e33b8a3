"""BVH text -> hierarchy and channel values, with a line-numbered InputError for every malformation.

A BVH file has two sections. HIERARCHY declares a tree of joints, parents before children::

    ROOT Hips { OFFSET x y z  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
        JOINT Spine { OFFSET ...  CHANNELS 3 Zrotation Xrotation Yrotation  ... End Site { OFFSET ... } } }

Each joint has an OFFSET (its origin in its parent's frame at rest, file units) and a CHANNELS list whose
order is the order of its values on every frame line (and, for rotations, the order they compose in: see
`pose`). An End Site is a channel-less leaf that only carries an OFFSET; it is kept as a joint named
'<parent>/End Site' because rigs put hand tips and head tops there. MOTION then gives 'Frames: T',
'Frame Time: dt' (seconds) and T lines of C numbers, C being the sum of all CHANNELS counts, in the
joints' file order.

This module only reads the text: `parse` returns a `Bvh` (a `Skeleton` plus the raw [T, C] values in file
units and degrees). Nothing here knows joint names' meaning (that is `rig`) or computes positions (`pose`),
so a malformed file is reported here, once, naming the line, before any of that runs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...files import finite_number

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}
END_SITE = "End Site"


@dataclass
class Skeleton:
    """A BVH hierarchy: joints in file order (parents first), End Sites included as channel-less leaves."""

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_site: list[bool]

    @property
    def n_joints(self) -> int:
        """Joints including End Sites."""
        return len(self.names)

    @property
    def n_channels(self) -> int:
        """Values on each frame line."""
        return sum(len(c) for c in self.channels)

    def channel_starts(self) -> list[int]:
        """Column of each joint's first channel in a frame row."""
        starts, col = [], 0
        for chans in self.channels:
            starts.append(col)
            col += len(chans)
        return starts

    def children(self, j: int) -> list[int]:
        """Direct children of joint j, in file order."""
        return [k for k, p in enumerate(self.parents) if p == j]

    def depth(self, j: int) -> int:
        """Number of ancestors of joint j."""
        d = 0
        while self.parents[j] >= 0:
            j = self.parents[j]
            d += 1
        return d

    def ancestors(self, j: int) -> list[int]:
        """Ancestors of j, nearest first."""
        out = []
        while self.parents[j] >= 0:
            j = self.parents[j]
            out.append(j)
        return out

    def index(self, name: str) -> int:
        """Index of a joint by its name."""
        return self.names.index(name)


@dataclass
class Bvh:
    """A parsed BVH file: skeleton, raw channel values [T, C] (file units, degrees) and the frame time."""

    skeleton: Skeleton
    frames: np.ndarray
    frame_time: float


def _parse_hierarchy(lines: list[str], start: int, path) -> tuple[Skeleton, int]:
    """Parse from the line after HIERARCHY up to MOTION; returns the skeleton and MOTION's line index."""
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float] | None] = []
    channels: list[tuple[str, ...]] = []
    end_site: list[bool] = []
    decl_line: list[int] = []
    stack: list[int] = []
    pending: int | None = None

    def declare(name: str, parent: int, is_end: bool, line: int) -> int:
        """Add a joint (its OFFSET and CHANNELS come later); returns its index."""
        if is_end and name in names:  # a second End Site under one joint
            name = f"{name} {sum(n.startswith(name) for n in names) + 1}"
        if name in names:
            raise InputError(f"joint name '{name}' is used twice", path=path, line=line)
        names.append(name)
        parents.append(parent)
        offsets.append(None)
        channels.append(())
        end_site.append(is_end)
        decl_line.append(line)
        return len(names) - 1

    for i in range(start, len(lines)):
        line = i + 1
        tokens = lines[i].split()
        if not tokens:
            continue
        if tokens[0].upper() == "MOTION":
            if pending is not None or stack:
                j = pending if pending is not None else stack[-1]
                raise InputError(f"unbalanced braces: '{names[j]}' (line {decl_line[j]}) is not closed "
                                 f"before MOTION", path=path, line=line)
            if not names:
                raise InputError("HIERARCHY has no ROOT joint", path=path, line=line)
            return Skeleton(names, parents, np.array(offsets, dtype=float), channels, end_site), i
        k = 0
        while k < len(tokens):
            word = tokens[k].upper()
            if pending is not None and word != "{":
                raise InputError(f"expected '{{' after '{names[pending]}', got '{tokens[k]}'",
                                 path=path, line=line)
            if word in ("ROOT", "JOINT"):
                rest = tokens[k + 1:]
                brace = bool(rest) and rest[-1] == "{"
                name = " ".join(rest[:-1] if brace else rest)
                if not name:
                    raise InputError(f"{word} without a name", path=path, line=line)
                if word == "ROOT" and stack:
                    raise InputError(f"ROOT '{name}' inside joint '{names[stack[-1]]}' (missing '}}'?)",
                                     path=path, line=line)
                if word == "JOINT" and not stack:
                    raise InputError(f"JOINT '{name}' outside any ROOT (unbalanced braces?)",
                                     path=path, line=line)
                if stack and end_site[stack[-1]]:
                    raise InputError(f"JOINT '{name}' inside an End Site", path=path, line=line)
                pending = declare(name, stack[-1] if stack else -1, False, line)
                if brace:
                    stack.append(pending)
                    pending = None
                k = len(tokens)
            elif word == "END":
                if not stack or end_site[stack[-1]]:
                    raise InputError("End Site outside a joint", path=path, line=line)
                pending = declare(f"{names[stack[-1]]}/{END_SITE}", stack[-1], True, line)
                k += 2 if k + 1 < len(tokens) and tokens[k + 1].upper() == "SITE" else 1
            elif word == "{":
                if pending is None:
                    raise InputError("unexpected '{' (unbalanced braces)", path=path, line=line)
                stack.append(pending)
                pending = None
                k += 1
            elif word == "}":
                if not stack:
                    raise InputError("unexpected '}' (unbalanced braces)", path=path, line=line)
                j = stack.pop()
                if offsets[j] is None:
                    raise InputError(f"'{names[j]}' has no OFFSET", path=path, line=line)
                k += 1
            elif word == "OFFSET":
                if not stack:
                    raise InputError("OFFSET outside a joint", path=path, line=line)
                values = tokens[k + 1:k + 4]
                if len(values) < 3:
                    raise InputError("OFFSET needs 3 numbers", path=path, line=line)
                offsets[stack[-1]] = [finite_number(v, path, line, "OFFSET") for v in values]
                k += 4
            elif word == "CHANNELS":
                if not stack:
                    raise InputError("CHANNELS outside a joint", path=path, line=line)
                j = stack[-1]
                if end_site[j]:
                    raise InputError("an End Site has no CHANNELS", path=path, line=line)
                if k + 1 >= len(tokens) or not tokens[k + 1].isdigit():
                    raise InputError("CHANNELS needs a count", path=path, line=line)
                n = int(tokens[k + 1])
                listed = tokens[k + 2:k + 2 + n]
                if len(listed) != n:
                    raise InputError(f"CHANNELS says {n} but lists {len(listed)}", path=path, line=line)
                chans = []
                for c in listed:
                    if c.lower() not in _CHANNEL_BY_LOWER:
                        raise InputError(f"unknown channel '{c}' (expected one of {', '.join(CHANNEL_NAMES)})",
                                         path=path, line=line)
                    chans.append(_CHANNEL_BY_LOWER[c.lower()])
                if len(set(chans)) != len(chans):
                    raise InputError(f"repeated channel in '{' '.join(listed)}'", path=path, line=line)
                channels[j] = tuple(chans)
                k += 2 + n
            else:
                raise InputError(f"unexpected '{tokens[k]}' in HIERARCHY", path=path, line=line)
    raise InputError("no MOTION section", path=path, line=len(lines))


_FRAMES_RE = re.compile(r"^\s*frames\s*:?\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"^\s*frame\s*time\s*:?\s*(\S*)\s*$", re.IGNORECASE)


def _next_content(lines: list[str], i: int) -> int:
    """Index of the next non-blank line at or after i (len(lines) if none)."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    return i


def _parse_motion(lines: list[str], motion: int, n_channels: int, path) -> tuple[np.ndarray, float]:
    """Parse the MOTION section (Frames, Frame Time, frame lines) into [T, C] values and the frame time."""
    i = _next_content(lines, motion + 1)
    m = _FRAMES_RE.match(lines[i]) if i < len(lines) else None
    if m is None or not m.group(1).isdigit():
        raise InputError("expected 'Frames: <count>' after MOTION", path=path, line=min(i, len(lines) - 1) + 1)
    n_frames, frames_line = int(m.group(1)), i + 1
    i = _next_content(lines, i + 1)
    m = _FRAME_TIME_RE.match(lines[i]) if i < len(lines) else None
    if m is None:
        raise InputError("expected 'Frame Time: <seconds>' after Frames", path=path,
                         line=min(i, len(lines) - 1) + 1)
    frame_time = finite_number(m.group(1), path, i + 1, "Frame Time")
    if frame_time <= 0:
        raise InputError(f"Frame Time must be positive, got {frame_time}", path=path, line=i + 1)
    numbers = [k + 1 for k in range(i + 1, len(lines)) if lines[k].strip()]  # 1-based lines of frame rows
    rows = [lines[k - 1] for k in numbers]
    frames = None
    if rows:
        try:  # fast path; any malformed row is found and named by the checks below
            frames = np.loadtxt(rows, dtype=float, comments=None, ndmin=2)
        except ValueError:
            frames = None
    if frames is None or frames.shape[1] != n_channels:
        for line, row in zip(numbers, rows):
            values = row.split()
            if len(values) != n_channels:
                raise InputError(f"frame has {len(values)} values, expected {n_channels} (from the CHANNELS "
                                 f"lines){' (file truncated?)' if len(values) < n_channels else ''}",
                                 path=path, line=line)
            for v in values:
                finite_number(v, path, line, "frame value")
        if rows:  # every value is a finite number after all (loadtxt was merely stricter)
            frames = np.array([[float(v) for v in row.split()] for row in rows])
    if len(rows) != n_frames:
        where = numbers[n_frames] if len(rows) > n_frames else frames_line
        raise InputError(f"Frames says {n_frames} but the file has {len(rows)} frame lines"
                         f"{' (file truncated?)' if len(rows) < n_frames else ''}", path=path, line=where)
    if frames is None:
        raise InputError("the file has no frames", path=path, line=frames_line)
    bad = ~np.isfinite(frames)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"frame value {c + 1} is {rows[r].split()[c]} (not a finite number)", path=path,
                         line=numbers[r])
    return frames, frame_time


def parse(text: str, path: str | Path | None = None) -> Bvh:
    """Parse BVH text; every malformation raises InputError with the file and line."""
    lines = text.removeprefix("\ufeff").splitlines()
    first = _next_content(lines, 0)
    if first == len(lines):
        raise InputError("empty file", path=path)
    if lines[first].split()[0].upper() != "HIERARCHY":
        raise InputError(f"not a BVH file: expected HIERARCHY, got '{lines[first].strip()[:40]}'",
                         path=path, line=first + 1)
    skeleton, motion = _parse_hierarchy(lines, first + 1, path)
    frames, frame_time = _parse_motion(lines, motion, skeleton.n_channels, path)
    return Bvh(skeleton, frames, frame_time)
