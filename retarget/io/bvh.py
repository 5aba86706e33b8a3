"""BVH motion capture: parse the hierarchy and frames, run forward kinematics, map rig names to body joints."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion import KINECT_JOINTS, Motion
from .text import finite_number, read_text

log = logging.getLogger(__name__)

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}
END_SITE = "End Site"
REQUIRED_JOINTS = ("shoulder_left", "elbow_left", "wrist_left", "shoulder_right", "elbow_right", "wrist_right")

# Metres per file unit ('cmu': the CMU ASF length unit, 1/0.45 inch, kept by the widespread cgspeed BVH
# conversions of the CMU database), and the wrist-to-wrist path length (through the shoulders) of an adult.
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
ADULT_WRIST_SPAN_M = 1.35


# ----------------------------------------------------------------------------------------------------------
# Parsing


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


# ----------------------------------------------------------------------------------------------------------
# Forward kinematics


Quaternion = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # (w, x, y, z), each [T]


def _quat_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    """Hamilton product a * b, elementwise over frames (the rotation b then a, i.e. matrix A @ B)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _quat_apply(q: Quaternion, v: np.ndarray) -> np.ndarray:
    """Rotate v ([3] or [3, T]) by the unit quaternions q; [3, T]."""
    w, x, y, z = q
    vx, vy, vz = v[0], v[1], v[2]
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    out = np.empty((3, len(w)))
    out[0] = vx + w * tx + y * tz - z * ty
    out[1] = vy + w * ty + z * tx - x * tz
    out[2] = vz + w * tz + x * ty - y * tx
    return out


def local_transforms(skeleton: Skeleton, frames: np.ndarray, j: int,
                     start: int) -> tuple[Quaternion | None, np.ndarray]:
    """Joint j's rotations over all frames (None if it has none) and translation ([3] or [3, T]) in its parent.

    Rotations compose in the joint's CHANNELS order (R = R_first @ R_second @ R_third: intrinsic Euler
    angles in degrees); position channels replace the matching OFFSET components, as for a root whose
    positions are absolute. `start` is the joint's first column in `frames`.
    """
    rotation: Quaternion | None = None
    translation = skeleton.offsets[j]
    for k, chan in enumerate(skeleton.channels[j]):
        values = frames[:, start + k]
        axis = "XYZ".index(chan[0])
        if chan.endswith("rotation"):
            half = np.radians(values) / 2
            zero = np.zeros_like(half)
            sin = np.sin(half)
            q = (np.cos(half), sin if axis == 0 else zero, sin if axis == 1 else zero, sin if axis == 2 else zero)
            rotation = q if rotation is None else _quat_mul(rotation, q)
        else:
            if translation.ndim == 1:
                translation = np.repeat(translation[:, None], len(frames), axis=1)
            translation[axis] = values
    return rotation, translation


def forward_kinematics(skeleton: Skeleton, frames: np.ndarray, joints: list[int] | None = None) -> np.ndarray:
    """World positions [T, len(joints), 3] (file units) of the given joints (all when None), all frames at once."""
    wanted = list(range(skeleton.n_joints)) if joints is None else list(joints)
    needed = set(wanted)
    for j in wanted:
        needed.update(skeleton.ancestors(j))
    pending_children = {j: 0 for j in needed}
    for j in needed:
        if skeleton.parents[j] >= 0:
            pending_children[skeleton.parents[j]] += 1
    t = len(frames)
    rotations: dict[int, Quaternion | None] = {}
    positions: dict[int, np.ndarray] = {}
    out = np.empty((len(wanted), 3, t))
    slots: dict[int, list[int]] = {}
    for slot, j in enumerate(wanted):
        slots.setdefault(j, []).append(slot)
    starts = skeleton.channel_starts()
    for j in sorted(needed):  # file order puts parents before children
        local_r, local_t = local_transforms(skeleton, frames, j, starts[j])
        parent = skeleton.parents[j]
        if parent < 0:
            pos = np.broadcast_to(local_t.reshape(3, -1), (3, t)).astype(float)
            rot = local_r
        else:
            parent_r = rotations[parent]
            pos = positions[parent] + (local_t.reshape(3, -1) if parent_r is None else _quat_apply(parent_r, local_t))
            rot = parent_r if local_r is None else (local_r if parent_r is None else _quat_mul(parent_r, local_r))
            pending_children[parent] -= 1
            if pending_children[parent] == 0:  # free memory along long files
                del rotations[parent], positions[parent]
        rotations[j], positions[j] = rot, pos
        for slot in slots.get(j, []):
            out[slot] = pos
    return out.transpose(2, 0, 1)


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """[N, 3] joint positions of the rest pose (all channels zero, offsets only), file units."""
    pos = np.zeros((skeleton.n_joints, 3))
    for j, p in enumerate(skeleton.parents):
        pos[j] = skeleton.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


