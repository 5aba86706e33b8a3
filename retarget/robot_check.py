"""Check a robot TOML for what a user can get wrong, and show what the robot can perform.

    report = check_robot("robots/alex.toml")      # or a RobotModel
    print(report.text()); report.raise_errors()   # InputError (exit 2) for a wrong side or a backwards frame

Why these checks: a swapped left/right mapping or a backwards body frame still decodes every state "in cell" (the
decoder only sees its own frames) and performs every gesture mirrored or backwards, so the geometry at rest is
tested against what the names promise:
- up: the body frame's forward x left must point up in the world at rest (else forward or left is flipped);
- sides: the left parts' frames lie on +left of the right parts' (one arm: on its side of the body frame);
- forward: the head's gaze at rest looks forward, not backward (where the robot has a head);
- segment lengths: no zero-length segment, upper arm and forearm within a factor 3 of each other;
- gaze level: the head's gaze at rest within the middle level (a tilted gaze frame fails nod gestures);
- collision: the rest pose touches nothing (the decoder starts there).
Then coverage: for each arm and the head, the cells (of notation's 26) and the upper-arm x forearm cell pairs
reached clear of the body, from a few thousand uniform joint samples (batched kinematics, retarget.kinematics);
and what a score's parts map to (parts the score lacks are tied to their neighbour, retarget.tasks.NEIGHBOUR).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InputError
from .kinematics import segment_vectors
from .notation import CELL_CENTRES, N_CELLS, PARTS, ROTATION_PARTS, Score, cell_ids, symbols_from_vectors
from .robot import RobotModel
from .tasks import NEIGHBOUR

SIDES = ("left", "right")
ARM_SEGMENTS = ("upper_arm", "forearm", "hand")
MIDDLE_DEG = 22.5   # the middle level's half-height: a gaze beyond it at rest is not level


@dataclass
class Finding:
    """One check's outcome: level 'ok', 'warning' or 'error' (an error is what `robots check` exits 2 on)."""

    check: str
    level: str
    message: str


@dataclass
class Coverage:
    """Cells reached clear of the body: part -> sorted cell ids; side -> number of (upper arm, forearm) pairs."""

    samples: int
    cells: dict[str, list[int]] = field(default_factory=dict)
    pairs: dict[str, int] = field(default_factory=dict)


@dataclass
class CheckReport:
    """What `retarget robots check` prints: the findings, the coverage and the part map."""

    robot: RobotModel
    findings: list[Finding]
    coverage: Coverage
    mapping: list[tuple[str, str]]

    @property
    def errors(self) -> list[Finding]:
        """The findings at level error."""
        return [f for f in self.findings if f.level == "error"]

    def raise_errors(self) -> None:
        """An InputError naming the robot's TOML and the first error (one line), where there is one."""
        if self.errors:
            first = self.errors[0]
            more = f" (and {len(self.errors) - 1} more)" if len(self.errors) > 1 else ""
            raise InputError(first.message + more, path=self.robot.source, field=first.check)

    def text(self) -> str:
        """The report as text: findings, coverage table, part map."""
        r = self.robot
        lines = [f"{r.name}: {r.dof} joints, body frame {r.body_frame_name}, parts {', '.join(r.parts)}"]
        lines += [f"  {f.level:<7} {f.check:<10} {f.message}" for f in self.findings]
        cov = self.coverage
        lines.append(f"coverage ({cov.samples} samples per arm and head, clear of the body):")
        width = max([len(p) for p in cov.cells] + [14])
        for part, cells in cov.cells.items():
            missing = sorted(set(range(-2, N_CELLS - 2)) - set(cells))
            names = ", ".join(cell_name(c) for c in missing)
            lines.append(f"  {part:<{width}} {len(cells):>2}/{N_CELLS} cells"
                         + (f"; not reached: {names}" if missing else ""))
        for side, n in cov.pairs.items():
            lines.append(f"  {side + ' arm pairs':<{width}} {n:>3}/{N_CELLS ** 2} upper arm x forearm cell pairs")
        lines.append("score parts map to:")
        lines += [f"  {part:<{width}} {what}" for part, what in self.mapping]
        return "\n".join(lines)


def cell_name(cell: int) -> str:
    """'left_forward middle' for a cell id (see notation.cell_ids)."""
    s = symbols_from_vectors(CELL_CENTRES[cell + 2][None, :])[0]
    return f"{s.direction.value} {s.level.value}"


