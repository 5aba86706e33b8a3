"""Motion: the one in-memory form of every capture (Kinect, BVH, synthetic), in the source's own coordinates.

No file format lives here: readers and writers are in retarget.io (the .npz form in io.motion_npz).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

# Canonical body joints (Kinect v2 JointType order, snake_case). Readers map their own names onto these.
KINECT_JOINTS: tuple[str, ...] = (
    "spine_base", "spine_mid", "neck", "head",
    "shoulder_left", "elbow_left", "wrist_left", "hand_left",
    "shoulder_right", "elbow_right", "wrist_right", "hand_right",
    "hip_left", "knee_left", "ankle_left", "foot_left",
    "hip_right", "knee_right", "ankle_right", "foot_right",
    "spine_shoulder", "hand_tip_left", "thumb_left", "hand_tip_right", "thumb_right",
)

UP_AXES = ("x", "y", "z")
# Physical bounds of a capture: a person is not a kilometre wide, and a take lasts less than a day. Beyond
# either, a file holds a unit or format error, and every reader says so (check_plausible).
MAX_COORDINATE_M = 1000.0
MAX_SPAN_S = 24 * 3600.0


@dataclass
class Motion:
    """Joint positions over time.

    positions: [T, J, 3] metres in the source's coordinates; times: [T] seconds, increasing;
    confidence: [T, J] in [0, 1] (Kinect: tracked 1.0, inferred 0.5, not tracked 0.0);
    joints: J canonical joint names (see KINECT_JOINTS); up_axis: the source's up axis.
    """

    positions: np.ndarray
    times: np.ndarray
    joints: list[str]
    confidence: np.ndarray | None = None
    up_axis: str = "y"
    source: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float)
        self.times = np.asarray(self.times, dtype=float)
        self.joints = list(self.joints)
        t, j = self.positions.shape[:2] if self.positions.ndim == 3 else (0, 0)
        if self.positions.ndim != 3 or self.positions.shape[2] != 3:
            raise ValueError(f"positions must be [T, J, 3], got {self.positions.shape}")
        if self.times.shape != (t,):
            raise ValueError(f"times must be [{t}], got {self.times.shape}")
        if len(self.joints) != j:
            raise ValueError(f"{j} joints in positions but {len(self.joints)} names")
        if self.confidence is None:
            self.confidence = np.ones((t, j))
        self.confidence = np.asarray(self.confidence, dtype=float)
        if self.confidence.shape != (t, j):
            raise ValueError(f"confidence must be [{t}, {j}], got {self.confidence.shape}")
        if self.up_axis not in UP_AXES:
            raise ValueError(f"up_axis must be one of {UP_AXES}, got {self.up_axis!r}")

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return self.positions.shape[0]

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return float(self.times[-1] - self.times[0]) if self.n_frames else 0.0

    def has(self, joint: str) -> bool:
        """Whether the capture has this canonical joint."""
        return joint in self.joints

    def index(self, joint: str) -> int:
        """Column of a canonical joint; a clear error if the capture lacks it."""
        try:
            return self.joints.index(joint)
        except ValueError:
            raise InputError(f"capture has no joint '{joint}' (it has: {', '.join(self.joints)})",
                             path=self.source or None) from None

    def joint(self, joint: str) -> np.ndarray:
        """[T, 3] track of one joint."""
        return self.positions[:, self.index(joint), :]


def check_plausible(motion: Motion, path: str | Path | None = None) -> Motion:
    """The motion, or an InputError naming the joint (and frame) of what no capture holds: a tracked joint at
    NaN or beyond MAX_COORDINATE_M, confidence outside [0, 1], times not finite and increasing or spanning
    more than MAX_SPAN_S."""
    where = path if path is not None else (motion.source or None)
    tracked = motion.confidence > 0
    bad = tracked[:, :, None] & ~(np.abs(motion.positions) <= MAX_COORDINATE_M)   # NaN fails the comparison
    if bad.any():
        t, j, _ = np.argwhere(bad)[0]
        raise InputError(f"joint {motion.joints[j]} at frame {t} is not within {MAX_COORDINATE_M:g} m "
                         f"({motion.positions[t, j].tolist()})", path=where, field=motion.joints[j])
    if not (np.all(np.isfinite(motion.confidence)) and np.all((motion.confidence >= 0) & (motion.confidence <= 1))):
        raise InputError("confidence must lie in [0, 1]", path=where, field="confidence")
    if not np.all(np.isfinite(motion.times)) or np.any(np.diff(motion.times) <= 0):
        raise InputError("times must be finite and increasing", path=where, field="times")
    if motion.n_frames and motion.times[-1] - motion.times[0] > MAX_SPAN_S:
        raise InputError(f"the capture spans more than a day ({MAX_SPAN_S:g} s)", path=where, field="times")
    return motion