# ----------------------------------------------------------------------------------------------------------
# Rig names -> canonical body joints
#
# Names are split into a side and body words (prefixes such as 'mixamorig:', 'CC_Base_', 'Bip01' dropped).
# Only the wrist is found by name ('wrist', else 'hand'); the rest of the arm is read off the hierarchy:
# elbow = the wrist's nearest non-helper ancestor, shoulder = the elbow's, clavicle = the shoulder's when
# it is on the same side. So 'LeftShoulder' is the clavicle in MotionBuilder/Mixamo rigs (its child
# 'LeftArm' leads to the elbow) and the shoulder joint in CMU-derived ones (its parent is 'LeftCollar').
# Helper bones (twist, roll, share, IK, control) are skipped wherever they sit. Legs work the same way
# from the ankle ('ankle', else 'foot'). spine_shoulder is the midpoint of the two clavicles' roots.

_TOKEN_RE = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_PREFIX_TOKENS = {"mixamorig", "cc", "base", "bip", "character", "def"}
_SIDE_TOKENS = {"left": "left", "l": "left", "lft": "left", "right": "right", "r": "right", "rt": "right",
                "rgt": "right"}
# Body words a glued side letter may precede (CMU ASF 'lhumerus', DAZ 'lShldr' written in lower case).
_BODY_WORDS = ("humerus", "radius", "wrist", "hand", "clavicle", "collar", "shldr", "shoulder", "forearm",
               "upperarm", "uparm", "arm", "femur", "tibia", "foot", "toes", "toe", "thigh", "shin", "hip",
               "knee", "ankle", "elbow", "upleg", "leg", "thumb", "fingers", "finger", "index", "middle")
_TWIST = ("twist", "roll", "share", "helper")
_CONTROL = {"ik", "fk", "ctrl", "control", "pole", "target", "aux"}
_END = {"end", "nub", "tip", "top", "site"}
_FINGERS = {"thumb": ("thumb", "finger0"), "index": ("index", "finger1"),
            "middle": ("middle", "mid", "finger2"), "finger": ("finger", "ring", "pinky", "pinkie", "little")}


@dataclass(frozen=True)
class RigName:
    """A rig joint name split into its side (left/right/None) and its words without prefix or side."""

    side: str | None
    words: tuple[str, ...]

    @classmethod
    def of(cls, name: str) -> "RigName":
        """Split a rig name such as 'mixamorig:LeftForeArm', 'CC_Base_L_Hand', 'Bip01 R UpperArm', 'lhumerus'."""
        if name.endswith("/" + END_SITE):
            return cls(None, ("site",))
        low = [t.lower() for t in _TOKEN_RE.findall(re.split(r"[:|]", name)[-1])]
        stripped = False
        while low and (low[0] in _PREFIX_TOKENS or (stripped and low[0].isdigit())):
            low.pop(0)
            stripped = True
        side = None
        rest = []
        for word in low:
            if side is None and word in _SIDE_TOKENS:
                side = _SIDE_TOKENS[word]
            else:
                rest.append(word)
        if side is None and rest:
            for glued, which in (("left", "left"), ("right", "right"), ("l", "left"), ("r", "right")):
                tail = rest[0][len(glued):]
                if rest[0].startswith(glued) and tail.startswith(_BODY_WORDS):
                    side, rest[0] = which, tail
                    break
        return cls(side, tuple(rest))

    @property
    def body(self) -> str:
        """The words run together ('forearm', 'handindex1')."""
        return "".join(self.words)

    def has(self, *words: str) -> bool:
        """Whether the body word contains any of these."""
        return any(w in self.body for w in words)

    @property
    def helper(self) -> bool:
        """A twist/roll/IK/control bone: never a joint of the main chain."""
        return self.has(*_TWIST) or any(w in _CONTROL for w in self.words)

    @property
    def end(self) -> bool:
        """An end marker (End Site, '..._End', 'HeadTop_End', 'Finger0Nub', 'HandTip')."""
        return not self.words or self.words[-1] in _END

    @property
    def metacarpal(self) -> bool:
        """A palm bone ('LeftInHandIndex', 'metacarpal_index_l'), before a finger's first knuckle."""
        return "in" in self.words or self.has("metacarpal", "carpal")

    def finger(self) -> str | None:
        """Which finger the name is of (thumb, index, middle, finger) or None."""
        for kind, words in _FINGERS.items():
            if self.has(*words):
                return kind
        return None


