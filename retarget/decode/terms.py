"""Cost terms of the decoder: each a residual e(q), its Jacobian J(q) = de/dq and a weight w.

The solver minimises sum_i w_i |e_i(q)|^2 (see solver.py); a term evaluates both at a Configuration, and the
Jacobian is asked only where a step was accepted, so a term keeps what the two share in `config.cache`.
Jacobians are over the robot's decoded joints (robot.joint_names), the linear rows of Pinocchio's
LOCAL_WORLD_ALIGNED frame Jacobians J_f (d p_f = J_f dq) and their angular rows W_f (a frame's world angular
velocity w = W_f dq). tests/test_decode_terms.py checks every Jacobian against finite differences on every robot.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from functools import lru_cache

import numpy as np
import pinocchio as pin

from ..errors import RetargetError
from ..robot import RobotModel
from .configuration import LWA, Configuration, cross_matrix_rows

_EYE3 = np.eye(3)


class Term(ABC):
    """A residual e(q) with Jacobian J(q) = de/dq and a weight (the cost is weight * |e|^2)."""

    weight: float = 1.0

    @abstractmethod
    def residual(self, config: Configuration) -> np.ndarray:
        """e(q), a vector."""

    @abstractmethod
    def jacobian(self, config: Configuration) -> np.ndarray:
        """de/dq, [len(e), dof] over the decoded joints."""

    def linear(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, b) where the term is linear in q, e = A q - b (the solver then stacks it once per solve); else None."""
        return None

    def refresh(self, config: Configuration) -> None:
        """Called by the solver at the start and at every accepted iterate, before that iterate's residual and
        Jacobian: a term that follows something it must not move takes where that is now (a Gaze at a frame);
        the others have nothing to do."""


