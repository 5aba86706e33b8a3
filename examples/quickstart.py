"""Quick start: a real Kinect capture -> a Labanotation score -> key poses and a trajectory on Unitree G1."""

import sys
from pathlib import Path

from retarget.decode import decode, error_table
from retarget.io import read_capture, write_score
from retarget.io.trajectory import write_trajectory
from retarget.observe import encode
from retarget.plan import plan
from retarget.render.table import score_table
from retarget.robot import RobotModel

capture = Path(sys.argv[1] if len(sys.argv) > 1 else
               Path(__file__).resolve().parents[2] / "shared/data/labanotationsuite/kinect/Ges01_wavehand.csv")
out = Path(sys.argv[2] if len(sys.argv) > 2 else "quickstart_out")

motion = read_capture(capture)
score = encode(motion)                       # the paper's method: each body part's brief stops
write_score(score, out / "wave.score.json")
print(score_table(score))

robot = RobotModel.load("g1")
keyposes = decode(score, robot)              # one QP solve per key pose, within the joint limits
print(error_table(keyposes))
result = plan(keyposes, robot.limits)        # jerk-limited Ruckig segments timed like the person
write_trajectory(result.trajectory, out / "wave.g1.csv")
print(f"{len(result.trajectory.times)} samples, {len(result.stretches)} segments stretched by the limits")