class _Rig:
    """Rules over a hierarchy that find the canonical body joints (indices into the skeleton)."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.sk = skeleton
        self.info = [RigName.of(n) for n in skeleton.names]
        self.depth = [skeleton.depth(j) for j in range(skeleton.n_joints)]
        self.kids = [skeleton.children(j) for j in range(skeleton.n_joints)]
        self.found: dict[str, list[int]] = {}

    def _shallowest(self, candidates: list[int]) -> int | None:
        """The candidate nearest the root (file order breaks ties)."""
        return min(candidates, key=lambda j: (self.depth[j], j)) if candidates else None

    def _up(self, j: int) -> int | None:
        """The nearest ancestor of j that is not a helper (twist, IK) bone."""
        for a in self.sk.ancestors(j):
            if not self.info[a].helper:
                return a
        return None

    def _segment_start(self, j: int) -> int:
        """The first joint of a bone split into numbered parts (Rigify 'forearm.L' -> 'forearm.L.001')."""
        base = re.sub(r"\d+$", "", self.info[j].body)
        while True:
            up = self._up(j)
            if up is None or self.info[up].side != self.info[j].side or \
                    re.sub(r"\d+$", "", self.info[up].body) != base:
                return j
            j = up

    def _descendants(self, j: int) -> list[int]:
        """All descendants of j."""
        out, todo = [], list(self.kids[j])
        while todo:
            k = todo.pop()
            out.append(k)
            todo.extend(self.kids[k])
        return out

    def _leaf(self, j: int) -> int:
        """Follow the first non-helper child down to a leaf (an End Site where there is one)."""
        while True:
            kids = [k for k in self.kids[j] if not self.info[k].helper]
            if not kids:
                return j
            j = kids[0]

    def _named(self, side: str | None, accept) -> list[int]:
        """Non-helper joints on a side (None: no side) whose name passes `accept`; those whose parent is on
        the same side (in a limb chain, unlike a stray 'ik_hand_l') are preferred where there are any."""
        named = [j for j, info in enumerate(self.info) if info.side == side and not info.helper and accept(info)]
        if side is None:
            return named
        chained = [j for j in named if (up := self._up(j)) is not None and self.info[up].side == side]
        return chained or named

    def _arm(self, side: str) -> None:
        """Wrist from its name; elbow, shoulder and clavicle as its chain up; hand, tip and thumb below it."""
        s = "_" + side
        plain = lambda i: not i.end and i.finger() is None  # noqa: E731
        wrist = self._shallowest(self._named(side, lambda i: plain(i) and i.has("wrist")))
        palm = None
        if wrist is not None:
            below = [k for k in self._descendants(wrist) if self.info[k].side == side]
            palm = self._shallowest([k for k in below if plain(self.info[k]) and self.info[k].has("hand")])
        else:
            wrist = self._shallowest(self._named(side, lambda i: plain(i) and i.has("hand")))
        if wrist is None:  # a rig without hands: the forearm's End Site is the wrist
            forearm = self._shallowest(self._named(side, lambda i: i.has("forearm", "lowerarm", "elbow", "radius")))
            ends = [k for k in self.kids[forearm] if self.sk.end_site[k]] if forearm is not None else []
            wrist = ends[0] if ends else None
        if wrist is None:
            return
        self.found["wrist" + s] = [wrist]
        elbow = self._up(wrist)
        if elbow is not None and self.info[elbow].side == side:
            elbow = self._segment_start(elbow)
            self.found["elbow" + s] = [elbow]
            shoulder = self._up(elbow)
            if shoulder is not None and self.info[shoulder].side == side:
                shoulder = self._segment_start(shoulder)
                self.found["shoulder" + s] = [shoulder]
                clavicle = self._up(shoulder)
                if clavicle is not None and self.info[clavicle].side == side:
                    self.found["_clavicle" + s] = [clavicle]
        hand = palm if palm is not None else wrist
        below = [k for k in self._descendants(wrist) if not self.info[k].helper]
        fingers = {kind: self._shallowest([k for k in below if self.info[k].finger() == kind])
                   for kind in _FINGERS}
        if palm is None:  # the hand is the knuckle row: the first middle (else index) joint past any metacarpal
            for kind in ("middle", "index"):
                row = [k for k in below if self.info[k].finger() == kind]
                knuckle = self._shallowest([k for k in row if not self.info[k].metacarpal])
                if knuckle is None:
                    knuckle = self._shallowest(row)
                if knuckle is not None:
                    self.found["hand" + s] = [knuckle]
                    break
        else:
            self.found["hand" + s] = [palm]
        tip_root = next((fingers[k] for k in ("middle", "index", "finger") if fingers[k] is not None), None)
        if tip_root is None:
            ends = [k for k in self.kids[hand] if self.info[k].end]
            tip_root = ends[0] if ends else None
        if tip_root is not None:
            self.found["hand_tip" + s] = [self._leaf(tip_root)]
        if fingers["thumb"] is not None:
            self.found["thumb" + s] = [self._leaf(fingers["thumb"])]

    def _leg(self, side: str) -> None:
        """Ankle from its name ('ankle', else 'foot'); knee and hip as its chain up; the toe below it."""
        s = "_" + side
        plain = lambda i: not i.end and not i.has("toe", "ball")  # noqa: E731
        ankle = self._shallowest(self._named(side, lambda i: plain(i) and i.has("ankle")))
        if ankle is None:
            ankle = self._shallowest(self._named(side, lambda i: plain(i) and i.has("foot")))
        if ankle is None:
            return
        knee = self._up(ankle)
        hip = self._up(knee) if knee is not None else None
        if hip is None or self.info[knee].side != side or self.info[hip].side != side:
            return
        self.found.update({"ankle" + s: [ankle], "knee" + s: [knee], "hip" + s: [hip]})
        kids = [k for k in self.kids[ankle] if not self.info[k].helper]
        toes = [k for k in kids if self.info[k].has("toe", "ball")]
        if toes or kids:
            self.found["foot" + s] = [(toes or kids)[0]]

    def _lca(self, a: int, b: int) -> int:
        """Lowest common ancestor of two joints (inclusive)."""
        chain = [a] + self.sk.ancestors(a)
        for j in [b] + self.sk.ancestors(b):
            if j in chain:
                return j
        return 0

    def _spine_and_head(self, rest: np.ndarray) -> None:
        """Spine base (hips), spine shoulder (between the clavicles), spine mid, neck and head."""
        f = self.found
        base = self._shallowest(self._named(None, lambda i: i.body in ("hips", "hip", "pelvis")))
        if base is None and "hip_left" in f and "hip_right" in f:
            base = self._lca(f["hip_left"][0], f["hip_right"][0])
        f["spine_base"] = [base if base is not None else 0]
        if "shoulder_left" not in f or "shoulder_right" not in f:
            return
        chest = self._lca(f["shoulder_left"][0], f["shoulder_right"][0])
        if "_clavicle_left" in f and "_clavicle_right" in f:
            f["spine_shoulder"] = f["_clavicle_left"] + f["_clavicle_right"]
        else:
            f["spine_shoulder"] = [chest]
        bottom = rest[f["spine_base"][0]]
        middle = 0.5 * (bottom + rest[f["spine_shoulder"]].mean(axis=0))
        spine = [j for j in [chest] + self.sk.ancestors(chest)
                 if f["spine_base"][0] in self.sk.ancestors(j) and not self.info[j].helper]
        if spine:
            f["spine_mid"] = [min(spine, key=lambda j: np.linalg.norm(rest[j] - middle))]
        head = self._shallowest([j for j, i in enumerate(self.info)
                                 if i.side is None and i.has("head") and not i.end])
        necks = [j for j, i in enumerate(self.info) if i.side is None and i.has("neck") and not i.end]
        neck = self._shallowest([j for j in necks if not self.info[j].helper])
        if neck is None:
            neck = self._shallowest(necks)  # Character Creator's neck bones are all called NeckTwist
        if head is None:
            return
        ends = [k for k in self.kids[head] if self.info[k].end]
        top = ends[0] if ends else None
        if neck is not None:
            f["neck"], f["head"] = [neck], [top if top is not None else head]
        elif top is not None:
            f["neck"], f["head"] = [head], [top]
        elif self._up(head) is not None:
            f["neck"], f["head"] = [self._up(head)], [head]

    def find(self) -> dict[str, list[int]]:
        """Canonical joint -> rig joint indices (several: their midpoint)."""
        for side in ("left", "right"):
            self._arm(side)
            self._leg(side)
        self._spine_and_head(rest_positions(self.sk))
        return {k: v for k, v in self.found.items() if not k.startswith("_")}


def find_joints(skeleton: Skeleton, mapping: dict[str, str] | None = None,
                path: str | Path | None = None) -> dict[str, list[int]]:
    """Canonical joint -> rig joint indices by the naming rules, with `mapping` (rig name -> canonical) overriding."""
    found = _Rig(skeleton).find()
    if mapping:
        explicit: dict[str, list[int]] = {}
        for rig_name, canonical in mapping.items():
            if rig_name not in skeleton.names:
                raise InputError(f"mapping names rig joint '{rig_name}', which the file does not have "
                                 f"(it has: {', '.join(skeleton.names)})", path=path, field="mapping")
            if canonical not in KINECT_JOINTS:
                raise InputError(f"mapping sends '{rig_name}' to unknown joint '{canonical}' "
                                 f"(canonical joints: {', '.join(KINECT_JOINTS)})", path=path, field="mapping")
            explicit.setdefault(canonical, []).append(skeleton.index(rig_name))
        taken = {j for js in explicit.values() for j in js}
        found = {c: js for c, js in found.items() if not taken.intersection(js)}
        found.update(explicit)
    missing = [c for c in REQUIRED_JOINTS if c not in found]
    if missing:
        rig = [n for n, e in zip(skeleton.names, skeleton.end_site) if not e]
        raise InputError(f"could not find the joints {', '.join(missing)} in this rig (its joints: {', '.join(rig)}); "
                         f"give an explicit mapping of rig joint name -> canonical joint (mapping= in Python, "
                         f"a --joint-map JSON file to retarget encode), e.g. {{\"<rig joint>\": \"{missing[0]}\"}}",
                         path=path)
    return found


# ----------------------------------------------------------------------------------------------------------
# Units, up axis, reading


def guess_scale(skeleton: Skeleton, found: dict[str, list[int]]) -> tuple[str, float]:
    """(unit name, metres per unit) that makes the wrist-to-wrist span (arms out, shoulder width) adult-sized."""
    rest = rest_positions(skeleton)
    length = float(np.linalg.norm(rest[found["shoulder_left"]].mean(axis=0)
                                  - rest[found["shoulder_right"]].mean(axis=0)))
    for side in ("left", "right"):
        tops = set(found["shoulder_" + side])
        for j in found["wrist_" + side]:
            while j >= 0 and j not in tops:
                length += float(np.linalg.norm(skeleton.offsets[j]))
                j = skeleton.parents[j]
    if length <= 0:
        return "m", 1.0
    unit = min(UNITS, key=lambda u: abs(np.log(length * UNITS[u] / ADULT_WRIST_SPAN_M)))
    span = length * UNITS[unit]
    if not 0.7 < span / ADULT_WRIST_SPAN_M < 1.4:
        log.warning("unusual wrist-to-wrist span %.2f m (assuming %s); pass scale= if that is wrong", span, unit)
    return unit, UNITS[unit]


def up_axis(spine_base: np.ndarray, spine_top: np.ndarray) -> tuple[str, int]:
    """(axis, sign) of the mean spine direction over all frames: the capture's up axis."""
    v = spine_top - spine_base
    mean = (v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)).mean(axis=0)
    k = int(np.argmax(np.abs(mean)))
    return "xyz"[k], int(np.sign(mean[k]) or 1)


