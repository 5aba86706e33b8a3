"""Kinect v2 CSV as LabanotationSuite's KinectReader writes it: ticks, then 25 joints x (x, y, z, state)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion import KINECT_JOINTS, MAX_COORDINATE_M, Motion, check_plausible
from ..files import atomic_open, finite_number, read_text

log = logging.getLogger(__name__)

TICKS_PER_SECOND = 10_000_000  # Kinect timestamps count 100 ns ticks
N_JOINTS = len(KINECT_JOINTS)
FIELDS_PER_ROW = 1 + 4 * N_JOINTS
# Tracking state (0 not tracked, 1 inferred, 2 tracked) <-> confidence.
STATE_CONFIDENCE = np.array([0.0, 0.5, 1.0])
ARM_JOINTS = ("shoulder_left", "elbow_left", "wrist_left", "shoulder_right", "elbow_right", "wrist_right")
# An interval longer than this many nominal frame periods counts as dropped frames.
DROP_THRESHOLD_PERIODS = 1.5
_COMPONENTS = ("x", "y", "z", "tracking state")


def _field_name(column: int) -> str:
    """Human name of a CSV column (0 is the timestamp)."""
    if column == 0:
        return "timestamp"
    joint, component = divmod(column - 1, 4)
    return f"{KINECT_JOINTS[joint]} {_COMPONENTS[component]}"


def _strip_trailing_comma(line: str) -> str:
    """A row without the writer's trailing comma (which is optional)."""
    line = line.rstrip()
    return line[:-1] if line.endswith(",") else line


def _check_row(fields: list[str], path: Path, line: int) -> None:
    """Raise the precise error for a row the fast parser rejected."""
    if len(fields) != FIELDS_PER_ROW:
        if (len(fields) - 1) % 4 == 0 and len(fields) > 1:
            raise InputError(f"{(len(fields) - 1) // 4} joints in the row, expected {N_JOINTS} "
                             f"({FIELDS_PER_ROW} fields)", path=path, line=line)
        raise InputError(f"truncated or malformed row: {len(fields)} fields, expected {FIELDS_PER_ROW} "
                         f"(timestamp + {N_JOINTS} joints x 4)", path=path, line=line)
    for column, text in enumerate(fields):
        finite_number(text, path, line, _field_name(column))


def _parse_table(path: Path) -> tuple[np.ndarray, list[int]]:
    """[N, 101] float table of the file and the 1-based line number of each row."""
    text = read_text(path)
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    if not numbered:
        raise InputError("empty file: no frames", path=path)
    line_numbers = [n for n, _ in numbered]
    rows = [_strip_trailing_comma(ln) for _, ln in numbered]
    for k, row in enumerate(rows):
        if row.count(",") != FIELDS_PER_ROW - 1:
            _check_row(row.split(","), path, line_numbers[k])
    try:
        table = np.loadtxt(rows, delimiter=",", dtype=float, ndmin=2)  # fast C parser
    except ValueError:
        table = None
    if table is None or table.shape != (len(rows), FIELDS_PER_ROW) or not np.all(np.isfinite(table)):
        checked = []
        for k, row in enumerate(rows):  # locate the bad field for the message
            fields = row.split(",")
            _check_row(fields, path, line_numbers[k])
            checked.append([float(f) for f in fields])
        table = np.array(checked)
    return table, line_numbers


def find_dropped_frames(ticks: np.ndarray) -> dict:
    """Dropped frames from the timestamps: nominal period, total count, and (row before gap, frames missing)."""
    intervals = np.diff(ticks)
    if intervals.size == 0:
        return {"count": 0, "gaps": [], "period_ticks": 0}
    period = float(np.median(intervals))
    missing = np.rint(intervals / period).astype(int) - 1
    missing[intervals <= DROP_THRESHOLD_PERIODS * period] = 0
    where = np.flatnonzero(missing > 0)
    return {"count": int(missing.sum()), "gaps": [[int(i), int(missing[i])] for i in where],
            "period_ticks": period}


