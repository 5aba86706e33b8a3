"""The decoder: a QP on the robot's Pinocchio model turns a Score's states into key poses."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.atomic import atomic_write_text


@dataclass
class KeyPoses:
    """Joint configurations at the score's key times.

    q: [K, n] radians over joint_names; parts[k]: part -> {"target": [dir, lvl], "achieved": [dir, lvl],
    "error_deg": float} for key pose k (the KEYPOSES.json layout of the CLI).
    """

    robot: str
    joint_names: list[str]
    times: np.ndarray
    q: np.ndarray
    parts: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.q = np.asarray(self.q, dtype=float).reshape(len(self.times), len(self.joint_names))
        if not self.parts:
            self.parts = [{} for _ in self.times]

    def to_json(self) -> str:
        """KEYPOSES.json text."""
        return json.dumps({
            "robot": self.robot, "joint_names": self.joint_names,
            "keyposes": [{"time": float(t), "q": [float(v) for v in q], "parts": p}
                         for t, q, p in zip(self.times, self.q, self.parts)],
        }, indent=1)

    def save(self, path: str | Path) -> None:
        """Write KEYPOSES.json atomically."""
        atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> "KeyPoses":
        """Read KEYPOSES.json, with a clear error naming the field that is wrong."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("no such file", path=path) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"not valid JSON ({exc.msg})", path=path, line=exc.lineno) from None
        try:
            names = [str(n) for n in data["joint_names"]]
            poses = data["keyposes"]
            times = [float(p["time"]) for p in poses]
            q = [[float(v) for v in p["q"]] for p in poses]
            parts = [dict(p.get("parts", {})) for p in poses]
            robot = str(data["robot"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"not a key-poses file (bad or missing {exc})", path=path) from None
        if any(len(row) != len(names) for row in q):
            raise InputError(f"every q must have {len(names)} values", path=path, field="keyposes.q")
        if not np.all(np.isfinite(q)) or np.any(np.diff(times) < 0):
            raise InputError("q must be finite and times increasing", path=path, field="keyposes")
        return cls(robot=robot, joint_names=names, times=np.array(times), q=np.array(q), parts=parts)
