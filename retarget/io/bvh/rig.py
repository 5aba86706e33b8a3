"""Which BVH joints are our canonical body joints (KINECT_JOINTS), and what unit the file is in.

BVH rigs name their joints freely (MotionBuilder/Mixamo 'LeftForeArm', CMU 'lradius', Character Creator
'CC_Base_L_Forearm', 3ds Max 'Bip01 L Forearm', Rigify 'forearm.L.001', DAZ 'lShldr'), and the same name
means different joints in different conventions. So names are used as little as possible:

Names are split into a side and body words (prefixes such as 'mixamorig:', 'CC_Base_', 'Bip01' dropped).
Only the wrist is found by name ('wrist', else 'hand'); the rest of the arm is read off the hierarchy:
elbow = the wrist's nearest non-helper ancestor, shoulder = the elbow's, clavicle = the shoulder's when
it is on the same side. So 'LeftShoulder' is the clavicle in MotionBuilder/Mixamo rigs (its child
'LeftArm' leads to the elbow) and the shoulder joint in CMU-derived ones (its parent is 'LeftCollar').
Helper bones (twist, roll, share, IK, control) are skipped wherever they sit. Legs work the same way
from the ankle ('ankle', else 'foot'). spine_shoulder is the midpoint of the two clavicles' roots;
spine_mid is the spine joint nearest halfway (at rest) between spine_base and spine_shoulder.

An explicit mapping (rig name -> canonical joint) overrides the rules joint by joint (`find_joints`;
`mapping_from_text` reads the CLI's 'RigName=canonical,...' form).

BVH files carry no unit either: `guess_scale` measures the rest pose's wrist-to-wrist path (wrist up
the arm to the shoulder, across the shoulders, down the other arm: the arm span) in file units and picks
the unit in UNITS whose metres are nearest, on a log scale, to an adult's span ADULT_WRIST_SPAN_M.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...motion import KINECT_JOINTS
from .parse import END_SITE, Skeleton
from .pose import rest_positions

log = logging.getLogger(__name__)

REQUIRED_JOINTS = ("shoulder_left", "elbow_left", "wrist_left", "shoulder_right", "elbow_right", "wrist_right")

# Metres per file unit ('cmu': the CMU ASF length unit, 1/0.45 inch, kept by the widespread cgspeed BVH
# conversions of the CMU database), and the wrist-to-wrist path length (through the shoulders) of an adult.
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
ADULT_WRIST_SPAN_M = 1.35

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


def mapping_from_text(spec: str) -> dict[str, str]:
    """Parse a mapping given as 'RigName=canonical,RigName=canonical' (as a command line option would)."""
    mapping = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        rig, sep, canonical = item.rpartition("=")
        if not sep or not rig.strip() or not canonical.strip():
            raise InputError(f"bad mapping item '{item}' (expected RigName=canonical_joint)", field="mapping")
        mapping[rig.strip()] = canonical.strip()
    return mapping
