"""KeyPoses: the decoder's output, joint configurations at the score's key times (io/keyposes.py reads and
writes it as KEYPOSES.json)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class KeyPoses:
    """Joint configurations at the score's key times.

    q: [K, n] radians over joint_names; parts[k]: part -> {"target": [dir, lvl], "achieved": [dir, lvl],
    "error_deg": float} for key pose k; converged[k]: whether its solve converged (False: the iteration limit
    ended it, the pose is the best found).
    """

    robot: str
    joint_names: list[str]
    times: np.ndarray
    q: np.ndarray
    parts: list[dict] = field(default_factory=list)
    converged: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.q = np.asarray(self.q, dtype=float).reshape(len(self.times), len(self.joint_names))
        if not self.parts:
            self.parts = [{} for _ in self.times]
        if not self.converged:
            self.converged = [True for _ in self.times]
        self.converged = [bool(c) for c in self.converged]
