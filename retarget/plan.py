"""Trajectories between key poses: Ruckig (jerk-limited), linear and cubic baselines, the motion dictionary."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.atomic import atomic_open, atomic_write_text


@dataclass
class Trajectory:
    """Samples of a joint trajectory: times [N] s, q/dq/ddq [N, n] over joint_names (rad, rad/s, rad/s^2)."""

    joint_names: list[str]
    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray | None = None
    ddq: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.q = np.asarray(self.q, dtype=float)
        if self.dq is None:
            self.dq = np.gradient(self.q, self.times, axis=0) if len(self.times) > 1 else np.zeros_like(self.q)
        if self.ddq is None:
            self.ddq = np.gradient(self.dq, self.times, axis=0) if len(self.times) > 1 else np.zeros_like(self.q)
        self.dq = np.asarray(self.dq, dtype=float)
        self.ddq = np.asarray(self.ddq, dtype=float)

    def to_csv(self) -> str:
        """CSV text: header `time,<joint>...`, one row per sample, seconds and radians."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["time", *self.joint_names])
        for t, q in zip(self.times, self.q):
            writer.writerow([f"{t:.6f}", *(f"{v:.9g}" for v in q)])
        return out.getvalue()

    def save(self, path: str | Path) -> None:
        """Save as .csv (positions) or .npz (positions, velocities, accelerations), atomically."""
        path = Path(path)
        if path.suffix.lower() == ".npz":
            with atomic_open(path, "wb") as handle:
                np.savez_compressed(handle, joint_names=np.array(self.joint_names), times=self.times,
                                    q=self.q, dq=self.dq, ddq=self.ddq)
        else:
            atomic_write_text(path, self.to_csv())

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Load a trajectory CSV or .npz, with errors naming the file and line."""
        path = Path(path)
        if not path.is_file():
            raise InputError("no such file", path=path)
        if path.suffix.lower() == ".npz":
            try:
                with np.load(path, allow_pickle=False) as d:
                    return cls([str(n) for n in d["joint_names"]], d["times"], d["q"], d["dq"], d["ddq"])
            except (OSError, KeyError, ValueError) as exc:
                raise InputError(f"not a trajectory file ({exc})", path=path) from None
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
        if not rows or not rows[0] or rows[0][0] != "time" or len(rows[0]) < 2:
            raise InputError("expected a header 'time,<joint>,...'", path=path, line=1)
        names = rows[0][1:]
        values = []
        for number, row in enumerate(rows[1:], start=2):
            if len(row) != len(names) + 1:
                raise InputError(f"expected {len(names) + 1} fields, got {len(row)}", path=path, line=number)
            try:
                values.append([float(v) for v in row])
            except ValueError:
                raise InputError("non-numeric field", path=path, line=number) from None
        data = np.array(values, dtype=float).reshape(-1, len(names) + 1)
        if len(data) == 0:
            raise InputError("no samples", path=path)
        if not np.all(np.isfinite(data)):
            bad = int(np.argmax(~np.all(np.isfinite(data), axis=1))) + 2
            raise InputError("NaN or infinite value", path=path, line=bad)
        if np.any(np.diff(data[:, 0]) <= 0):
            bad = int(np.argmax(np.diff(data[:, 0]) <= 0)) + 3
            raise InputError("times must increase", path=path, line=bad)
        return cls(names, data[:, 0], data[:, 1:])
