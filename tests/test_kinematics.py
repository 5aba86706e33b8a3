"""Batched forward kinematics agrees with Pinocchio's, configuration by configuration."""

from __future__ import annotations

import numpy as np
import pytest

from retarget import kinematics
from retarget.robot import RobotModel, known_robots


def pinocchio_directions(robot: RobotModel, qs: np.ndarray) -> np.ndarray:
    """[N, P, 3] unit body-frame segment directions from RobotModel.segment_directions (Pinocchio, one by one)."""
    return np.array([[robot.segment_directions(q)[p] for p in robot.part_frames] for q in qs])


@pytest.mark.parametrize("name", known_robots())
def test_batched_segment_vectors_match_pinocchio(name):
    robot = RobotModel.load(name)
    rng = np.random.default_rng(7)
    qs = rng.uniform(robot.limits.lower, robot.limits.upper, size=(40, robot.dof))
    m = robot.model
    chain = {j for _, b in robot.part_frames.values() for j in m.supports[m.frames[b].parentJoint]}
    held = next(k for k, n in enumerate(robot.joint_names) if m.getJointId(n) in chain)
    qs[:, held] = qs[0, held]  # a joint on the chain, constant over the batch: the single-placement path
    got = kinematics.segment_vectors(robot, qs, list(robot.part_frames.values()))
    got /= np.linalg.norm(got, axis=2, keepdims=True)
    assert np.allclose(got, pinocchio_directions(robot, qs), atol=1e-12)


def test_other_joint_types_fall_back_to_pinocchio(monkeypatch):
    robot = RobotModel.load("lfo9")
    qs = np.random.default_rng(3).uniform(robot.limits.lower, robot.limits.upper, size=(5, robot.dof))
    monkeypatch.setattr(kinematics, "_axis", lambda joint: None)     # as for a prismatic or planar joint
    got = kinematics.segment_vectors(robot, qs, list(robot.part_frames.values()))
    got /= np.linalg.norm(got, axis=2, keepdims=True)
    assert np.allclose(got, pinocchio_directions(robot, qs), atol=1e-12)
