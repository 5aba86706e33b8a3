"""The pipeline: inputs told by content, stages run in order as far as asked, the robot loaded only when needed
and its TOML read once, servo robots with and without a URDF."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import retarget.files
import retarget.servo.config
from retarget import pipeline
from retarget.cli import main
from retarget.decode import KeyPoses
from retarget.errors import InputError, RetargetError
from retarget.io import kinect_csv, motion_npz, write_score
from retarget.io.keyposes import write_keyposes
from retarget.io.trajectory import write_trajectory
from retarget.motion import Motion
from retarget.notation import Entry, Score, Symbol
from retarget.plan import Trajectory
from retarget.robot import RobotModel
from retarget.synth import synthesize

RIG = Path(__file__).parent / "data" / "servo_arm3.toml"


def small_score() -> Score:
    """The right arm out to the side and back down: two key poses, quick to decode."""
    return Score(parts={"right_upper_arm": [Entry(0.0, 0.2, Symbol("place", "low")),
                                            Entry(0.6, 1.0, Symbol("right", "middle"))]})


@pytest.fixture(scope="module")
def gesturebot() -> RobotModel:
    return RobotModel.load("gesturebot")


def counting(monkeypatch, function) -> list:
    """Count calls of a library function wherever a retarget module imported it by name."""
    calls = []

    def wrapper(*args, **kwargs):
        calls.append(args)
        return function(*args, **kwargs)

    for name, module in list(sys.modules.items()):
        if name.startswith("retarget") and getattr(module, function.__name__, None) is function:
            monkeypatch.setattr(module, function.__name__, wrapper)
    return calls


def test_inputs_are_told_by_extension_and_content(tmp_path, gesturebot):
    score = small_score()
    write_score(score, tmp_path / "s.json")
    motion = synthesize(score, seed=1)
    kinect_csv.write(motion, tmp_path / "capture.csv")
    motion_npz.write(motion, tmp_path / "capture.npz")
    traj = Trajectory(["a"], [0.0, 0.1], [[0.0], [0.1]])
    write_trajectory(traj, tmp_path / "t.csv")
    write_trajectory(traj, tmp_path / "t.npz")
    write_keyposes(KeyPoses("gesturebot", gesturebot.joint_names, [0.0], [gesturebot.rest]), tmp_path / "k.json")
    kinds = {name: type(pipeline.load_input(tmp_path / name)) for name in
             ("s.json", "capture.csv", "capture.npz", "t.csv", "t.npz", "k.json")}
    assert kinds == {"s.json": Score, "capture.csv": Motion, "capture.npz": Motion, "t.csv": Trajectory,
                     "t.npz": Trajectory, "k.json": KeyPoses}
    (tmp_path / "bad.csv").write_text("tim,a\n0,0\n")
    with pytest.raises(InputError, match="expected a header 'time"):   # neither: the trajectory reader says why
        pipeline.load_input(tmp_path / "bad.csv")


def test_run_goes_as_far_as_asked_and_keeps_every_stage(tmp_path, gesturebot):
    kinect_csv.write(synthesize(small_score(), seed=2), tmp_path / "capture.csv")
    observed = pipeline.run(tmp_path / "capture.csv", upto="score")
    assert observed.capture is not None and observed.score.parts.get("right_upper_arm")
    assert observed.keyposes is None and observed.robot is None        # no stage needed a robot
    stages = pipeline.run(observed.score, gesturebot, plan_options={"rate_hz": 50.0})
    assert stages.robot is gesturebot and stages.score is observed.score
    assert stages.keyposes.robot == "gesturebot" and stages.trajectory is stages.plan.trajectory
    assert np.allclose(np.diff(stages.trajectory.times), 0.02)
    assert stages.trajectory.joint_names == gesturebot.joint_names
    again = pipeline.run(stages.trajectory, upto="trajectory")         # already there: nothing to do
    assert again.trajectory is stages.trajectory and again.plan is None
    with pytest.raises(InputError, match="holds a trajectory, not something to turn into key poses"):
        pipeline.run(stages.trajectory, gesturebot, upto="keyposes")
    with pytest.raises(InputError, match="a robot .* is needed to decode a score"):
        pipeline.run(small_score())
    with pytest.raises(ValueError, match="unknown stage"):
        pipeline.run(small_score(), gesturebot, upto="servos")


def test_keyposes_plan_on_their_own_robot_and_are_refused_for_another(tmp_path, gesturebot):
    q = np.stack([gesturebot.rest, gesturebot.limits.clamp(gesturebot.rest + 0.2)])
    write_keyposes(KeyPoses("gesturebot", gesturebot.joint_names, [0.0, 1.0], q), tmp_path / "k.json")
    stages = pipeline.run(tmp_path / "k.json")                         # the robot named in the file
    assert stages.robot.name == "gesturebot" and stages.score is None
    assert np.allclose(stages.trajectory.q[-1], q[-1], atol=1e-8)
    with pytest.raises(InputError, match="key poses are for robot 'gesturebot', not 'lfo9'"):
        pipeline.run(tmp_path / "k.json", "lfo9")


def test_a_dictionary_needs_the_decoder_joints(tmp_path, gesturebot):
    keyposes = KeyPoses("gesturebot", gesturebot.joint_names[:2], [0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(InputError, match="decoder joints"):
        pipeline.to_trajectory(keyposes, gesturebot, dictionary=tmp_path / "absent.sqlite")


def test_servo_robots_with_and_without_a_urdf(gesturebot):
    rig = pipeline.load_servo_robot(RIG)
    assert rig.model is None and rig.servo_map.joints == ["shoulder", "elbow", "wrist"]
    assert rig.limits.names == rig.servo_map.joints and rig.source == RIG
    bot = pipeline.load_servo_robot("gesturebot", baud=57600)
    assert bot.model.name == "gesturebot" and bot.servo_map.baud == 57600 and len(bot.limits.names) == 12
    same = pipeline.load_servo_robot(gesturebot)
    assert same.model is gesturebot and same.servo_map is gesturebot.servo_map
    with pytest.raises(InputError, match="speaks dynamixel2, not feetech_sts"):
        pipeline.load_servo_robot("gesturebot", protocol="feetech_sts")
    with pytest.raises(InputError, match="no \\[servo\\] section") as info:
        pipeline.load_servo_robot("g1")
    assert info.value.field == "servo"


def test_a_bare_rig_plays_trajectories_only(tmp_path):
    write_score(small_score(), tmp_path / "s.json")
    rig = pipeline.load_servo_robot(RIG)
    with pytest.raises(RetargetError, match="field 'urdf': missing key"):
        pipeline.run(tmp_path / "s.json", rig.model if rig.model is not None else rig.source)


@pytest.mark.parametrize("given", ["score", "trajectory"])
def test_one_dry_run_reads_the_robot_toml_once(tmp_path, capsys, monkeypatch, given):
    """`retarget stream --dry-run` read the TOML three times and parsed [servo] three times; now once each."""
    if given == "score":
        source = tmp_path / "s.json"
        write_score(small_score(), source)
    else:
        source = tmp_path / "t.csv"
        write_trajectory(Trajectory(["head_yaw", "torso_yaw"], [0.0, 0.1, 0.2], np.zeros((3, 2))), source)
    reads = counting(monkeypatch, retarget.files.read_toml)
    parses = counting(monkeypatch, retarget.servo.config.parse_servo_map)
    assert main(["stream", str(source), "--robot", "gesturebot", "--dry-run"]) == 0
    assert "dry run: dynamixel2 at 1000000 baud, 12 servos" in capsys.readouterr().out
    assert len(reads) == 1 and len(parses) == 1
