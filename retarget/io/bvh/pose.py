"""Forward kinematics of BVH channels: joint positions over all frames, vectorised over time.

Every joint j has a local transform in its parent's frame, per frame t:

    rotation    R_j = R_c1 @ R_c2 @ R_c3   for the joint's rotation channels c1, c2, c3 in CHANNELS order
                (intrinsic Euler angles in degrees: 'Zrotation Xrotation Yrotation' is R_z @ R_x @ R_y, a turn
                about Z, then about the turned X, then the twice-turned Y; equally, applied to a vector, first
                about Y, then X, then Z of the parent's fixed axes), the identity where it has none;
    translation t_j = OFFSET_j, with any X/Y/Zposition channel replacing that component (a root's
                position channels are absolute; a joint's OFFSET is its origin at rest).

World transforms compose down the tree from the root:

    R_world(j) = R_world(parent) @ R_j,     p_world(j) = p_world(parent) + R_world(parent) @ t_j

so a joint's own rotation moves its children, not itself. Rotations are kept as unit quaternions
(w, x, y, z), each an array over frames, and composed with the Hamilton product (q_a * q_b is the
matrix A @ B). Positions are in file units; `rig` picks the metres per unit. The rest pose (all channels
zero) is the sum of OFFSETs along the chain.

`up_axis` reads the capture's up axis off the spine's mean direction, since BVH files say nothing of it.
"""

from __future__ import annotations

import numpy as np

from .parse import Skeleton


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


def up_axis(spine_base: np.ndarray, spine_top: np.ndarray) -> tuple[str, int]:
    """(axis, sign) of the mean spine direction over all frames: the capture's up axis."""
    v = spine_top - spine_base
    mean = (v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)).mean(axis=0)
    k = int(np.argmax(np.abs(mean)))
    return "xyz"[k], int(np.sign(mean[k]) or 1)