def _rest_positions(robot: RobotModel) -> dict[int, np.ndarray]:
    """Frame id -> position in the performer's body axes (origin at body_frame), at the rest pose."""
    pin.framesForwardKinematics(robot.model, robot.data, robot.q_rest_full)
    body = robot.data.oMf[robot.body_frame]
    rb = body.rotation @ robot.body_axes
    ids = {f for pair in robot.part_frames.values() for f in pair}
    return {f: rb.T @ (robot.data.oMf[f].translation - body.translation) for f in ids}


def _side_parts(robot: RobotModel, side: str) -> list[str]:
    """The robot's parts of one side."""
    return [f"{side}_{s}" for s in ARM_SEGMENTS if f"{side}_{s}" in robot.parts]


def check_geometry(robot: RobotModel) -> list[Finding]:
    """The rest-pose checks of the module docstring."""
    out = []
    up = robot.body_rotation(robot.q_rest_full)[:, 2]
    if up[2] < 0.7:
        out.append(Finding("up", "error", f"backwards frame: forward x left points {_updown(up)} at rest; "
                                          "forward or left is flipped"))
    else:
        out.append(Finding("up", "ok", "forward x left points up at rest"))
    pos = _rest_positions(robot)
    ys = {side: [pos[f][1] for p in _side_parts(robot, side) for f in robot.part_frames[p]] for side in SIDES}
    if ys["left"] and ys["right"]:
        yl, yr = float(np.mean(ys["left"])), float(np.mean(ys["right"]))
        if yl <= yr:
            out.append(Finding("sides", "error", f"wrong side: the left parts lie {yr - yl:.3f} m to the right of the "
                                                 "right parts at rest (left and right swapped, or left flipped)"))
        else:
            out.append(Finding("sides", "ok", f"left parts {yl - yr:.3f} m left of the right parts at rest"))
    else:
        side = "left" if ys["left"] else "right"
        y = pos[robot.part_frames[_side_parts(robot, side)[0]][0]][1] if ys[side] else 0.0
        if abs(y) < 0.02:
            out.append(Finding("sides", "ok", f"one arm ({side}) on the body's centre line: no side to check"))
        elif (y > 0) != (side == "left"):
            out.append(Finding("sides", "error", f"wrong side: the {side} arm's shoulder is {abs(y):.3f} m to the "
                                                 f"{'left' if y > 0 else 'right'} of the body frame at rest"))
        else:
            out.append(Finding("sides", "ok", f"the {side} arm is on the {side} at rest"))
    dirs = robot.segment_directions(robot.rest)
    if "head" in dirs:
        g = dirs["head"]
        elevation = math.degrees(math.asin(float(np.clip(g[2], -1, 1))))
        ahead = float(g[0])
        if ahead < -0.5:
            out.append(Finding("forward", "error", "backwards frame: the head's gaze points backward at rest "
                                                   "(forward is out of the back)"))
        elif abs(g[1]) > abs(g[0]) and abs(elevation) < 45:
            out.append(Finding("forward", "error", f"backwards frame: the head's gaze points to the "
                                                   f"{'left' if g[1] > 0 else 'right'} at rest, not forward"))
        else:
            out.append(Finding("forward", "ok", "the head's gaze is forward at rest"))
        if abs(elevation) > MIDDLE_DEG:
            out.append(Finding("gaze", "warning", f"the gaze is {abs(elevation):.0f} deg "
                                                  f"{'above' if elevation > 0 else 'below'} level at rest: nods decode "
                                                  "wrong; add a [frames] point in front of the face"))
        else:
            out.append(Finding("gaze", "ok", f"level at rest ({elevation:+.0f} deg)"))
    else:
        out.append(Finding("forward", "warning", "no head part: forward is not checked against a face"))
    out += _lengths(robot)
    return out


def _updown(v: np.ndarray) -> str:
    """'down' or 'sideways' for a vector that is not up."""
    return "down" if v[2] < -0.7 else "sideways"


