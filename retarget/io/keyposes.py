"""KEYPOSES.json, the decoder's key poses as a file (the layout `retarget decode -o` writes):

    {"robot": "g1", "joint_names": [...],
     "keyposes": [{"time": 0.5, "q": [...radians...], "converged": true, "moving": ["right_forearm"],
                   "parts": {"left_forearm": {"target": ["left", "high"], "achieved": ["left", "high"],
                                              "error_deg": 1.2}, ...}}, ...]}

`robot_toml` ({"path": ..., "sha256": ...}) is there only for a robot loaded from a TOML other than a shipped
robots/<name>.toml: `retarget plan` then finds that file again (the hash tells whether it changed since).
`converged` is false for a key pose whose solve ended at the iteration limit; `moving` lists the parts between
two states at that time (the planner passes through such a pose). Files without them (written before they were
recorded) read as converged, and with nothing moving.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write_text, read_json
from ..poses import KeyPoses


def keyposes_json(keyposes: KeyPoses) -> str:
    """KEYPOSES.json text."""
    head = {"robot": keyposes.robot}
    if keyposes.robot_toml:
        head["robot_toml"] = {"path": str(keyposes.robot_toml["path"]), "sha256": str(keyposes.robot_toml["sha256"])}
    return json.dumps({
        **head, "joint_names": keyposes.joint_names,
        "keyposes": [{"time": float(t), "q": [float(v) for v in q], "converged": bool(c), "moving": list(m), "parts": p}
                     for t, q, p, c, m in zip(keyposes.times, keyposes.q, keyposes.parts, keyposes.converged,
                                              keyposes.moving)],
    }, indent=1)


def write_keyposes(keyposes: KeyPoses, path: str | Path) -> None:
    """Write KEYPOSES.json atomically."""
    atomic_write_text(path, keyposes_json(keyposes))


def read_keyposes(path: str | Path) -> KeyPoses:
    """Read KEYPOSES.json, with a clear error naming the field that is wrong."""
    data = read_json(path)
    try:
        names = [str(n) for n in data["joint_names"]]
        poses = data["keyposes"]
        times = [float(p["time"]) for p in poses]
        q = [[float(v) for v in p["q"]] for p in poses]
        parts = [dict(p.get("parts", {})) for p in poses]
        converged = [p.get("converged", True) for p in poses]
        moving = [p.get("moving", []) for p in poses]
        robot = str(data["robot"])
        toml = data.get("robot_toml")
        if toml is not None:
            toml = {"path": str(toml["path"]), "sha256": str(toml["sha256"])}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"not a key-poses file (bad or missing {exc})", path=path) from None
    if any(len(row) != len(names) for row in q):
        raise InputError(f"every q must have {len(names)} values", path=path, field="keyposes.q")
    if not all(isinstance(c, bool) for c in converged):
        raise InputError("must be true or false", path=path, field="keyposes.converged")
    if not all(isinstance(m, list) and all(isinstance(p, str) for p in m) for m in moving):
        raise InputError("must be a list of part names", path=path, field="keyposes.moving")
    if not np.all(np.isfinite(q)) or np.any(np.diff(times) < 0):
        raise InputError("q must be finite and times increasing", path=path, field="keyposes")
    return KeyPoses(robot=robot, joint_names=names, times=np.array(times), q=np.array(q).reshape(len(times), len(names)),
                    parts=parts, converged=converged, moving=moving, robot_toml=toml)
