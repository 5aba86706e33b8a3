"""Table-lookup decoding as gestureBot and the MSRAbot do it: each cell gives fixed angles, then fixed servo formulas.

This is the baseline the QP decoder replaces. It follows microsoft/gestureBotDesignKit's code step by step:
  1. Controller/jointLaban.py turns each cell into a pair (theta, phi): for an arm, theta is the cell's polar
     angle from up (high 45, middle 90, low 135; place high 5 and place low 175 degrees) and phi its azimuth
     (forward 0, left 90, right -90 ...); for the head, theta is a nod (high -30, middle 0, low 30) and phi
     a turn (forward 0, left 90, right -90; no backward directions).
  2. gestureBot/gestureBot.py (MSRAbot/msrabot.py for lfo9) calculateServoTargets(): the upper-arm direction
     gives the shoulder pitch (atan2(x, z)) and roll (acos(y)) servos; the wrist, expressed in the elbow frame
     those imply, gives the upper-arm twist and the elbow bend. Where atan2 is undefined (arm straight out
     sideways) the last value is reused, and the right arm shares the left arm's memory, as in the source.
     MSRAbot has no twist servo: its twist is fixed (the 'static elbow', 0.25 rad), the bend is computed anyway.
  3. setServoTarget() / hardware.py: degrees wrapped into [-180, 180), clamped to the software limits, then
     to the servo's own range.
The result is each servo's angle from its centre, which is exactly the joint angle of robots/gesturebot and
robots/lfo9 (their URDFs are written in servo angles). Deviations from the kit, on purpose: every part is
evaluated at its current state at each key time (the decoder's targets; the kit interpolates parts that are
still moving), no intermediate samples, no tick quantisation, and not the kit's random dropping of a fifth of
the joints from each merged key frame (mergeKeyFrame's randint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from retarget.decode import KeyPoses, pose_report
from retarget.errors import RetargetError
from retarget.notation import Direction, Level, Score, Symbol
from retarget.robot import RobotModel

PI = math.pi
# jointLaban.py: arm cells -> (theta, phi) in degrees.
ARM_THETA = {Level.HIGH: 45.0, Level.MIDDLE: 90.0, Level.LOW: 135.0}
ARM_PLACE_THETA = {Level.HIGH: 5.0, Level.LOW: 175.0, Level.MIDDLE: 180.0}
AZIMUTH = {Direction.FORWARD: 0.0, Direction.RIGHT_FORWARD: -45.0, Direction.RIGHT: -90.0,
           Direction.RIGHT_BACKWARD: -135.0, Direction.BACKWARD: 180.0, Direction.LEFT_BACKWARD: 135.0,
           Direction.LEFT: 90.0, Direction.LEFT_FORWARD: 45.0}
HEAD_THETA = {Level.HIGH: -30.0, Level.MIDDLE: 0.0, Level.LOW: 30.0}
HEAD_PLACE_THETA = {Level.HIGH: 0.0, Level.LOW: 180.0, Level.MIDDLE: 0.0}
HEAD_AZIMUTH = {Direction.FORWARD: 0.0, Direction.RIGHT_FORWARD: -45.0, Direction.RIGHT: -90.0,
                Direction.LEFT: 90.0, Direction.LEFT_FORWARD: 45.0}
# jointLaban.py's starting state of each track: arms place low, head forward normal.
ARM_START = (math.radians(175.0), 0.0)
HEAD_START = (0.0, 0.0)
# Score parts feeding the kit's five tracks.
TRACKS = {"head": "head", "relbow": "right_upper_arm", "rwrist": "right_forearm",
          "lelbow": "left_upper_arm", "lwrist": "left_forearm"}


def arm_angles(symbol: Symbol) -> tuple[float, float]:
    """(theta, phi) in radians that jointLaban.py gives an arm cell."""
    if symbol.direction is Direction.PLACE:
        return math.radians(ARM_PLACE_THETA[symbol.level]), 0.0
    return math.radians(ARM_THETA[symbol.level]), math.radians(AZIMUTH[symbol.direction])


def head_angles(symbol: Symbol) -> tuple[float, float]:
    """(theta, phi) in radians that jointLaban.py gives a head cell (unknown directions turn to 0)."""
    if symbol.direction is Direction.PLACE:
        return math.radians(HEAD_PLACE_THETA[symbol.level]), 0.0
    return math.radians(HEAD_THETA[symbol.level]), math.radians(HEAD_AZIMUTH.get(symbol.direction, 0.0))


def _rot_x(a: float) -> np.ndarray:
    """three.js Matrix4.makeRotationX."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(a: float) -> np.ndarray:
    """three.js Matrix4.makeRotationZ."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _shoulder_vector(theta: float, phi: float) -> np.ndarray:
    """getSphericalCoordsShoulder: x forward, y left, z up."""
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


def _elbow_vector(theta: float, phi: float) -> np.ndarray:
    """getSphericalCoordsElbow: the same direction in the viewer's axes (x left, y up, z forward)."""
    return np.array([math.sin(theta) * math.sin(phi), math.cos(theta), math.sin(theta) * math.cos(phi)])


