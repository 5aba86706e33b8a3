"""`retarget plan` and `retarget learn`: scores and key poses in, trajectory files out, one-line errors."""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pytest

from retarget.cli import main
from retarget.decode import KeyPoses
from retarget.dictionary import MotionDictionary
from retarget.io.keyposes import keyposes_json, write_keyposes
from retarget.io.trajectory import read_trajectory
from retarget.robot import RobotModel


@pytest.fixture(scope="module")
def g1() -> RobotModel:
    return RobotModel.load("g1")


def g1_keyposes(robot: RobotModel) -> KeyPoses:
    """Three key poses of g1 around its rest pose, inside its limits."""
    q = np.stack([robot.rest, robot.rest, robot.rest])
    q[1] = robot.limits.clamp(q[1] + 0.4)
    return KeyPoses(robot.name, list(robot.joint_names), [0.0, 1.0, 2.0], q)


def one_line_error(capsys, argv, *needles) -> None:
    """The command fails with status 2 and a single `retarget: error:` line naming what is wrong."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("retarget: error: "), err
    for needle in needles:
        assert needle in err[0]


def test_plan_keyposes_to_csv_and_npz(tmp_path, capsys, g1):
    keyposes = g1_keyposes(g1)
    write_keyposes(keyposes, tmp_path / "kp.json")
    out = tmp_path / "traj.csv"
    assert main(["plan", str(tmp_path / "kp.json"), "-o", str(out), "--rate", "50"]) == 0
    assert "samples at 50 Hz" in capsys.readouterr().out
    traj = read_trajectory(out)
    assert traj.joint_names == list(g1.joint_names)
    assert np.allclose(np.diff(traj.times), 0.02, atol=1e-6)
    assert np.allclose(traj.q[0], keyposes.q[0], atol=1e-8) and np.allclose(traj.q[-1], keyposes.q[-1], atol=1e-8)
    npz = tmp_path / "traj.npz"
    assert main(["plan", str(tmp_path / "kp.json"), "--robot", "g1", "--method", "cubic", "-o", str(npz)]) == 0
    assert read_trajectory(npz).q.shape[1] == g1.dof


def test_plan_reports_its_stretch_once_and_per_segment_only_with_verbose(tmp_path, capsys, caplog, shared_data):
    """hello on g1 takes longer than the score: one line says by how much and which joint's limit is the reason."""
    score = shared_data / "labanotationsuite" / "library" / "hello.json"
    out = tmp_path / "hello.csv"
    assert main(["plan", str(score), "--robot", "g1", "--pass-through", "-o", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    summary = next(line for line in printed if line.startswith("plan: "))
    found = re.match(r"plan: ([\d.]+) s score -> ([\d.]+) s trajectory, \+(\d+) %, limited by (\S+) "
                     r"(velocity|acceleration|jerk)", summary)
    assert found, summary
    score_s, traj_s, percent, joint = float(found[1]), float(found[2]), int(found[3]), found[4]
    assert traj_s > score_s and abs(percent - round(100 * (traj_s / score_s - 1))) <= 1
    assert joint in RobotModel.load("g1").joint_names
    assert not any("stretched from" in line for line in printed)
    with caplog.at_level(logging.INFO, logger="retarget.plan"):
        assert main(["-v", "plan", str(score), "--robot", "g1", "--pass-through", "-o", str(out)]) == 0
    assert any("stretched from" in rec.getMessage() for rec in caplog.records)


def test_learn_then_plan_with_dictionary(tmp_path, capsys, shared_data):
    captures = sorted((shared_data / "labanotationsuite" / "kinect").glob("*.csv"))
    book = tmp_path / "dict.sqlite"
    assert main(["learn", *map(str, captures[:2]), "--dict", str(book)]) == 0
    assert "transitions" in capsys.readouterr().out
    with MotionDictionary(book, readonly=True) as d:
        assert d.transitions()
    score = shared_data / "labanotationsuite" / "library" / "hello.json"
    assert main(["plan", str(score), "--robot", "g1", "--dict", str(book), "-o", str(tmp_path / "t.csv")]) == 0
    assert "shaped by the dictionary" in capsys.readouterr().out


def test_bad_inputs_give_one_line_errors(tmp_path, capsys, g1):
    keyposes = g1_keyposes(g1)
    data = json.loads(keyposes_json(keyposes))
    data["keyposes"][1]["q"][3] = float("nan")
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(data))
    one_line_error(capsys, ["plan", str(bad), "-o", str(tmp_path / "t.csv")], "nan.json")
    good = tmp_path / "kp.json"
    write_keyposes(keyposes, good)
    one_line_error(capsys, ["plan", str(good), "--robot", "no_such_robot", "-o", str(tmp_path / "t.csv")],
                   "no_such_robot")
    one_line_error(capsys, ["plan", str(good), "--robot", "so100", "-o", str(tmp_path / "t.csv")], "g1", "so100")
    one_line_error(capsys, ["plan", str(good), "-o", str(tmp_path / "t.txt")], "t.txt")
    one_line_error(capsys, ["plan", str(good), "--dict", str(tmp_path / "absent.sqlite"), "-o",
                            str(tmp_path / "t.csv")], "absent.sqlite")
    one_line_error(capsys, ["learn", str(tmp_path / "absent.csv"), "--dict", str(tmp_path / "d.sqlite")],
                   "absent.csv")
    assert not (tmp_path / "d.sqlite").exists()   # a bad capture leaves no dictionary behind
    assert not (tmp_path / "t.csv").exists()
