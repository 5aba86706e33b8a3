"""Constraints of the decoder: rows G dq <= h linearising c(q) >= 0 at an iterate, and a test of a trial step.

A constraint gives the QP of one step its rows (`rows`); where the linearisation alone cannot keep the promise
(a step is taken along the QP's direction and then shortened by the line search), `admits` refuses a trial
configuration that breaks it. Configuration limits are a box on the step (`bounds`), cheaper for the QP than rows.
Self-collision is in collision.py.
"""

from __future__ import annotations

from abc import ABC
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ..errors import RetargetError
from ..notation import Symbol, cell_halfspaces, in_cells
from ..robot import RobotModel
from .configuration import Configuration, cross_rows

if TYPE_CHECKING:
    from ..limits import JointLimits


class Constraint(ABC):
    """Rows G dq <= h at an iterate and/or a box on dq, and whether a trial configuration may be accepted."""

    def rows(self, config: Configuration) -> tuple[np.ndarray, np.ndarray] | None:
        """(G, h) with G dq <= h, linearised at config; None when nothing is active."""
        return None

    def bounds(self, config: Configuration) -> tuple[np.ndarray, np.ndarray] | None:
        """(lb, ub) with lb <= dq <= ub; None for none."""
        return None

    def admits(self, trial: Configuration, current: Configuration) -> bool:
        """Whether a step from `current` may end at `trial`."""
        return True

    def violation(self, config: Configuration) -> float:
        """How far config is outside what the constraint promises (0 inside). A constraint that says more than 0
        somewhere makes the solver restore feasibility first from there (accepting steps that reduce it even at a
        higher cost) and report an iterate it cannot bring inside as not converged. Constraints whose rows are a
        safety buffer around a promise that `admits` keeps (a collision margin, a cell's inset) leave it at 0."""
        return 0.0