@dataclass
class _Memory:
    """The last atan2 value, reused where the vector lies on the y axis (getFromCartesianCoords' lastTheta)."""

    value: float = 0.0


def _spherical(v: np.ndarray, last: _Memory) -> tuple[float, float]:
    """getFromCartesianCoords: (theta = atan2(x, z), phi = acos(y / r))."""
    x, y, z = (float(c) for c in v)
    r = math.sqrt(x * x + y * y + z * z)
    if abs(x) < 1e-4 and abs(z) < 1e-4:
        theta = last.value
    else:
        theta = last.value = math.atan2(x, z)
    return theta, math.acos(max(-1.0, min(1.0, y / r)))


def _wrist_in_elbow(mat_t: np.ndarray, mat_p: np.ndarray, elbow: tuple[float, float],
                    wrist: tuple[float, float]) -> np.ndarray:
    """Elbow-to-wrist vector in the elbow frame that the shoulder angles imply (matIT applied to the wrist)."""
    mat_elbow = mat_t @ mat_p @ np.array([[1, 0, 0, 0], [0, 1, 0, -1.0], [0, 0, 1, 0], [0, 0, 0, 1]])
    w = _elbow_vector(*elbow) + _elbow_vector(*wrist)
    return (np.linalg.inv(mat_elbow) @ np.append(w, 1.0))[:3]


@dataclass
class TableRobot:
    """One robot's lookup: its servo formulas (radians, before the servo layer) and its final degree mapping."""

    name: str
    static_elbow: bool
    memory: dict[str, _Memory] = field(default_factory=lambda: {k: _Memory() for k in ("lelbow", "lwrist", "rwrist")})

    def servo_targets(self, frame: dict[str, tuple[float, float]]) -> dict[str, float]:
        """calculateServoTargets(): the kit's servo angles (radians) for one key frame of (theta, phi) tracks."""
        hd, le, lw, re, rw = (frame[k] for k in ("head", "lelbow", "lwrist", "relbow", "rwrist"))
        gb = not self.static_elbow
        out = {"head": hd[0], "neck": hd[1] if gb else -hd[1]}
        # left arm
        k_theta, k_phi = _spherical(_shoulder_vector(*le), self.memory["lelbow"])
        theta, phi = PI - k_theta, k_phi - PI / 2
        out["lshoulder"], out["larm"] = (-theta, -(phi + PI / 2)) if gb else (theta, phi)
        w_theta, w_phi = _spherical(_wrist_in_elbow(_rot_x(PI - theta), _rot_z(PI + phi), le, lw), self.memory["lwrist"])
        if gb:
            out["lelbow"], out["lhand"] = -w_theta + PI, -(PI - w_phi)
        else:
            out["lhand"] = w_phi - PI
        # right arm: the source reuses the left arm's shoulder memory here
        k_theta, k_phi = _spherical(_shoulder_vector(*re), self.memory["lelbow"])
        theta, phi = PI + k_theta, PI / 2 - k_phi
        out["rshoulder"], out["rarm"] = (-theta, phi + PI / 2) if gb else (theta, phi)
        w_theta, w_phi = _spherical(_wrist_in_elbow(_rot_x(theta), _rot_z(phi), re, rw), self.memory["rwrist"])
        if gb:
            out["relbow"], out["rhand"] = -w_theta, -(PI + w_phi)
        else:
            out["rhand"] = PI + w_phi
        return out