def _fill_gaps(ticks: np.ndarray, positions: np.ndarray, confidence: np.ndarray,
               gaps: list[list[int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Insert linearly interpolated frames into each gap; inserted frames get the lower neighbour confidence."""
    counts = np.ones(len(ticks), dtype=int)
    for row, n_missing in gaps:
        counts[row] += n_missing
    src = np.repeat(np.arange(len(ticks)), counts)  # row each output frame interpolates from
    offset = np.arange(len(src)) - np.repeat(np.cumsum(counts) - counts, counts)
    frac = (offset / counts[src])
    nxt = np.minimum(src + 1, len(ticks) - 1)
    new_ticks = np.rint(ticks[src] + frac * (ticks[nxt] - ticks[src])).astype(np.int64)
    new_pos = positions[src] + frac[:, None, None] * (positions[nxt] - positions[src])
    new_conf = np.where(offset[:, None] == 0, confidence[src], np.minimum(confidence[src], confidence[nxt]))
    return new_ticks, new_pos, new_conf, offset != 0


def read(path: str | Path, fill_gaps: bool = False) -> Motion:
    """Read a Kinect v2 CSV into a Motion (times in s from the first frame, raw ticks in meta['ticks'])."""
    path = Path(path)
    table, line_numbers = _parse_table(path)
    raw_ticks = table[:, 0]
    bad = np.flatnonzero((raw_ticks != np.rint(raw_ticks)) | (np.abs(raw_ticks) >= 2.0 ** 62))
    if bad.size:
        raise InputError("timestamp is not an integer tick count (100 ns ticks, below 2^62)", path=path,
                         line=line_numbers[bad[0]], field="timestamp")
    ticks = raw_ticks.astype(np.int64)
    back = np.flatnonzero(np.diff(ticks) <= 0)
    if back.size:
        k = back[0] + 1
        what = "repeats" if ticks[k] == ticks[k - 1] else "goes backwards"
        raise InputError(f"timestamp {what} ({ticks[k]} after {ticks[k - 1]})", path=path,
                         line=line_numbers[k], field="timestamp")
    values = table[:, 1:].reshape(len(ticks), N_JOINTS, 4)
    states = values[:, :, 3]
    bad_state = np.argwhere(~np.isin(states, (0.0, 1.0, 2.0)))
    if bad_state.size:
        k, j = bad_state[0]
        raise InputError(f"tracking state must be 0, 1 or 2, got {states[k, j]:g}", path=path,
                         line=line_numbers[k], field=f"{KINECT_JOINTS[j]} tracking state")
    far = np.argwhere(~(np.abs(values[:, :, :3]) <= MAX_COORDINATE_M))
    if far.size:
        k, j, c = far[0]
        raise InputError(f"coordinate {values[k, j, c]:g} m is beyond {MAX_COORDINATE_M:g} m", path=path,
                         line=line_numbers[k], field=f"{KINECT_JOINTS[j]} {'xyz'[c]}")
    confidence = STATE_CONFIDENCE[states.astype(int)]
    for name in ARM_JOINTS:
        j = KINECT_JOINTS.index(name)
        if not np.any(confidence[:, j] > 0):
            raise InputError(f"the arms are never tracked: joint '{name}' is not tracked in any of the "
                             f"{len(ticks)} frames (lines {line_numbers[0]}-{line_numbers[-1]})",
                             path=path, field=name)
    positions = values[:, :, :3].copy()
    dropped = find_dropped_frames(ticks)
    meta: dict = {"dropped_frames": dropped}
    if fill_gaps and dropped["count"]:
        ticks, positions, confidence, filled = _fill_gaps(ticks, positions, confidence, dropped["gaps"])
        meta["filled"] = filled
        log.info("%s: filled %d dropped frames", path, dropped["count"])
    meta["ticks"] = ticks
    times = (ticks - ticks[0]) / TICKS_PER_SECOND
    return check_plausible(Motion(positions=positions, times=times, joints=list(KINECT_JOINTS),
                                  confidence=confidence, up_axis="y", source=str(path), meta=meta), path)


def tracking_states(confidence: np.ndarray) -> np.ndarray:
    """Confidence [T, J] -> Kinect tracking state (>= 0.75 tracked 2, >= 0.25 inferred 1, else 0)."""
    c = np.asarray(confidence, dtype=float)
    return np.where(c >= 0.75, 2, np.where(c >= 0.25, 1, 0))


def write(motion: Motion, path: str | Path, start_ticks: int | None = None,
          precision: int | None = None) -> None:
    """Write a Motion with the Kinect joints as a Kinect v2 CSV (atomically).

    Timestamps: motion.meta['ticks'] when present and start_ticks is None, else start_ticks (default 0)
    plus the times in ticks. precision=None writes shortest exact floats (round-trips with read);
    an int writes that many significant digits, as the Kinect tools do (6).
    """
    missing = [j for j in KINECT_JOINTS if not motion.has(j)]
    if missing:
        raise InputError(f"a Kinect CSV needs all {N_JOINTS} Kinect joints; missing {', '.join(missing)}",
                         path=path)
    ticks = motion.meta.get("ticks")
    if start_ticks is not None or ticks is None or len(ticks) != motion.n_frames:
        base = 0 if start_ticks is None else int(start_ticks)
        ticks = base + np.rint((motion.times - motion.times[0]) * TICKS_PER_SECOND).astype(np.int64)
    ticks = np.asarray(ticks, dtype=np.int64)
    if np.any(np.diff(ticks) <= 0):
        raise InputError("frame times must increase strictly (at 100 ns resolution)", path=path)
    order = [motion.index(j) for j in KINECT_JOINTS]
    pos = motion.positions[:, order, :]
    if not np.all(np.isfinite(pos)):
        raise InputError("positions contain NaN or infinity", path=path)
    states = tracking_states(motion.confidence[:, order])
    value = "%r" if precision is None else f"%.{int(precision)}g"
    row_format = "%d," + f"{value},{value},{value},%d," * N_JOINTS + "\n"
    table = np.empty((motion.n_frames, FIELDS_PER_ROW))
    table[:, 0] = ticks  # exact: ticks stay far below 2**53
    table[:, 1:] = np.concatenate([pos, states[:, :, None]], axis=2).reshape(motion.n_frames, -1)
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.writelines(row_format % tuple(row) for row in table.tolist())
