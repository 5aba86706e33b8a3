"""LabanEditor's key-frame modes (total, parallel, naive), reproducing its published outputs exactly.

Facts taken from microsoft/LabanotationSuite GestureAuthoringTools/LabanEditor/src (kinect.py,
labanotation/alg*.py, labanProcessor.py, tool/*.py), rewritten with numpy:

- Loader (kinect.py, run as Python 2): the first frame is at 1 ms; each next frame is 33 ms times
  max(1, (dt // 10000) // 30) after the previous real frame (dt in 100 ns ticks, integer division).
  Gap filling: where dt // 10000 > 40 ms, (dt // 10000) // 30 - 1 frames are inserted, linearly
  interpolated, at 1 + 33 * (their index) ms.
- Body frame per frame (labanProcessor): x = (spine_mid - R shoulder) x (L shoulder - R shoulder),
  y = L shoulder - R shoulder, z = x x y. Elbow columns are shoulder -> elbow, wrist columns elbow -> wrist.
  theta = polar angle from z, phi = azimuth from x (atan with quadrant fix, left positive), in degrees;
  binned with LabanEditor's own inequalities.
- total: the raw wrist tracks, Gaussian (window 31, sigma 5, edge padded), velocity and acceleration by
  backward differences over the frame times, E = |a_L| + |a_R| - |v_L| - |v_R| (each RMS over the axes,
  min-max normalised); key frames are the emission peaks of its peak/valley tracker (delta 1e-6).
- parallel: per column the "geodesic" angular speed sqrt((dphi sin theta)^2 + dtheta^2) (theta, phi in
  degrees, sin taken of the degree value), smoothed twice (sigma 3 and 1, window 31); valleys of the wide
  curve (at most two per run of one symbol), each moved to the minimum of the narrow curve between the
  inflection points around it; valleys merged in windows of 9 frames (first group: its first frame, last
  group: its last, others: floor of the mean).
- Output (updateLaban): one Position per key frame; its duration is "-1" where the key frame's index
  equals the number of key frames minus one (LabanEditor's test), else "1"; a final Position at the last
  frame ("-1") unless it is a key frame; the initial Position LabanEditor also builds is overwritten in its
  JSON (both are keyed "Position0"), so it never appears. Head is always Forward/Normal, rotation ToLeft 0.
- naive: every (gap-filled) frame is a Position, times written as floats ("34.0").

Where a mode finds no key frame at all, LabanEditor writes an empty score; here the score then holds
the final Position alone (a Score needs a state).

A capture without Kinect ticks (BVH, .npz) uses the loader's non-Kinect branch: its own times in ms.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion import Motion
from ..notation import Direction, Entry, Level, Score, Symbol

METHODS = ("total", "parallel", "naive")
TICKS_PER_MS = 10_000
FRAME_MS = 33  # LabanEditor's frame step
GAP_FILL_MS = 40  # a longer interval gets interpolated frames
TOTAL_PARAMS = {"window": 31, "sigma": 5.0, "peak_delta": 1e-6}
PARALLEL_PARAMS = {"window": 31, "sigma": 3.0, "small_sigma": 1.0, "merge_frames": 9}

# LabanEditor's four columns: (canonical part, parent joint, child joint)
ARM_COLUMNS = (
    ("right_upper_arm", "shoulder_right", "elbow_right"),
    ("right_forearm", "elbow_right", "wrist_right"),
    ("left_upper_arm", "shoulder_left", "elbow_left"),
    ("left_forearm", "elbow_left", "wrist_left"),
)
_JOINTS = ("shoulder_left", "shoulder_right", "spine_mid", "elbow_left", "elbow_right", "wrist_left",
           "wrist_right")
_SECTORS = (Direction.FORWARD, Direction.LEFT_FORWARD, Direction.LEFT, Direction.LEFT_BACKWARD,
            Direction.BACKWARD, Direction.RIGHT_BACKWARD, Direction.RIGHT, Direction.RIGHT_FORWARD)
_LEVELS = (Level.HIGH, Level.MIDDLE, Level.LOW)
HEAD_SYMBOL = Symbol(Direction.FORWARD, Level.MIDDLE)


@dataclass
class Frames:
    """A capture as LabanEditor's loader sees it: ms times, joint tracks, which frames it filled."""

    times_ms: np.ndarray  # [N] float; whole milliseconds for Kinect ticks
    joints: dict[str, np.ndarray]  # name -> [N, 3]
    filled: np.ndarray  # [N] bool