def to_motion(bvh: Bvh, mapping: dict[str, str] | None = None, scale: float | None = None,
              path: str | Path | None = None) -> Motion:
    """The found body joints of a parsed BVH as a Motion in metres."""
    sk = bvh.skeleton
    found = find_joints(sk, mapping, path)
    if scale is None:
        unit, factor = guess_scale(sk, found)
    else:
        try:
            unit, factor = "given", float(scale)
        except (TypeError, ValueError):
            factor = float("nan")
        if not (np.isfinite(factor) and factor > 0):
            raise InputError(f"scale must be a positive number of metres per unit, got {scale!r}", path=path,
                             field="scale")
    joints = [c for c in KINECT_JOINTS if c in found]
    # the up axis from the spine: base (the rig's root if mapped away) to the top (or the shoulders' midpoint)
    base = found.get("spine_base", [0])
    top = found.get("spine_shoulder", found["shoulder_left"] + found["shoulder_right"])
    columns = sorted({j for c in joints for j in found[c]} | set(base) | set(top))
    world = forward_kinematics(sk, bvh.frames, columns) * factor
    col = {j: k for k, j in enumerate(columns)}

    def track(rig_joints: list[int]) -> np.ndarray:
        """[T, 3] mean position of some rig joints."""
        return world[:, [col[j] for j in rig_joints]].mean(axis=1)

    positions = np.stack([track(found[c]) for c in joints], axis=1)
    axis, sign = up_axis(track(base), track(top))
    if sign < 0:
        log.warning("the spine points along -%s; the capture is upside down in its own coordinates", axis)
    times = np.arange(len(bvh.frames)) * bvh.frame_time
    meta = {"format": "bvh", "frame_time": bvh.frame_time, "fps": 1.0 / bvh.frame_time,
            "rig_joints": {c: [sk.names[j] for j in found[c]] for c in joints},
            "units": unit, "scale": factor, "units_guessed": scale is None, "up_sign": sign,
            "explicit_mapping": dict(mapping or {})}
    log.info("BVH %s: %d frames at %.1f fps, units %s, up %s%s", path or "", len(times), meta["fps"], unit,
             "+" if sign > 0 else "-", axis)
    return Motion(positions=positions, times=times, joints=joints, up_axis=axis,
                  source=str(path) if path is not None else "", meta=meta)


def read(path: str | Path, mapping: dict[str, str] | str | None = None, scale: float | None = None) -> Motion:
    """Read a BVH file into a Motion (metres; body joints found by name rules, `mapping` overrides).

    `mapping` is rig name -> canonical joint, as a dict or as 'RigName=canonical,...' text (a CLI option).
    """
    path = Path(path)
    if isinstance(mapping, str):
        mapping = mapping_from_text(mapping)
    return to_motion(parse(read_text(path, errors="replace"), path), mapping=mapping, scale=scale, path=path)


def mapping_from_text(spec: str) -> dict[str, str]:
    """Parse a mapping given as 'RigName=canonical,RigName=canonical' (as a command line option would)."""
    mapping = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        rig, sep, canonical = item.rpartition("=")
        if not sep or not rig.strip() or not canonical.strip():
            raise InputError(f"bad mapping item '{item}' (expected RigName=canonical_joint)", field="mapping")
        mapping[rig.strip()] = canonical.strip()
    return mapping
