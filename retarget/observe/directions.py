"""Per-frame body-part directions in the performer's own body frame, from a Motion of any source."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..errors import InputError
from ..motion import Motion
from ..notation import SEGMENTS, body_frames, head_gaze


@dataclass
class PartTracks:
    """What the key-frame methods observe: per part a body-frame track over the capture's frames.

    directions: part -> [T, 3] unit segment directions in the body frame (x forward, y left, z up);
    the head's is its gaze (notation.head_gaze);
    rotation_deg: [T] torso rotation (shoulder line against hip line about up, + = to the left),
    None where the capture has no hips; confidence: part (including "torso") -> [T] in [0, 1];
    lengths: part -> median segment length in metres.
    """

    times: np.ndarray
    directions: dict[str, np.ndarray]
    rotation_deg: np.ndarray | None
    confidence: dict[str, np.ndarray]
    lengths: dict[str, float]


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of [T, 3] and whether each was well defined (finite, non-zero)."""
    norm = np.linalg.norm(v, axis=-1)
    ok = np.isfinite(norm) & (norm > 1e-9)
    safe = np.where(ok, norm, 1.0)[:, None]
    return np.where(ok[:, None], v / safe, 0.0), ok


def _steady(motion: Motion, joint: str, sigma_frames: float) -> np.ndarray:
    """A joint's track smoothed over time (confidence-weighted Gaussian), for the slowly moving trunk joints."""
    p = motion.joint(joint)
    if sigma_frames <= 0:
        return p
    c = motion.confidence[:, motion.index(joint)]
    w = np.where(np.isfinite(p).all(1) & np.isfinite(c), c, 0.0)
    num = gaussian_filter1d(np.where(w[:, None] > 0, p, 0.0) * w[:, None], sigma_frames, axis=0, mode="nearest")
    den = gaussian_filter1d(w, sigma_frames, mode="nearest")[:, None]
    return np.where(den > 1e-6, num / np.where(den > 1e-6, den, 1.0), p)


def _frames(motion: Motion, sigma_frames: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame rotations R [T,3,3] (columns x forward, y left, z up) and which frames have a valid one."""
    top = "spine_shoulder" if motion.has("spine_shoulder") else "neck"
    sl, sr = _steady(motion, "shoulder_left", sigma_frames), _steady(motion, "shoulder_right", sigma_frames)
    base, spine_top = _steady(motion, "spine_base", sigma_frames), _steady(motion, top, sigma_frames)
    finite = np.isfinite(sl).all(1) & np.isfinite(sr).all(1) & np.isfinite(base).all(1) \
        & np.isfinite(spine_top).all(1)
    y = sl - sr
    up = spine_top - base
    ok = finite & (np.linalg.norm(y, axis=1) > 1e-6) & (np.linalg.norm(np.cross(y, up), axis=1) > 1e-9)
    y_fill, z_fill = np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    # Frames without a valid body frame get an identity placeholder; their confidence is zeroed.
    _, rot = body_frames(np.where(ok[:, None], sl, y_fill), np.where(ok[:, None], sr, -y_fill),
                              np.where(ok[:, None], base, 0.0), np.where(ok[:, None], spine_top, z_fill))
    return rot, ok


def part_tracks(motion: Motion, frame_sigma: float = 0.0, hip_sigma: float = 0.0) -> PartTracks:
    """Body-frame directions, torso rotation and confidence per part (hand only where the capture has hand tips).

    frame_sigma / hip_sigma (s): Gaussian smoothing of the trunk joints that make the body frame / the hip
    line, which move slowly, so that their noise does not enter every part.
    """
    if motion.n_frames == 0:
        raise InputError("capture has no frames", path=motion.source or None)
    steps = np.diff(motion.times)
    dt = float(np.median(steps[steps > 0])) if (steps > 0).any() else 1.0 / 30.0
    rot, frame_ok = _frames(motion, frame_sigma / dt)
    conf = np.where(np.isfinite(motion.confidence), motion.confidence, 0.0)
    frame_conf = np.minimum(conf[:, motion.index("shoulder_left")], conf[:, motion.index("shoulder_right")])
    frame_conf = np.where(frame_ok, frame_conf, 0.0)
    directions: dict[str, np.ndarray] = {}
    confidence: dict[str, np.ndarray] = {}
    lengths: dict[str, float] = {}
    for part, (parent, child) in SEGMENTS.items():
        if not (motion.has(parent) and motion.has(child)):
            continue
        seg = motion.joint(child) - motion.joint(parent)
        unit_world, ok = _unit(seg)
        # world -> body: d_body = R^T d_world (R's columns are the body axes in world coordinates)
        directions[part] = np.einsum("tji,tj->ti", rot, unit_world)
        if part == "head":
            directions[part] = head_gaze(directions[part])
        c = np.minimum(conf[:, motion.index(parent)], conf[:, motion.index(child)])
        confidence[part] = np.where(ok, np.minimum(c, frame_conf), 0.0)
        lengths[part] = float(np.median(np.linalg.norm(seg[ok], axis=1))) if ok.any() else 0.0
    rotation = None
    if motion.has("hip_left") and motion.has("hip_right"):
        hip_line = _steady(motion, "hip_left", hip_sigma / dt) - _steady(motion, "hip_right", hip_sigma / dt)
        hips = np.einsum("tji,tj->ti", rot, hip_line)
        # the body frame turns with the shoulders, so a turn r to the left shows the hips at (sin r, cos r)
        hip_ok = np.isfinite(hips).all(1) & (np.hypot(hips[:, 0], hips[:, 1]) > 1e-6)
        hips = np.where(hip_ok[:, None], hips, np.array([[0.0, 1.0, 0.0]]))
        rotation = np.degrees(np.arctan2(hips[:, 0], hips[:, 1]))
        c = np.minimum(conf[:, motion.index("hip_left")], conf[:, motion.index("hip_right")])
        confidence["torso"] = np.where(hip_ok, np.minimum(c, frame_conf), 0.0)
    return PartTracks(times=motion.times.copy(), directions=directions, rotation_deg=rotation,
                      confidence=confidence, lengths=lengths)
