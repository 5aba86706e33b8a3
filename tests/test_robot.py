"""RobotModel: every shipped TOML loads and maps its parts; bad names, frames and TOML give one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.cli import main
from retarget.errors import InputError, RetargetError
from retarget.notation import SEGMENTS
from retarget.robot import ROBOTS_DIR, RobotModel, example_robot_data_dir, known_robots

SHIPPED = ["g1", "talos", "romeo", "icub", "baxter", "so100"]


def test_shipped_robots_are_known():
    assert set(SHIPPED) <= set(known_robots())


@pytest.mark.parametrize("name", known_robots())
def test_every_toml_loads_and_maps_its_parts(name):
    robot = RobotModel.load(name)
    assert robot.name == name
    assert robot.parts and set(robot.parts) <= set(SEGMENTS)
    assert robot.dof == len(robot.joint_names) == len(robot.limits.names) > 0
    lim = robot.limits
    assert np.all(lim.lower < lim.upper)
    assert np.all(lim.velocity > 0) and np.all(lim.acceleration > 0) and np.all(lim.jerk > 0)
    assert np.all(robot.rest >= lim.lower) and np.all(robot.rest <= lim.upper)
    # every part is a real segment with a unit direction at rest
    dirs = robot.segment_directions(robot.rest)
    for part, v in dirs.items():
        assert np.isclose(np.linalg.norm(v), 1.0)
    # sub-vector <-> full configuration
    q = robot.limits.clamp(robot.rest + 0.1)
    full = robot.full_q(q)
    assert full.shape == (robot.model.nq,)
    assert np.allclose(robot.sub_q(full), q)


def test_body_frame_axes_and_collision_geometry():
    g1 = RobotModel.load("g1")
    assert g1.collision_model is not None and len(g1.collision_model.geometryObjects) > 10
    assert np.allclose(g1.body_axes, np.eye(3))
    assert g1.torso_yaw == "waist_yaw_joint"
    # TOML overrides: [limits.waist_yaw_joint] velocity, [defaults] acceleration; URDF position limits kept
    i = g1.joint_names.index("waist_yaw_joint")
    assert g1.limits.velocity[i] == 2.0
    assert np.all(g1.limits.acceleration == 40.0)
    assert np.isclose(g1.limits.upper[i], 2.618, atol=1e-3)
    # the icub chest frame is rotated: its z axis points to the robot's right
    icub = RobotModel.load("icub")
    assert np.allclose(icub.body_axes[:, 1], [0, 0, -1])
    up = icub.body_rotation(icub.q_rest_full)[:, 2]
    assert up[2] > 0.95


def test_so100_servo_map_is_parsed_once_onto_the_model():
    so100 = RobotModel.load("so100")
    servo_map = so100.servo_map
    assert servo_map.protocol == "feetech_sts" and servo_map.servos[0].model.name == "STS3215"
    assert servo_map.ids == [1, 2, 3, 4, 5]
    assert servo_map.joints == so100.joint_names
    assert RobotModel.load("g1").servo_map is None


def test_body_rotation_is_of_the_given_configuration_only():
    g1 = RobotModel.load("g1")
    at_rest = g1.body_rotation(g1.q_rest_full)
    turned = g1.rest.copy()
    turned[g1.joint_names.index("waist_yaw_joint")] = 0.5
    g1.segment_directions(turned)                  # leaves the turned pose's kinematics in the shared data
    assert np.allclose(g1.body_rotation(g1.q_rest_full), at_rest)
    forward = g1.body_rotation(g1.full_q(turned))[:, 0]
    assert np.isclose(np.arctan2(forward[1], forward[0]) - np.arctan2(at_rest[1, 0], at_rest[0, 0]), 0.5)


def test_example_robot_data_is_found():
    assert (example_robot_data_dir() / "g1_description").is_dir()


def test_from_urdf_on_a_robot_without_toml():
    robot = RobotModel.from_urdf("example-robot-data:panda_description/urdf/panda.urdf", body_frame="panda_link0",
                                 parts={"right_upper_arm": ("panda_link2", "panda_link4"),
                                        "right_forearm": ("panda_link4", "panda_link7")})
    assert robot.name == "panda"
    # joints default to those that move the parts relative to the chest
    assert robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]


def test_unknown_robot_name_lists_the_known_ones():
    with pytest.raises(RetargetError, match="unknown robot 'nope'.*g1"):
        RobotModel.load("nope")


def _toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bot.toml"
    path.write_text(text, encoding="utf-8")
    return path


BASE = '''urdf = "example-robot-data:so_arm_description/urdf/so100.urdf"
body_frame = "base"
[parts.right_upper_arm]
from = "upper_arm"
to = "lower_arm"
'''


def test_malformed_toml_names_the_line(tmp_path):
    path = _toml(tmp_path, "joints = [\n  'a',\n  oops\n]\n" + BASE)
    with pytest.raises(InputError, match=r"bot\.toml, line \d+: malformed TOML"):
        RobotModel.load(path)


@pytest.mark.parametrize("text, field", [
    (BASE.replace('body_frame = "base"\n', ""), "body_frame"),
    (BASE.replace('to = "lower_arm"', 'to = "no_such_link"'), "parts.right_upper_arm.to"),
    (BASE.replace("right_upper_arm", "right_tail"), "parts.right_tail"),
    ('joints = ["shoulder_pan", "no_such_joint"]\n' + BASE, "joints"),
    (BASE + '[limits.elbow_flex]\nspeed = 2.0\n', "limits.elbow_flex.speed"),
    (BASE + '[rest]\nno_such_joint = 0.1\n', "rest.no_such_joint"),
    (BASE.replace("so100.urdf", "missing.urdf"), "urdf"),
])
def test_bad_fields_are_named(tmp_path, text, field):
    with pytest.raises(InputError, match=f"bot\\.toml.*field '{field}'"):
        RobotModel.load(_toml(tmp_path, text))


def test_cli_robots_lists_every_robot(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in SHIPPED:
        assert name in out
    assert "right_upper_arm" in out


def test_cli_errors_are_one_line(tmp_path, capsys):
    score = tmp_path / "s.json"
    score.write_text('{"format": "retarget.score", "version": 1, "parts": {}, "meta": {}}', encoding="utf-8")
    assert main(["decode", str(score), "--robot", "nope", "-o", str(tmp_path / "k.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("retarget: error: unknown robot 'nope'") and "\n" not in err
    bad = _toml(tmp_path, BASE.replace('to = "lower_arm"', 'to = "nowhere"'))
    assert main(["decode", str(score), "--robot", str(bad), "-o", str(tmp_path / "k.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert "field 'parts.right_upper_arm.to'" in err and "\n" not in err
    assert not (tmp_path / "k.json").exists()


def test_robots_folder_is_found_relative_to_the_package():
    assert ROBOTS_DIR.is_dir() and (ROBOTS_DIR / "g1.toml").is_file()
