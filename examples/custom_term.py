"""Add your own terms and constraints to the decoder: gazes and a half-space, on a library gesture.

    python examples/custom_term.py [GESTURE.json]

1. Gaze at a point, on Unitree G1: the head faces a person standing 2 m away, 45 degrees to the left, at head
   height. G1 has no neck, so its head link turns only with the waist: the gaze pulls the waist yaw against the
   score's torso rotation (TorsoYaw, weight 10).
2. Gaze at a moving frame, on TALOS: the head (its part is the gaze) follows the left hand; the hand is looked
   at, not moved to be seen (it still does what the score says).
3. FrameHalfSpace, on G1: the left hand stays at least 20 cm in front of the chest.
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
logging.basicConfig(level=logging.ERROR)   # a robot without some part skips that column (a warning)
score = read_score(gesture)


def looking_off(robot: RobotModel, gaze: Gaze, q: np.ndarray) -> float:
    """Degrees between where the gaze's eye looks and where its target is, at q."""
    return float(np.degrees(2 * np.arcsin(min(1.0, np.linalg.norm(gaze.residual(Configuration(robot, q))) / 2))))


# 1. g1's head link (forward axis x) faces a point 2 m away, 45 degrees to the left, at head height
g1 = RobotModel.load("g1")
head = Configuration(g1, g1.rest).position(g1.frame_id("head_link"))
person = head + 2.0 * np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0])
face = Gaze(g1, person, eye="head_link", axis=(1.0, 0.0, 0.0), weight=5.0)
plain, looking = decode(score, g1), decode(score, g1, extra_terms=[face])
yaw = g1.joint_names.index("waist_yaw_joint")
print(f"1. {gesture.stem} on g1, head_link facing a person 2 m away 45 deg to the left (Gaze, weight 5):")
print(f"{'time s':>7} {'looking off, deg: plain':>24} {'with gaze':>10} {'waist yaw, deg: plain':>22} {'with gaze':>10}")
for t, q0, q1 in zip(plain.times, plain.q, looking.q):
    print(f"{t:>7.2f} {looking_off(g1, face, q0):>24.1f} {looking_off(g1, face, q1):>10.1f} "
          f"{np.degrees(q0[yaw]):>22.1f} {np.degrees(q1[yaw]):>10.1f}")

# 2. talos's head follows its left hand
talos = RobotModel.load("talos")
follow = Gaze(talos, "gripper_left_base_link", weight=5.0)
plain, looking = decode(score, talos), decode(score, talos, extra_terms=[follow])
print(f"\n2. {gesture.stem} on talos, the head following the left hand (Gaze at gripper_left_base_link, weight 5):")
print(f"{'time s':>7} {'looking off, deg: plain':>24} {'with gaze':>10}  left forearm cell: plain -> with gaze")
for k, (t, q0, q1) in enumerate(zip(plain.times, plain.q, looking.q)):
    cells = [pose.get("left_forearm", {}).get("achieved") for pose in (plain.parts[k], looking.parts[k])]
    print(f"{t:>7.2f} {looking_off(talos, follow, q0):>24.1f} {looking_off(talos, follow, q1):>10.1f}  "
          f"{'/'.join(cells[0] or ['-'])} -> {'/'.join(cells[1] or ['-'])}")

# 3. g1's left hand at least 20 cm in front of the chest
front = FrameHalfSpace(g1, "left_rubber_hand", (1.0, 0.0, 0.0), 0.20, relative_to="torso_link")
plain, kept = decode(score, g1), decode(score, g1, extra_constraints=[front])
print(f"\n3. {gesture.stem} on g1 with a FrameHalfSpace (left hand >= 20 cm in front of torso_link):")
print(f"{'time s':>7} {'hand in front, cm: plain':>25} {'constrained':>12}  left forearm cell: plain -> constrained")
for k, (t, q0, q1) in enumerate(zip(plain.times, plain.q, kept.q)):
    before, after = (100 * (front.value(Configuration(g1, q)) + front.offset) for q in (q0, q1))
    cells = [pose.get("left_forearm", {}).get("achieved") for pose in (plain.parts[k], kept.parts[k])]
    moved = angle_deg(g1.segment_directions(q0)["left_forearm"], g1.segment_directions(q1)["left_forearm"])
    print(f"{t:>7.2f} {before:>25.1f} {after:>12.1f}  {'/'.join(cells[0] or ['-'])} -> {'/'.join(cells[1] or ['-'])}"
          f" (forearm turned {moved:.1f} deg)")