@dataclass
class KeyFrames:
    """LabanEditor's Positions: frame index, duration string and JSON key of each, and the frames they index."""

    frames: Frames
    indices: list[int]
    durations: list[str]
    keys: list[str]


# ----------------------------------------------------------------------------- loading

def load_frames(motion: Motion) -> Frames:
    """LabanEditor's loader: Kinect ticks get its Python-2 integer time arithmetic and gap filling.

    A capture without raw Kinect ticks in meta['ticks'] (BVH, .npz, in-memory) takes the loader's other
    branch: frame times are the capture's own, in ms from the first frame (which is at 1 ms), and nothing
    is filled. (LabanEditor there expects whole-ms input; rounding 30 fps times to whole ms would add
    a 33/34 ms jitter its velocity terms turn into spurious key frames, so the times stay exact.)
    """
    if motion.n_frames < 2:
        raise InputError("LabanEditor's key-frame modes need at least 2 frames", path=motion.source or None)
    tracks = {name: motion.joint(name) for name in _JOINTS}
    ticks = motion.meta.get("ticks")
    if ticks is None or len(ticks) != motion.n_frames:
        times = 1.0 + (motion.times - motion.times[0]) * 1000.0
        return Frames(times_ms=times, joints=tracks, filled=np.zeros(motion.n_frames, dtype=bool))
    gap_ms = np.diff(np.asarray(ticks, dtype=np.int64)) // TICKS_PER_MS
    steps = np.maximum(gap_ms // 30, 1)
    real_ms = 1 + FRAME_MS * np.concatenate([[0], np.cumsum(steps)])
    inserted = np.where(gap_ms > GAP_FILL_MS, gap_ms // 30 - 1, 0)
    counts = np.concatenate([[1], inserted + 1])  # output frames ending with each real frame
    real = np.repeat(np.arange(motion.n_frames), counts)
    slot = np.arange(real.size) - np.repeat(np.cumsum(counts) - counts, counts)
    is_real = slot == counts[real] - 1
    times = np.where(is_real, real_ms[real], 1 + FRAME_MS * np.arange(real.size))
    prev = np.maximum(real - 1, 0)
    j = (slot + 1).astype(float)[:, None]
    n = counts[real].astype(float)[:, None]
    joints = {}
    for name, xyz in tracks.items():
        a, b = xyz[prev], xyz[real]
        joints[name] = np.where(is_real[:, None], b, a + ((b - a) * j) / n)
    return Frames(times_ms=times.astype(float), joints=joints, filled=~is_real)


# ----------------------------------------------------------------------------- geometry and cells

def _unit(v: np.ndarray) -> np.ndarray:
    """Rows divided by their length (summed in x, y, z order as labanProcessor.norm1d)."""
    return v / np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2)[:, None]


def _project(axes: tuple[np.ndarray, np.ndarray, np.ndarray], v: np.ndarray) -> np.ndarray:
    """[N, 3] components of v along the per-frame unit axes."""
    return np.stack([a[:, 0] * v[:, 0] + a[:, 1] * v[:, 1] + a[:, 2] * v[:, 2] for a in axes], axis=1)


def _spherical(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(theta, phi) in degrees as labanProcessor.to_sphere: atan(y/x) with its quadrant rules."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    r = np.sqrt(x ** 2 + y ** 2 + z ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.degrees(np.arccos(z / r))
        phi = np.degrees(np.arctan(y / x))
    phi = np.where(x == 0.0, np.where(y > 0, 90.0, -90.0), phi)
    phi = np.where((x < 0) & (y > 0), 180.0 + phi, np.where((x < 0) & (y < 0), -180.0 + phi, phi))
    zero = r == 0
    return np.where(zero, 0.0, theta), np.where(zero, 0.0, phi)


def arm_angles(frames: Frames) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per LabanEditor column: (theta, phi) in degrees in its per-frame body frame."""
    jt = frames.joints
    y_axis = jt["shoulder_left"] - jt["shoulder_right"]
    x_axis = np.cross(jt["spine_mid"] - jt["shoulder_right"], y_axis)
    z_axis = np.cross(x_axis, y_axis)
    axes = (_unit(x_axis), _unit(y_axis), _unit(z_axis))
    return {part: _spherical(_project(axes, jt[child] - jt[parent])) for part, parent, child in ARM_COLUMNS}


def cells(theta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LabanEditor's binning: (sector 0-7 from forward towards the left, or -1 for place; level 0-2)."""
    sector = np.full(theta.shape, 7)  # its fall-through: right forward
    bins = [
        ((phi <= 22.5) & (phi >= 0)) | ((phi < 0) & (phi > -22.5)),
        (phi <= 67.5) & (phi > 22.5),
        (phi <= 112.5) & (phi > 67.5),
        (phi <= 157.5) & (phi > 112.5),
        ((phi <= -157.5) & (phi > -180)) | ((phi <= 180) & (phi > 157.5)),
        (phi <= -112.5) & (phi > -157.5),
        (phi <= -67.5) & (phi > -112.5),
    ]
    for k in reversed(range(len(bins))):  # the first matching test wins, as in its if/elif chain
        sector = np.where(bins[k], k, sector)
    level = np.where(theta < 67.5, 0, np.where(theta < 112.5, 1, 2))
    place = (theta < 22.5) | ~(theta < 157.5)
    return np.where(place, -1, sector), level


_SYMBOLS = {(s, lv): Symbol(Direction.PLACE if s < 0 else _SECTORS[s], _LEVELS[lv])
            for s in range(-1, 8) for lv in range(3)}


# ----------------------------------------------------------------------------- signal tools

def gaussian_kernel(window: int, sigma: float) -> np.ndarray:
    """LabanEditor's wavfilter.gaussFilter (window centred; even windows skip the centre)."""
    if window % 2:
        offsets = [i - window // 2 for i in range(window)]
    else:
        offsets = [i - window / 2 + 1 if i < window / 2 else i - window / 2 for i in range(window)]
    weights = [math.e ** (-(x ** 2) / (2.0 * sigma ** 2)) for x in offsets]
    total = sum(weights)
    return np.array([w / total for w in weights])


def smooth(signal: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """wavfilter.calcFilter: edge-padded sliding dot product along axis 0 (same length)."""
    pad = len(kernel) // 2
    x = np.asarray(signal, dtype=float)
    padded = np.concatenate([np.repeat(x[:1], pad, axis=0), x, np.repeat(x[-1:], pad, axis=0)], axis=0)
    windows = np.lib.stride_tricks.sliding_window_view(padded, len(kernel), axis=0)
    return windows @ kernel


def _backward_difference(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """accessory.vel/acc: (x[i] - x[i-1]) / (t[i] - t[i-1]), first row copied from the second."""
    d = (values[1:] - values[:-1]) / (times[1:] - times[:-1])[:, None]
    return np.concatenate([d[:1], d], axis=0)


def _minmax(x: np.ndarray) -> np.ndarray:
    """accessory.norm of a 1-D series (a constant series becomes its length, as there)."""
    top, bottom = x.max(), x.min()
    if top - bottom == 0:
        return np.full(x.shape, float(len(x)))
    return (x - bottom) / (top - bottom)


def _rms(v: np.ndarray) -> np.ndarray:
    """sqrt((x^2 + y^2 + z^2) / 3) per row."""
    return np.sqrt((v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2) / 3.0)


def _forward_difference(y: np.ndarray) -> np.ndarray:
    """accessory.der: y[i+1] - y[i], last value repeated."""
    d = y[1:] - y[:-1]
    return np.concatenate([d, d[-1:]])


def _scaled(y: np.ndarray) -> np.ndarray:
    """10 * y / (max - min); a constant series gives NaN, which no test below passes (as in LabanEditor)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 10.0 * y / (y.max() - y.min())


def inflections(y: np.ndarray) -> list[int]:
    """accessory.inflection: 0, sign changes of y'' where |y'''| > 0.1 (scaled), and the last index."""
    d2 = _scaled(_forward_difference(_forward_difference(y)))
    d3 = _scaled(_forward_difference(_forward_difference(_forward_difference(y))))
    a, b = d2[:-1], d2[1:]
    change = (((a < 0) & (b > 0)) | ((a > 0) & (b < 0))) & (np.abs(d3[:-1]) > 0.1)
    at = np.flatnonzero(change)
    picked = np.where(a[at] < b[at], at, at + 1)
    return [0, *picked.tolist(), len(d2) - 1]


def emission_peaks(energy: np.ndarray, delta: float = 1e-6) -> list[int]:
    """kp_extractor.gaussian_pecdec: alternate valley/peak tracking with backtracking; the peaks."""
    data = energy.tolist()
    mx = mn = data[0]
    mx_pos = mn_pos = 0
    peaks: list[int] = []
    seeking_peak = False
    i = 0
    while i < len(data):
        value = data[i]
        if value > mx:
            mx_pos, mx = i, value
        if value < mn:
            mn_pos, mn = i, value
        if seeking_peak and value < mx - delta:
            peaks.append(mx_pos)
            seeking_peak = False
            i = mx_pos - 1
            mn, mn_pos = data[mx_pos], mx_pos
        elif not seeking_peak and value > mn + delta:
            seeking_peak = True
            i = mn_pos - 1
            mx, mx_pos = data[mn_pos], mn_pos
        i += 1
    return peaks


def symbol_runs(codes: np.ndarray) -> list[tuple[int, int]]:
    """accessory.split: runs of equal cells as (first, last) frames; the last frame joins no run."""
    runs = []
    count = len(codes)
    ptr, start = 1, 0
    while ptr < count and start < count:
        while codes[ptr] == codes[start] and ptr < count - 1:
            ptr += 1
        runs.append((start, ptr - 1))
        start = ptr
        ptr += 1
    return runs


def valleys(y: np.ndarray, runs: list[tuple[int, int]]) -> list[int]:
    """cluster.b_peak_dect: valleys of y (slope sign changes, flat-bottom ends), at most 2 per run."""
    dy = y[1:] - y[:-1]
    steepest = max(abs(dy.min()), abs(dy.max())) if dy.size else 0.0
    if steepest == 0:
        return []  # a flat curve has no valleys
    dy = dy * (1.0 / steepest)
    zero = 1e-6
    corner: list[int] = []
    pos = 0
    in_valley = False
    for i in range(1, len(dy) - 2):
        if dy[i] < 0 and dy[i + 1] > 0:
            pos = i
            if pos < len(y) - 1 and y[pos] > y[pos + 1]:
                pos += 1
            corner.append(pos)
        elif dy[i] < -zero and abs(dy[i + 1]) < zero:
            in_valley = True
            if pos < len(dy) - 1 and y[pos] > y[pos + 1]:
                pos += 1
            corner.append(pos)
        elif abs(dy[i]) < zero and dy[i + 1] > zero and in_valley:
            if pos < len(dy) - 1 and y[pos] > y[pos + 1]:
                pos += 1
            corner.append(pos)
            in_valley = False
    corner = list(dict.fromkeys(corner))
    ordered = np.sort(np.asarray(corner, dtype=int))
    dropped: set[int] = set()
    for start, end in runs:  # runs are disjoint, so each run's inner valleys can go at once
        lo, hi = np.searchsorted(ordered, [start, end + 1])
        if hi - lo > 2:
            dropped.update(ordered[lo + 1:hi - 1].tolist())
    return [j for j in corner if j not in dropped]


def _refine(corners: list[int], turning: list[int], narrow: np.ndarray) -> list[int]:
    """Move each valley to the first minimum of the narrow curve between its surrounding inflections."""
    out = []
    for j in corners:
        k = bisect.bisect_right(turning, j)  # the first inflection after j
        left, right = (turning[k - 1], turning[k]) if k < len(turning) else (0, 0)
        out.append(left + int(np.argmin(narrow[left:right + 1])))
    return out


def _merge(per_part: list[list[int]], count: int, merge_frames: int) -> list[int]:
    """algparallel's merge: windows of merge_frames frames over all valleys, one key frame per window."""
    hits = np.bincount(np.concatenate([np.asarray(p, dtype=int) for p in per_part]), minlength=count)
    starts = []
    ptr = 0
    while ptr < count:
        if hits[ptr] > 0:
            starts.append(ptr)
            ptr += merge_frames
        else:
            ptr += 1
    columns = []
    for part in per_part:
        values = np.asarray(part, dtype=int)
        by_value = np.argsort(values, kind="stable")
        columns.append((values, by_value, values[by_value], np.zeros(len(values), dtype=bool)))
    chosen = []
    for i, left in enumerate(starts):
        right = left + merge_frames
        group = []
        for values, by_value, sorted_values, taken in columns:
            lo, hi = np.searchsorted(sorted_values, [left, right + 1])
            skip = -1
            for p in np.sort(by_value[lo:hi]).tolist():  # in list order, as LabanEditor scans
                if taken[p] or p == skip:
                    continue
                group.append(int(values[p]))
                taken[p] = True
                # LabanEditor deletes the taken value and then steps past the value after it
                skip = p + 1
                while skip < len(values) and taken[skip]:
                    skip += 1
        if not group:
            continue
        if i == 0:
            chosen.append(min(group))
        elif i == len(starts) - 1:
            chosen.append(max(group))
        else:
            chosen.append(sum(group) // len(group))  # Python 2 integer mean
    return sorted(set(chosen))


# ----------------------------------------------------------------------------- the modes

def total_key_frames(frames: Frames, angles: dict, window: int = TOTAL_PARAMS["window"],
                     sigma: float = TOTAL_PARAMS["sigma"], peak_delta: float = TOTAL_PARAMS["peak_delta"]) -> list[int]:
    """The total-energy mode: peaks of E over both wrists."""
    kernel = gaussian_kernel(window, sigma)
    times = frames.times_ms
    terms = []
    for wrist in ("wrist_left", "wrist_right"):
        velocity = _backward_difference(times, smooth(frames.joints[wrist], kernel))
        acceleration = _backward_difference(times, velocity)
        terms.append((_minmax(_rms(acceleration)), _minmax(_rms(velocity))))
    (a_left, v_left), (a_right, v_right) = terms
    energy = a_left + a_right - v_left - v_right
    return sorted(set(emission_peaks(energy, peak_delta)))


def geodesic_speed(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """algparallel's angular speed (degree steps; sin of theta's degree value, as there)."""
    return np.sqrt((_forward_difference(phi) * np.sin(theta)) ** 2 + _forward_difference(theta) ** 2)


def parallel_key_frames(frames: Frames, angles: dict, codes: dict, window: int = PARALLEL_PARAMS["window"],
                        sigma: float = PARALLEL_PARAMS["sigma"], small_sigma: float = PARALLEL_PARAMS["small_sigma"],
                        merge_frames: int = PARALLEL_PARAMS["merge_frames"]) -> list[int]:
    """The parallel mode: refined angular-speed valleys per column, merged across columns."""
    wide_kernel, narrow_kernel = gaussian_kernel(window, sigma), gaussian_kernel(window, small_sigma)
    per_part = []
    for part, _, _ in ARM_COLUMNS:
        speed = geodesic_speed(*angles[part])
        wide, narrow = smooth(speed, wide_kernel), smooth(speed, narrow_kernel)
        corners = valleys(wide, symbol_runs(codes[part]))
        per_part.append(_refine(corners, inflections(wide), narrow))
    return _merge(per_part, len(frames.times_ms), merge_frames)


def key_frames(motion: Motion, method: str, **params) -> tuple[KeyFrames, dict]:
    """LabanEditor's Positions for a raw capture (read without gap filling), and the frames' cells."""
    if method not in METHODS:
        raise InputError(f"unknown LabanEditor method '{method}' (expected one of {', '.join(METHODS)})")
    _params(method, params)
    frames = load_frames(motion)
    angles = arm_angles(frames)
    codes = {}
    for part, (theta, phi) in angles.items():
        sector, level = cells(theta, phi)
        codes[part] = sector * 3 + level  # one integer per cell, for run detection and symbols
    count = len(frames.times_ms)
    if method == "naive":
        indices = list(range(count))
        return KeyFrames(frames, indices, ["1"] * (count - 1) + ["-1"], [f"Position{i}" for i in indices]), codes
    if method == "total":
        indices = total_key_frames(frames, angles, **params)
    else:
        indices = parallel_key_frames(frames, angles, codes, **params)
    durations = ["-1" if j == len(indices) - 1 else "1" for j in indices]
    keys = [f"Position{i}" for i in range(len(indices))]
    if not indices or indices[-1] != count - 1:
        indices = [*indices, count - 1]
        durations.append("-1")
        keys.append(f"Position{count - 1}")
    return KeyFrames(frames, indices, durations, keys), codes


def _params(method: str, params: dict) -> dict:
    """The full parameter set of a mode (defaults overridden by the caller's keywords)."""
    defaults = {"total": TOTAL_PARAMS, "parallel": PARALLEL_PARAMS, "naive": {}}[method]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise InputError(f"unknown parameter(s) for method '{method}': {', '.join(unknown)} "
                         f"(it takes: {', '.join(defaults) or 'none'})")
    return {**defaults, **params}


def encode(motion: Motion, method: str, **params) -> Score:
    """A Score as LabanEditor writes it for this capture: elbows, wrists, head, rotation at every Position."""
    if method not in METHODS:
        raise InputError(f"unknown LabanEditor method '{method}' (expected one of {', '.join(METHODS)})")
    full = _params(method, params)
    found, codes = key_frames(motion, method, **params)
    parts: dict[str, list[Entry]] = {part: [] for part, _, _ in ARM_COLUMNS}
    parts["head"], parts["torso"] = [], []
    hints = []
    count = len(found.frames.times_ms)
    at = np.asarray(found.indices, dtype=int)
    symbols = {part: [_SYMBOLS[c // 3, c % 3] for c in codes[part][at].tolist()]  # place: -1 // 3
               for part, _, _ in ARM_COLUMNS}
    for n, (time_ms, duration, key) in enumerate(zip(found.frames.times_ms[at].tolist(), found.durations,
                                                     found.keys)):
        end = time_ms / 1000.0
        start = end - max(int(duration), 0) / 1000.0
        for part, _, _ in ARM_COLUMNS:
            parts[part].append(Entry(start, end, symbol=symbols[part][n]))
        parts["head"].append(Entry(start, end, symbol=HEAD_SYMBOL))
        parts["torso"].append(Entry(start, end, rotation_deg=0.0))
        hint = {"key": key, "duration": duration, "rotation": ["ToLeft", "0"]}
        if time_ms.is_integer():  # as LabanEditor writes it; other times are left to the writer
            hint["start time"] = str(time_ms) if method == "naive" else str(int(time_ms))
        hints.append(hint)
    name = Path(motion.source).stem if motion.source else "capture"
    meta = {"name": name, "source": motion.source, "method": method, "params": full,
            "frames": count, "filled_frames": int(found.frames.filled.sum()),
            "labaneditor": {"indent": 2, "time_format": "float" if method == "naive" else "int",
                            "positions": hints}}
    return Score(parts=parts, meta=meta)
