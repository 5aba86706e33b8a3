"""Add your own terms and constraints to the decoder: a gaze and a half-space, on a library gesture, on Unitree G1.

    python examples/custom_term.py [GESTURE.json]

1. Gaze: the head looks at the moving left hand. G1 has no neck, so its head link turns only with the waist:
   the gaze term pulls the waist yaw against the score's torso rotation (TorsoYaw, weight 10).
2. FrameHalfSpace: the left hand stays at least 20 cm in front of the chest (normal = the chest's forward axis).
Each is passed to `decode(..., extra_terms=[...], extra_constraints=[...])`; the script prints, per key pose,
what changed against the plain decode.
"""

import logging
import sys
from pathlib import Path

import numpy as np

from retarget.decode import Configuration, FrameHalfSpace, Gaze, decode
from retarget.io import read_score
from retarget.notation import angle_deg
from retarget.robot import RobotModel

LIBRARY = Path(__file__).resolve().parents[2] / "shared/data/labanotationsuite/library"
gesture = Path(sys.argv[1]) if len(sys.argv) > 1 else LIBRARY / "deictic_you_l.json"
logging.basicConfig(level=logging.ERROR)   # g1 has no head: the score's head column is skipped (a warning)

robot = RobotModel.load("g1")
score = read_score(gesture)
plain = decode(score, robot)

# 1. the head link's forward axis (x) points at the left hand
gaze = Gaze(robot, "left_rubber_hand", eye="head_link", axis=(1.0, 0.0, 0.0), weight=5.0)
looking = decode(score, robot, extra_terms=[gaze])
yaw = robot.joint_names.index("waist_yaw_joint")
print(f"{gesture.stem} on g1 with a Gaze term (head_link looks at left_rubber_hand, weight 5):")
print(f"{'time s':>7} {'gaze off, deg: plain':>21} {'with gaze':>10} {'waist yaw, deg: plain':>22} {'with gaze':>10}")
for t, q0, q1 in zip(plain.times, plain.q, looking.q):
    off = [np.degrees(2 * np.arcsin(min(1.0, np.linalg.norm(gaze.residual(Configuration(robot, q))) / 2)))
           for q in (q0, q1)]
    print(f"{t:>7.2f} {off[0]:>21.1f} {off[1]:>10.1f} {np.degrees(q0[yaw]):>22.1f} {np.degrees(q1[yaw]):>10.1f}")

# 2. the left hand at least 20 cm in front of the chest
front = FrameHalfSpace(robot, "left_rubber_hand", (1.0, 0.0, 0.0), 0.20, relative_to="torso_link")
kept = decode(score, robot, extra_constraints=[front])
print(f"\n{gesture.stem} on g1 with a FrameHalfSpace (left hand >= 20 cm in front of torso_link):")
print(f"{'time s':>7} {'hand in front, cm: plain':>25} {'constrained':>12}  left forearm cell: plain -> constrained")
for k, (t, q0, q1) in enumerate(zip(plain.times, plain.q, kept.q)):
    before, after = (100 * (front.value(Configuration(robot, q)) + front.offset) for q in (q0, q1))
    cells = [pose.get("left_forearm", {}).get("achieved") for pose in (plain.parts[k], kept.parts[k])]
    moved = angle_deg(robot.segment_directions(q0)["left_forearm"], robot.segment_directions(q1)["left_forearm"])
    print(f"{t:>7.2f} {before:>25.1f} {after:>12.1f}  {'/'.join(cells[0] or ['-'])} -> {'/'.join(cells[1] or ['-'])}"
          f" (forearm turned {moved:.1f} deg)")