# gestureBot.py: servo key -> (URDF joint, software limits in degrees); hardware.py then clamps to +-150.
GESTUREBOT = {"head": ("head_pitch", -50, 60), "neck": ("head_yaw", -90, 90), "lshoulder": ("l_shoulder_pitch", -180, 180),
              "larm": ("l_shoulder_roll", -90, 90), "lelbow": ("l_upper_arm_twist", -180, 180),
              "lhand": ("l_elbow", -90, 90), "rshoulder": ("r_shoulder_pitch", -180, 180),
              "rarm": ("r_shoulder_roll", -90, 90), "relbow": ("r_upper_arm_twist", -180, 180),
              "rhand": ("r_elbow", -90, 90)}
# MSRAbot hardware.py: servo key -> (URDF joint, scale, offset in degrees, clamp or None): servo = scale * t + offset.
MSRABOT = {"head": ("head_pitch", 1, 0, None), "neck": ("head_yaw", 1, 0, 90), "lshoulder": ("l_shoulder_pitch", 1, 0, None),
           "larm": ("l_shoulder_roll", -1, -90, 90), "lhand": ("l_elbow", 1, 0, 90),
           "rshoulder": ("r_shoulder_pitch", 1, 0, None), "rarm": ("r_shoulder_roll", 1, 90, 90),
           "rhand": ("r_elbow", -1, 0, 90)}


def _wrap_deg(deg: float) -> float:
    """Degrees into [-180, 180) as setServoTarget's while loops do."""
    return (deg + 180.0) % 360.0 - 180.0


def servo_degrees(robot_name: str, servos: dict[str, float]) -> dict[str, float]:
    """The angle (degrees from centre) each servo is finally sent, keyed by URDF joint."""
    out = {}
    if robot_name == "gesturebot":
        for key, (joint, lo, hi) in GESTUREBOT.items():
            deg = min(max(_wrap_deg(math.degrees(servos[key])), lo), hi)
            deg %= 360.0  # hardware.py calculateServoGoal: into (-180, 180], then the XL-320's +-150
            deg = deg - 360.0 if deg > 180.0 else deg
            out[joint] = min(max(deg, -150.0), 150.0)
    else:
        for key, (joint, scale, offset, clamp) in MSRABOT.items():
            deg = scale * _wrap_deg(math.degrees(servos[key])) + offset
            out[joint] = deg if clamp is None else min(max(deg, -clamp), clamp)
    return out


class TableLookup:
    """The kit's cell -> servo-angle lookup on one robot (gesturebot or lfo9), keeping the kit's angle memory."""

    def __init__(self, robot: RobotModel) -> None:
        if robot.name not in ("gesturebot", "lfo9"):
            raise RetargetError(f"no lookup table for robot '{robot.name}' (only gesturebot and lfo9 have one)")
        self.robot = robot
        self.table = TableRobot(robot.name, static_elbow=robot.name == "lfo9")
        self.index = {j: i for i, j in enumerate(robot.joint_names)}

    def pose(self, cells: dict[str, Symbol]) -> np.ndarray:
        """q over the robot's joints for the current cell of each part (absent parts: the kit's start state)."""
        frame = {}
        for track, part in TRACKS.items():
            symbol = cells.get(part)
            if symbol is None:
                frame[track] = HEAD_START if track == "head" else ARM_START
            else:
                frame[track] = head_angles(symbol) if track == "head" else arm_angles(symbol)
        q = self.robot.rest.copy()
        for joint, deg in servo_degrees(self.robot.name, self.table.servo_targets(frame)).items():
            if joint in self.index:
                q[self.index[joint]] = math.radians(deg)
        return self.robot.limits.clamp(q)


def table_keyposes(score: Score, robot: RobotModel) -> KeyPoses:
    """Key poses of a score by the kit's lookup (gesturebot or lfo9), in the same form the QP decoder returns."""
    lookup = TableLookup(robot)
    times, poses, reports = [], [], []
    for t in score.times():
        cells = {part: e.symbol for part in TRACKS.values()
                 if (e := score.state_at(part, t)) is not None and e.symbol is not None}
        q = lookup.pose(cells)
        times.append(t)
        poses.append(q)
        reports.append(pose_report(robot, q, {p: c for p, c in cells.items() if p in robot.parts}))
    return KeyPoses(robot=robot.name, joint_names=list(robot.joint_names), times=np.array(times),
                    q=np.array(poses).reshape(len(times), robot.dof), parts=reports)


__all__ = ["table_keyposes", "TableLookup", "arm_angles", "head_angles", "servo_degrees", "TableRobot"]
