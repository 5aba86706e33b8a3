"""RobotModel: a Pinocchio model from a URDF, the body-part mapping and the joint limits, from robots/*.toml."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class JointLimits:
    """Per-joint limits over a robot's movable joints, in that order (rad, rad/s, rad/s^2, rad/s^3)."""

    names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for key in ("lower", "upper", "velocity", "acceleration", "jerk"):
            value = np.asarray(getattr(self, key), dtype=float)
            if value.shape != (n,):
                raise ValueError(f"JointLimits.{key} must have {n} values, got shape {value.shape}")
            setattr(self, key, value)

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """q clipped into the position limits."""
        return np.clip(q, self.lower, self.upper)
