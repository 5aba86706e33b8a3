"""Forward kinematics of many configurations at once, for the decoder's sampled starts.

Pinocchio evaluates one configuration per call; sampling tens of thousands of arm configurations that way spends
most of its time in the Python loop. Where every moving joint is a plain revolute joint (all shipped robots), the
chain is composed here with NumPy over the whole batch: one rotation per joint and sample, the rest of the model
as the constant placements Pinocchio gives at the rest pose. Other joint types fall back to Pinocchio.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def _axis(joint) -> np.ndarray | None:
    """Unit axis of a one-DOF revolute joint in its own frame, or None for any other joint type."""
    name = joint.shortname()
    if name in _AXES:
        return np.array(_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    return None


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """[N, 3, 3] rotations about a unit axis: c I + s [a]x + (1 - c) a a^T, filled entry by entry (a few
    vector operations instead of products of [N, 3, 3] arrays)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    outer = np.outer(axis, axis)
    s, c = np.sin(angles), np.cos(angles)
    out = np.empty((len(angles), 3, 3))
    for i in range(3):
        for j in range(3):
            out[:, i, j] = (c + outer[i, j] * (1.0 - c) if i == j else k[i, j] * s + outer[i, j] * (1.0 - c))
    return out


def segment_vectors(robot, qs: np.ndarray, frame_pairs: list[tuple[int, int]]) -> np.ndarray:
    """[N, P, 3] vectors from frame a to frame b of each pair, in the performer's body frame, at each row of qs
    (configurations over robot.joint_names; the other joints at rest)."""
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    if len(qs) == 0:
        return np.empty((0, len(frame_pairs), 3))
    m, d = robot.model, robot.data
    wanted = [robot.body_frame] + [f for pair in frame_pairs for f in pair]
    chain = sorted({j for f in wanted for j in m.supports[m.frames[f].parentJoint]})
    moving = {m.getJointId(name): k for k, name in enumerate(robot.joint_names)}
    axes = {j: _axis(m.joints[j]) for j in chain if j in moving}
    if any(a is None for a in axes.values()):
        return _segment_vectors_one_by_one(robot, qs, frame_pairs)
    pin.forwardKinematics(m, d, robot.q_rest_full)
    n = len(qs)
    # placements stay single 3x3 / 3-vectors until a joint that varies over the batch makes them [N, ...]
    rot, pos = {0: np.eye(3)}, {0: np.zeros(3)}
    for j in (j for j in chain if j != 0):   # joint 0 is the universe
        parent = int(m.parents[j])
        if j in moving:
            place, angles = m.jointPlacements[j], qs[:, moving[j]]
            turn = _rotations(axes[j], angles[:1])[0] if np.all(angles == angles[0]) else _rotations(axes[j], angles)
            local_r, local_p = place.rotation @ turn, place.translation
        else:
            local_r, local_p = d.liMi[j].rotation, d.liMi[j].translation
        rot[j] = rot[parent] @ local_r
        pos[j] = pos[parent] + rot[parent] @ local_p

    def frame_position(f: int) -> np.ndarray:
        frame = m.frames[f]
        return np.broadcast_to(pos[frame.parentJoint] + rot[frame.parentJoint] @ frame.placement.translation, (n, 3))

    body = m.frames[robot.body_frame]
    body_r = np.broadcast_to(rot[body.parentJoint] @ body.placement.rotation @ robot.body_axes, (n, 3, 3))
    seg = np.stack([frame_position(b) - frame_position(a) for a, b in frame_pairs], axis=1)   # [N, P, 3] world
    return np.einsum("nji,npj->npi", body_r, seg)


def _segment_vectors_one_by_one(robot, qs: np.ndarray, frame_pairs: list[tuple[int, int]]) -> np.ndarray:
    """segment_vectors through Pinocchio, one configuration at a time."""
    m, d = robot.model, robot.data
    out = np.empty((len(qs), len(frame_pairs), 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(m, d, robot.full_q(q))
        rb = d.oMf[robot.body_frame].rotation @ robot.body_axes
        for k, (a, b) in enumerate(frame_pairs):
            out[i, k] = rb.T @ (d.oMf[b].translation - d.oMf[a].translation)
    return out
