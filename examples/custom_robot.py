"""Decode a score on a robot that robots/ does not ship: the PR2 from example-robot-data, set up in Python.

    python examples/custom_robot.py
"""

from __future__ import annotations

from retarget.decode import decode, error_table
from retarget.notation import Direction, Entry, Level, Score, Symbol
from retarget.robot import RobotModel


def pr2() -> RobotModel:
    """The PR2: chest = its torso lift link (x forward, y left); each arm's segments between joint frames."""
    parts = {}
    for side, s in (("left", "l"), ("right", "r")):
        parts[f"{side}_upper_arm"] = (f"{s}_upper_arm_link", f"{s}_elbow_flex_link")
        parts[f"{side}_forearm"] = (f"{s}_elbow_flex_link", f"{s}_wrist_flex_link")
        parts[f"{side}_hand"] = (f"{s}_wrist_flex_link", f"{s}_gripper_tool_frame")
    # joints=None: every one-DOF joint that moves a part relative to the chest (continuous rolls stay at rest)
    return RobotModel.from_urdf("example-robot-data:pr2_description/urdf/pr2.urdf", body_frame="torso_lift_link",
                                forward=(1.0, 0.0, 0.0), left=(0.0, 1.0, 0.0), parts=parts,
                                rest={"l_shoulder_lift_joint": 1.2, "r_shoulder_lift_joint": 1.2,
                                      "l_elbow_flex_joint": -0.3, "r_elbow_flex_joint": -0.3})


def greeting() -> Score:
    """A small score: the right arm rises to the side and waves its forearm; the left arm points forward."""
    s = Symbol
    right_upper = [s(Direction.PLACE, Level.LOW), s(Direction.RIGHT, Level.MIDDLE), s(Direction.RIGHT, Level.MIDDLE),
                   s(Direction.RIGHT, Level.MIDDLE)]
    right_fore = [s(Direction.PLACE, Level.LOW), s(Direction.RIGHT, Level.HIGH), s(Direction.RIGHT_FORWARD, Level.HIGH),
                  s(Direction.RIGHT, Level.HIGH)]
    left_upper = [s(Direction.PLACE, Level.LOW), s(Direction.PLACE, Level.LOW), s(Direction.FORWARD, Level.MIDDLE),
                  s(Direction.FORWARD, Level.MIDDLE)]
    left_fore = [s(Direction.PLACE, Level.LOW), s(Direction.PLACE, Level.LOW), s(Direction.FORWARD, Level.MIDDLE),
                 s(Direction.LEFT_FORWARD, Level.MIDDLE)]
    times = [0.5, 1.5, 2.2, 2.9]
    columns = {"right_upper_arm": right_upper, "right_forearm": right_fore,
               "left_upper_arm": left_upper, "left_forearm": left_fore}
    return Score(parts={part: [Entry(t - 0.5, t, sym) for t, sym in zip(times, states)]
                        for part, states in columns.items()})


def main() -> int:
    """Load, decode, print the per-key-pose and per-part errors."""
    robot = pr2()
    print(f"{robot.name}: {robot.dof} joints decoded: {', '.join(robot.joint_names)}")
    keyposes = decode(greeting(), robot)
    for t, parts in zip(keyposes.times, keyposes.parts):
        cells = ", ".join(f"{p} {'/'.join(i['achieved'])} ({i['error_deg']:.1f} deg)" for p, i in parts.items())
        print(f"t={t:.1f}s  {cells}")
    print(error_table(keyposes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
