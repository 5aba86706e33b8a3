"""The scripts in examples/ run as a new user would run them, and produce what they promise."""

import subprocess
import sys
from pathlib import Path

from retarget.io.trajectory import read_trajectory
from retarget.robot import RobotModel

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script: str, *args: str) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_quickstart_writes_a_score_and_a_trajectory_within_limits(shared_data, tmp_path):
    capture = shared_data / "labanotationsuite" / "kinect" / "Ges01_wavehand.csv"
    out = run("quickstart.py", str(capture), str(tmp_path))
    assert "right_upper_arm" in out and "samples" in out
    assert (tmp_path / "wave.score.json").is_file()
    trajectory = read_trajectory(tmp_path / "wave.g1.csv")
    limits = RobotModel.load("g1").limits
    assert trajectory.joint_names == limits.names
    assert (trajectory.q >= limits.lower - 1e-9).all() and (trajectory.q <= limits.upper + 1e-9).all()


def test_custom_robot_example_decodes_on_a_robot_without_a_toml():
    out = run("custom_robot.py")
    assert "pr2" in out and "same cell" in out


def test_custom_term_example_shows_a_gaze_and_a_half_space_changing_the_decode(shared_data):
    out = run("custom_term.py", str(shared_data / "labanotationsuite" / "library" / "deictic_you_l.json"))
    gaze, plane = out.split("\n\n")
    rows = [line.split() for line in gaze.splitlines()[2:]]
    assert any(abs(float(r[4])) > 10.0 for r in rows)           # the waist turns toward the left hand
    assert all(abs(float(r[3])) < 0.5 for r in rows)            # without the term it does not
    rows = [line.split() for line in plane.splitlines()[2:]]
    assert all(float(r[2]) >= 19.99 for r in rows)              # the hand is kept 20 cm in front
    assert any(float(r[1]) < 19.0 for r in rows)                # which the plain decode was not