def _lengths(robot: RobotModel) -> list[Finding]:
    """Segment lengths at rest: none near zero, upper arm and forearm within a factor of 3."""
    pin.framesForwardKinematics(robot.model, robot.data, robot.q_rest_full)
    length = {p: float(np.linalg.norm(robot.data.oMf[b].translation - robot.data.oMf[a].translation))
              for p, (a, b) in robot.part_frames.items()}
    out = []
    for part, n in length.items():
        if n < 0.005:
            out.append(Finding("lengths", "error", f"{part} is {1000 * n:.1f} mm long: its frames coincide"))
    for side in SIDES:
        up, fo = length.get(f"{side}_upper_arm"), length.get(f"{side}_forearm")
        if up and fo and not (1 / 3 <= fo / up <= 3):
            out.append(Finding("lengths", "warning", f"{side} forearm / upper arm = {fo / up:.2f}: check the elbow "
                                                     "and wrist frames"))
    if not out:
        out.append(Finding("lengths", "ok", ", ".join(f"{p} {100 * n:.0f} cm" for p, n in length.items())))
    return out


def _collider(robot: RobotModel):
    """The decoder's self-collision test for the robot, or None (no collision model, or coal cannot hull it)."""
    from .decode import SelfCollision   # the checker drives the decoder's own test, as decoding will

    if robot.collision_model is None:
        return None
    try:
        return SelfCollision(robot)
    except RuntimeError:
        return None


def coverage(robot: RobotModel, samples: int = 3000, seed: int = 0, collider=None) -> Coverage:
    """Cells each arm part and the head reach clear of the body, from uniform samples of their joints."""
    rng = np.random.default_rng(seed)
    cov = Coverage(samples)
    groups = [(side, _side_parts(robot, side)) for side in SIDES] + [("head", ["head"])]
    for group, parts in groups:
        parts = [p for p in parts if p in robot.parts]
        if not parts:
            continue
        moving = set().union(*(robot.joints_moving_from_chest(robot.part_frames[p][1]) for p in parts))
        idx = np.array([i for i, n in enumerate(robot.joint_names) if robot.model.getJointId(n) in moving], dtype=int)
        qs = np.tile(robot.rest, (samples, 1))
        if len(idx):
            qs[:, idx] = rng.uniform(robot.limits.lower[idx], robot.limits.upper[idx], size=(samples, len(idx)))
        vecs = segment_vectors(robot, qs, [robot.part_frames[p] for p in parts])
        clear = np.ones(samples, dtype=bool)
        if collider is not None:
            clear = np.array([not collider.collides(robot.full_q(q)) for q in qs])
        ids = cell_ids(vecs[clear].reshape(-1, 3)).reshape(-1, len(parts))
        for k, p in enumerate(parts):
            cov.cells[p] = sorted({int(c) for c in ids[:, k]})
        if group != "head" and len(parts) >= 2:
            cov.pairs[group] = len({(int(a), int(b)) for a, b in ids[:, :2]})
    return cov


def part_map(robot: RobotModel, score: Score | None = None) -> list[tuple[str, str]]:
    """(score part, what performs it) for every part: its robot frames, a tie to a neighbour, or nothing."""
    given = set(score.parts) if score is not None else set(PARTS)
    out = []
    for part in PARTS:
        if part in ROTATION_PARTS:
            what = f"joint {robot.torso_yaw}" if robot.torso_yaw else "not performed (no torso_yaw)"
        elif part in robot.parts:
            a, b = robot.parts[part]
            what = f"{a} -> {b}"
            if part not in given:
                tied = part
                while tied not in given and tied in NEIGHBOUR:
                    tied = NEIGHBOUR[tied]
                what += f" (the score has no {part}: tied to {tied})" if tied in given else " (held at rest)"
        else:
            what = "not performed (the robot has no such part)"
        if score is not None and part not in score.parts and part not in robot.parts:
            continue
        out.append((part, what))
    return out


def check_robot(robot: RobotModel | str | Path, *, samples: int = 3000, score: Score | None = None) -> CheckReport:
    """Load (frames that do not exist are an InputError listing near matches), check, and measure coverage."""
    model = robot if isinstance(robot, RobotModel) else RobotModel.load(robot)
    findings = check_geometry(model)
    collider = _collider(model)
    if collider is None:
        findings.append(Finding("collision", "warning", "no collision model: rest and coverage not checked for contact"))
    elif collider.collides(model.q_rest_full):
        findings.append(Finding("collision", "warning", "the rest pose touches itself: give a [rest] clear of the body"))
    else:
        findings.append(Finding("collision", "ok", "the rest pose is clear"))
    return CheckReport(model, findings, coverage(model, samples, collider=collider), part_map(model, score))


__all__ = ["CheckReport", "Coverage", "Finding", "cell_name", "check_geometry", "check_robot", "coverage", "part_map"]
