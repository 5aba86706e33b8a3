"""Every term's Jacobian and every constraint's rows against central finite differences, on every shipped robot.

As pink's test_jacobians.py: at random configurations inside the limits, J(q) dq must predict e(q + dq) - e(q - dq)
over 2, and a constraint's rows G must be minus the derivative of its values c(q) (G dq <= h linearises c >= 0).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from retarget.decode import (
    Configuration,
    FrameHalfSpace,
    Gaze,
    KeepCells,
    Posture,
    SegmentDirections,
    SelfCollision,
    TorsoYaw,
)
from retarget.notation import Direction, Level, Symbol
from retarget.robot import RobotModel, known_robots

STEP = 1e-6


@lru_cache(maxsize=None)
def robot(name: str) -> RobotModel:
    """Each robot loaded once."""
    return RobotModel.load(name)


def configurations(r: RobotModel, n: int = 3, seed: int = 5) -> list[np.ndarray]:
    """Random configurations well inside the limits (a central difference must not leave them)."""
    rng = np.random.default_rng(seed)
    span = r.limits.upper - r.limits.lower
    return [rng.uniform(r.limits.lower + 0.05 * span, r.limits.upper - 0.05 * span) for _ in range(n)]


def numeric_jacobian(r: RobotModel, value, q: np.ndarray) -> np.ndarray:
    """Central differences of value(Configuration) over the decoded joints."""
    cols = []
    for i in range(r.dof):
        e = np.zeros(r.dof)
        e[i] = STEP
        cols.append((value(Configuration(r, q + e)) - value(Configuration(r, q - e))) / (2 * STEP))
    return np.array(cols).T


def assert_term_jacobian(r: RobotModel, term, tol: float = 1e-6) -> None:
    """The term's analytic Jacobian equals the finite-difference one at every sampled configuration."""
    for q in configurations(r):
        analytic = term.jacobian(Configuration(r, q))
        numeric = numeric_jacobian(r, term.residual, q)
        assert analytic.shape == numeric.shape
        assert np.abs(analytic - numeric).max() < tol, (type(term).__name__, np.abs(analytic - numeric).max())


def hand_frame(r: RobotModel) -> str:
    """Name of the frame at the end of the robot's left (else right) forearm or hand."""
    part = next(p for p in ("left_hand", "left_forearm", "right_hand", "right_forearm") if p in r.part_frames)
    return r.model.frames[r.part_frames[part][1]].name


@pytest.mark.parametrize("name", known_robots())
def test_segment_directions_jacobian(name):
    r = robot(name)
    targets = {p: Symbol(Direction.LEFT_FORWARD, Level.HIGH).vector() for p in r.parts}
    assert_term_jacobian(r, SegmentDirections(r, targets))


@pytest.mark.parametrize("name", known_robots())
def test_posture_and_torso_yaw_jacobians(name):
    r = robot(name)
    assert_term_jacobian(r, Posture(r, weight=0.5))
    if r.torso_yaw is not None:
        assert_term_jacobian(r, TorsoYaw(r, 0.3))


@pytest.mark.parametrize("name", known_robots())
def test_gaze_jacobian_at_a_point_and_at_a_moving_frame(name):
    r = robot(name)
    eye = {} if "head" in r.part_frames else {"eye": r.body_frame_name, "axis": r.body_axes[:, 0]}
    assert_term_jacobian(r, Gaze(r, np.array([1.5, 0.4, 1.2]), **eye))
    assert_term_jacobian(r, Gaze(r, hand_frame(r), pull_target=True, **eye))
    # looking without pulling: the Jacobian of the same gaze at the target held where it is
    follow = Gaze(r, hand_frame(r), **eye)
    for q in configurations(r):
        held = Gaze(r, Configuration(r, q).position(follow.target_frame).copy(), **eye)
        assert np.allclose(follow.residual(Configuration(r, q)), held.residual(Configuration(r, q)))
        assert np.abs(follow.jacobian(Configuration(r, q)) - numeric_jacobian(r, held.residual, q)).max() < 1e-6


@pytest.mark.parametrize("name", known_robots())
def test_keep_cells_rows_are_the_derivative_of_the_half_spaces(name):
    r = robot(name)
    cells = {p: Symbol(Direction.RIGHT_FORWARD, Level.MIDDLE) for p in r.parts}
    keep = KeepCells(r, cells)
    for q in configurations(r):
        G, h = keep.rows(Configuration(r, q))
        assert np.allclose(h, keep.values(Configuration(r, q)))
        assert np.abs(G + numeric_jacobian(r, keep.values, q)).max() < 1e-6


@pytest.mark.parametrize("name", known_robots())
def test_frame_half_space_rows_in_the_world_and_relative_to_the_chest(name):
    r = robot(name)
    for plane in (FrameHalfSpace(r, hand_frame(r), (0.0, 0.0, 1.0), -5.0, activation=10.0),
                  FrameHalfSpace(r, hand_frame(r), r.body_axes[:, 0], 0.1, relative_to=r.body_frame_name,
                                 activation=10.0)):
        for q in configurations(r):
            G, h = plane.rows(Configuration(r, q))
            assert np.isclose(h[0], plane.value(Configuration(r, q)))
            numeric = numeric_jacobian(r, lambda c: np.array([plane.value(c)]), q)
            assert np.abs(G + numeric).max() < 1e-6


@pytest.mark.parametrize("name", [n for n in known_robots() if robot(n).collision_model is not None])
def test_self_collision_rows_predict_distance_changes(name):
    """Near some pair (within activation, apart), the rows' -G dq is the first-order change of its distance."""
    r = robot(name)
    col = SelfCollision(r, activation=0.05)
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(400):
        q = rng.uniform(r.limits.lower, r.limits.upper)
        near = {k: d for k, d in col.distances(r.full_q(q), col.activation).items() if 0.005 < d < col.activation}
        if not near:
            continue
        rows = col.rows(Configuration(r, q))
        order = sorted(k for k, d in col.distances(r.full_q(q), col.activation).items() if d < col.activation)
        G = rows[0]
        dq = rng.normal(size=r.dof) * 1e-4
        after = col.distances(r.full_q(q + dq), col.activation + 0.01)
        for k in near:
            assert abs((after[k] - near[k]) - (-G[order.index(k)] @ dq)) < 2e-6, (name, k)
        checked += 1
        if checked == 3:
            break
    assert checked, f"no configuration of {name} with a pair near but apart"