class SegmentDirections(Term):
    """Each named part's segment pointing along a target direction given in the performer's body frame.

    For a part with segment frames a -> b (p_a, p_b world positions), its target t (unit, body frame) and the
    body frame's world rotation R (columns forward, left, up; it turns with the torso where a decoded joint
    moves the chest):

        u = (p_b - p_a) / |p_b - p_a|,     e = u - R t
        de = (I - u u^T) / |p_b - p_a| (J_b - J_a) dq  +  (R t) x (W_body dq)

    (d(R t) = w x (R t), w the chest's angular velocity). The residual is a chord: |e| = 2 sin(angle / 2).
    All parts are evaluated together: one [P, F] matrix with -1 at a segment's start frame and +1 at its end
    takes the F frame positions (and Jacobians) to the P segment vectors in one product.
    """

    def __init__(self, robot: RobotModel, targets: Mapping[str, np.ndarray], weight: float = 1.0) -> None:
        unknown = [p for p in targets if p not in robot.part_frames]
        if unknown:
            raise RetargetError(f"{robot.name} has no part {', '.join(unknown)} (parts: {', '.join(robot.parts)})")
        self.robot = robot
        self.weight = weight
        self.parts = list(targets)
        self.frames, self.ends = _segment_layout(robot, tuple(self.parts))
        self.targets = _unit_rows([targets[p] for p in self.parts], self.parts)
        self.body_moves = _body_moves(robot)

    def _segments(self, config: Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u [P, 3] unit segment vectors, their lengths [P], world targets R t [P, 3]) at config, kept there."""
        got = config.cache.get(self)
        if got is None and not self.parts:
            got = config.cache[self] = (np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
        elif got is None:
            seg = self.ends @ config.positions(self.frames)
            length = np.sqrt(np.einsum("ij,ij->i", seg, seg))
            got = config.cache[self] = (seg / length[:, None], length, self.targets @ config.body_rotation.T)
        return got

    def residual(self, config: Configuration) -> np.ndarray:
        """Stacked u_i - R t_i."""
        u, _, world = config.cache.get(self) or self._segments(config)
        return (u - world).ravel()

    def jacobian(self, config: Configuration) -> np.ndarray:
        """Stacked (I - u u^T)/|s| (J_b - J_a) + [R t]x W_body."""
        u, length, world = self._segments(config)
        n = self.robot.dof
        if not self.parts:
            return np.zeros((0, n))
        lin = config.linear_jacobians(self.frames)
        proj = (_EYE3 - u[:, :, None] * u[:, None, :]) / length[:, None, None]
        ju = proj @ (self.ends @ lin.reshape(len(self.frames), -1)).reshape(len(self.parts), 3, n)
        if self.body_moves:
            ju += cross_matrix_rows(world) @ config.frame_jacobian(self.robot.body_frame)[3:]
        return ju.reshape(-1, n)


class Posture(Term):
    """Stay near a reference posture (default the robot's rest pose): e = q - q_ref, J = I.

    With a small weight it only decides what the other terms leave free (the elbow's swivel, a redundant wrist),
    and makes the Gauss-Newton Hessian positive definite."""

    def __init__(self, robot: RobotModel, q_ref: np.ndarray | None = None, weight: float = 1e-3) -> None:
        self.weight = weight
        self.q_ref = np.asarray(robot.rest if q_ref is None else q_ref, dtype=float)
        self._eye = np.eye(robot.dof)

    def residual(self, config: Configuration) -> np.ndarray:
        """q - q_ref."""
        return config.q - self.q_ref

    def jacobian(self, config: Configuration) -> np.ndarray:
        """The identity."""
        return self._eye

    def linear(self) -> tuple[np.ndarray, np.ndarray]:
        """A = I, b = q_ref."""
        return self._eye, self.q_ref


class TorsoYaw(Term):
    """Turn the torso yaw joint to the score's rotation: e = s (q_yaw - q_yaw,rest) - yaw, J = s on that joint.

    s = +-1 makes + a turn to the left whatever the joint's axis (see torso_yaw_sign); yaw in radians."""

    def __init__(self, robot: RobotModel, yaw: float, weight: float = 10.0) -> None:
        if robot.torso_yaw is None:
            raise RetargetError(f"{robot.name} has no torso yaw joint")
        self.weight = weight
        self.yaw = float(yaw)
        self.index = robot.joint_names.index(robot.torso_yaw)
        self.sign = torso_yaw_sign(robot)
        self.rest = float(robot.rest[self.index])
        self._row = np.zeros((1, robot.dof))
        self._row[0, self.index] = self.sign

    def residual(self, config: Configuration) -> np.ndarray:
        """s (q_yaw - rest) - yaw."""
        return np.array([self.sign * (config.q[self.index] - self.rest) - self.yaw])

    def jacobian(self, config: Configuration) -> np.ndarray:
        """s at the yaw joint's column."""
        return self._row

    def linear(self) -> tuple[np.ndarray, np.ndarray]:
        """A = s at the yaw joint, b = s rest + yaw."""
        return self._row, np.array([self.sign * self.rest + self.yaw])


class Gaze(Term):
    """Look at a point: a frame's viewing axis pointing at a target, a world point or another (moving) frame.

    With the eye frame's world rotation R_e, its axis a (in the eye frame), eye position p_e and target p_t:

        v = R_e a,     g = (p_t - p_e) / |p_t - p_e|,     e = v - g
        de = -[v]x W_e dq  -  (I - g g^T) / |p_t - p_e| (J_t - J_e) dq       (J_t = 0 for a fixed point)

    A target frame is looked at, not moved to be seen: by default the target is held where it is at the current
    iterate (`refresh`, each accepted step), so its motion is in neither the residual nor the Jacobian and the
    head follows the hand while the hand does what the score says (at convergence the eye looks at where the
    hand ended). `pull_target=True` keeps J_t, and both may move (e.g. to bring a held object into view).
    On a robot with a head part the eye is the part's start frame and the axis points to its end frame (the
    head part is the gaze: upright = forward/middle); elsewhere give `eye` (a frame name) and `axis`. Where the
    robot cannot turn the eye, the term still pulls what can (g1's waist yaw turns its head link)."""

    def __init__(self, robot: RobotModel, target: np.ndarray | str, *, eye: str | None = None,
                 axis: np.ndarray | None = None, weight: float = 1.0, pull_target: bool = False) -> None:
        self.robot = robot
        self.weight = weight
        self.pull_target = pull_target
        if eye is None:
            if "head" not in robot.part_frames:
                raise RetargetError(f"{robot.name} has no head part: give the gaze an eye frame and axis")
            self.eye, end = robot.part_frames["head"]
            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, robot.q_rest_full)
            rel = data.oMf[self.eye].actInv(data.oMf[end].translation)
            self.axis = rel / np.linalg.norm(rel)
        else:
            self.eye = robot.frame_id(eye, "eye frame")
            self.axis = _unit_vector(axis, "the gaze's axis (in the eye frame)")
        if isinstance(target, str):
            self.target_frame, self.point = robot.frame_id(target, "target frame"), None
        else:
            self.target_frame, self.point = None, _vector3(target, "the gaze's target point")

    def refresh(self, config: Configuration) -> None:
        """Hold a target frame where it is at this iterate (unless it is pulled), for the rest of the solve."""
        if self.target_frame is not None and not self.pull_target:
            config.state[self] = config.position(self.target_frame).copy()
            config.cache.pop(self, None)

    def _parts(self, config: Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """(v, g, |p_t - p_e|) at config, kept there."""
        got = config.cache.get(self)
        if got is None:
            if self.target_frame is None:
                target = self.point
            else:
                target = config.state.get(self)
                if target is None:
                    target = config.position(self.target_frame)
            d = target - config.position(self.eye)
            dist = float(np.linalg.norm(d))
            got = config.cache[self] = (config.rotation(self.eye) @ self.axis, d / dist, dist)
        return got

    def residual(self, config: Configuration) -> np.ndarray:
        """v - g."""
        v, g, _ = self._parts(config)
        return v - g

    def jacobian(self, config: Configuration) -> np.ndarray:
        """-[v]x W_e - (I - g g^T)/|d| (J_t - J_e), J_t = 0 unless the target frame is pulled (a held target
        frame does not move with q; before any refresh the Jacobian is that of the target held where it is)."""
        v, g, dist = self._parts(config)
        je = config.frame_jacobian(self.eye)
        pulled = self.target_frame is not None and self.pull_target
        rel = config.frame_jacobian(self.target_frame)[:3] - je[:3] if pulled else -je[:3]
        return -cross_matrix_rows(v[None, :])[0] @ je[3:] - (_EYE3 - np.outer(g, g)) / dist @ rel


def _vector3(value, what: str) -> np.ndarray:
    """Three finite numbers as a vector, or a RetargetError naming what they were for."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RetargetError(f"{what} must be three numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise RetargetError(f"{what} must be three finite numbers, got {value!r}")
    return v


def _unit_rows(values: list, parts: list[str]) -> np.ndarray:
    """[P, 3] unit rows of the parts' target directions (normalised), or a RetargetError naming the first bad one."""
    try:
        rows = np.array(values, dtype=float).reshape(len(parts), 3)
    except (TypeError, ValueError):
        rows = None
    squares = None if rows is None else np.einsum("ij,ij->i", rows, rows)
    if rows is None or not np.all((squares > 1e-18) & (squares < 1e300)):   # NaN fails both comparisons
        for part, value in zip(parts, values):
            _unit_vector(value, f"the target of {part}")
        raise RetargetError(f"the targets of {', '.join(parts)} must be three numbers each")
    return rows / np.sqrt(squares)[:, None]


def _unit_vector(value, what: str) -> np.ndarray:
    """A non-zero 3-vector, normalised."""
    v = _vector3(value, what)
    if np.linalg.norm(v) < 1e-9:
        raise RetargetError(f"{what} must not be zero")
    return v / np.linalg.norm(v)


@lru_cache(maxsize=256)
def _segment_layout(robot: RobotModel, parts: tuple[str, ...]) -> tuple[list[int], np.ndarray]:
    """The frames the parts' segments run between (sorted, each once) and the [P, F] matrix with -1 at a
    segment's start frame and +1 at its end (shared between solves: read-only)."""
    frames = sorted({f for p in parts for f in robot.part_frames[p]})
    where = {f: i for i, f in enumerate(frames)}
    ends = np.zeros((len(parts), len(frames)))
    for i, p in enumerate(parts):
        fa, fb = robot.part_frames[p]
        ends[i, where[fa]], ends[i, where[fb]] = -1.0, 1.0
    ends.flags.writeable = False
    return frames, ends


@lru_cache(maxsize=64)
def torso_yaw_sign(robot: RobotModel) -> float:
    """+1 where the torso yaw joint's positive rotation turns the chest to the left (about the body's up axis
    at rest), else -1."""
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, robot.q_rest_full)
    pin.updateFramePlacements(robot.model, data)
    jid = robot.model.getJointId(robot.torso_yaw)
    i = robot.joint_names.index(robot.torso_yaw)
    axis = pin.getJointJacobian(robot.model, data, jid, LWA)[3:, robot.idx_v[i]]
    up = (data.oMf[robot.body_frame].rotation @ robot.body_axes)[:, 2]
    return 1.0 if axis @ up >= 0 else -1.0


@lru_cache(maxsize=64)
def _body_moves(robot: RobotModel) -> bool:
    """Whether a decoded joint moves the chest frame (then targets turn with it and enter the Jacobian)."""
    support = set(robot.supporting_joints(robot.body_frame))
    return any(robot.model.getJointId(j) in support for j in robot.joint_names)