class ConfigurationLimits(Constraint):
    """q_min <= q + dq <= q_max: the joints' position limits as a box on the step (the line search clips to it
    too, so every iterate is inside the limits)."""

    def __init__(self, limits: "JointLimits") -> None:
        self.lower = np.asarray(limits.lower, dtype=float)
        self.upper = np.asarray(limits.upper, dtype=float)

    def bounds(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """(q_min - q, q_max - q)."""
        return self.lower - config.q, self.upper - config.q

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q projected into the limits."""
        return np.minimum(np.maximum(q, self.lower), self.upper)


class KeepCells(Constraint):
    """Each named part's segment stays inside its Labanotation cell (inset by `inset_deg`).

    A cell is an intersection of half-spaces n_k . v >= c_k of the body-frame unit direction v = R^T u
    (notation.cell_halfspaces). With a = R n_k (world normal) and u the world unit segment vector:

        c(q) = a . u - c_k >= 0,     dc = a . du + (a x u) . w_body       (d(R^T u) = R^T (du + u x w))

    so G = -(a^T (I - u u^T)/|s| (J_b - J_a) + (a x u)^T W_body), h = a . u - c_k. A trial is admitted only
    if every kept part still bins into its cell."""

    def __init__(self, robot: RobotModel, cells: Mapping[str, Symbol], inset_deg: float = 1.0) -> None:
        unknown = [p for p in cells if p not in robot.part_frames]
        if unknown:
            raise RetargetError(f"{robot.name} has no part {', '.join(unknown)}")
        self.robot = robot
        self.parts = list(cells)
        self.cells = list(cells.values())
        self.halfspaces = [cell_halfspaces(s, inset_deg) for s in cells.values()]

    def rows(self, config: Configuration) -> tuple[np.ndarray, np.ndarray] | None:
        """The linearised half-spaces of every kept part."""
        if not self.parts:
            return None
        r = self.robot
        rb = config.body_rotation
        w_body = config.frame_jacobian(r.body_frame)[3:]
        G, h = [], []
        for part, (normals, offsets) in zip(self.parts, self.halfspaces):
            fa, fb = r.part_frames[part]
            seg = config.position(fb) - config.position(fa)
            length = float(np.linalg.norm(seg))
            u = seg / length
            du = (np.eye(3) - np.outer(u, u)) / length @ (config.frame_jacobian(fb)[:3] - config.frame_jacobian(fa)[:3])
            a = normals @ rb.T
            G.append(-(a @ du + cross_rows(a, np.broadcast_to(u, a.shape)) @ w_body))
            h.append(a @ u - offsets)
        return np.vstack(G), np.concatenate(h)

    def values(self, config: Configuration) -> np.ndarray:
        """c(q) of every half-space row, in the order of `rows` (>= 0 inside)."""
        rb = config.body_rotation
        dirs = config.body_directions(self.parts) @ rb.T
        return np.concatenate([normals @ rb.T @ u - offsets for u, (normals, offsets) in zip(dirs, self.halfspaces)])

    def admits(self, trial: Configuration, current: Configuration) -> bool:
        """Every kept part bins into its cell at the trial configuration."""
        return bool(np.all(in_cells(trial.body_directions(self.parts), self.cells)))


class FrameHalfSpace(Constraint):
    """Keep a frame's origin on one side of a plane: n . (p_f - p_r) >= offset.

    The plane's normal n and the reference point p_r belong to a reference frame r (its rotation R_r turns
    `normal`, given in r's coordinates, into the world: n = R_r normal); without one they are the world's
    (n = normal, p_r = 0: e.g. above a table top at height z0 is normal (0, 0, 1), offset z0). With d = p_f - p_r:

        c(q) = n . d - offset >= 0,     dc = n . (J_f - J_r) dq + (n x d) . W_r dq

    e.g. `FrameHalfSpace(robot, "left_rubber_hand", (1, 0, 0), 0.15, relative_to="torso_link")` keeps g1's left
    hand at least 15 cm in front of its chest. Rows are given only within `activation` of the plane; a trial
    that crosses the plane from the right side is refused."""

    def __init__(self, robot: RobotModel, frame: str, normal, offset: float, *, relative_to: str | None = None,
                 activation: float = 0.3) -> None:
        self.robot = robot
        self.frame = robot.frame_id(frame, "half-space frame")
        self.reference = None if relative_to is None else robot.frame_id(relative_to, "reference frame")
        n = np.asarray(normal, dtype=float).reshape(3)
        if np.linalg.norm(n) < 1e-9:
            raise RetargetError("the half-space needs a non-zero normal")
        self.normal = n / np.linalg.norm(n)
        self.offset = float(offset)
        self.activation = activation

    def _geometry(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """(world normal n, d = p_f - p_r) at config."""
        if self.reference is None:
            return self.normal, config.position(self.frame).copy()
        return config.rotation(self.reference) @ self.normal, config.position(self.frame) - config.position(self.reference)

    def value(self, config: Configuration) -> float:
        """c(q): signed distance to the plane beyond the offset (>= 0 on the allowed side)."""
        n, d = self._geometry(config)
        return float(n @ d - self.offset)

    def rows(self, config: Configuration) -> tuple[np.ndarray, np.ndarray] | None:
        """-dc/dq dq <= c, where the frame is within `activation` of the plane."""
        n, d = self._geometry(config)
        c = float(n @ d - self.offset)
        if c > self.activation:
            return None
        grad = n @ config.frame_jacobian(self.frame)[:3]
        if self.reference is not None:
            jr = config.frame_jacobian(self.reference)
            grad = grad - n @ jr[:3] + np.cross(n, d) @ jr[3:]
        return -grad[None, :], np.array([c])

    def admits(self, trial: Configuration, current: Configuration) -> bool:
        """No step from the allowed side to the other; from outside, no step further out."""
        before = self.value(current)
        return self.value(trial) >= min(0.0, before - 1e-9)

    def violation(self, config: Configuration) -> float:
        """Metres on the wrong side of the plane."""
        return max(0.0, -self.value(config))
