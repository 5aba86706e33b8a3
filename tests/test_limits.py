"""JointLimits: subsets, TOML tables, the one intersection with servo tick ranges, and where limits come from
(a robot model, a bare servo rig) without robot.py and servo/config.py importing each other."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from retarget.errors import InputError
from retarget.limits import DEFAULT_ACCELERATION, DEFAULT_JERK, DEFAULT_VELOCITY, JointLimits, from_tables
from retarget.robot import RobotModel
from retarget.servo.config import load_servo_map, parse_servo_map, servo_joint_limits

RIG = Path(__file__).parent / "data" / "servo_arm3.toml"


def limits(names=("a", "b", "c")) -> JointLimits:
    n = len(names)
    return JointLimits(list(names), -np.arange(1, n + 1.0), np.arange(1, n + 1.0), np.full(n, 2.0),
                       np.full(n, 8.0), np.full(n, 80.0))


def test_subset_reorders_and_names_every_missing_joint():
    sub = limits().subset(["c", "a"])
    assert sub.names == ["c", "a"] and list(sub.upper) == [3.0, 1.0] and list(sub.lower) == [-3.0, -1.0]
    with pytest.raises(InputError, match="no limits for joint\\(s\\) x, y"):
        limits().subset(["a", "x", "y"])


@pytest.mark.parametrize("key, value", [("velocity", 0.0), ("acceleration", -1.0), ("jerk", np.inf),
                                        ("velocity", np.nan)])
def test_motion_limits_must_be_positive_and_finite(key, value):
    values = {k: getattr(limits(["a"]), k) for k in ("lower", "upper", "velocity", "acceleration", "jerk")}
    values[key] = np.array([value])
    with pytest.raises(InputError, match=f"{key} limit of joint a") as info:
        JointLimits(["a"], **values)
    assert info.value.field == f"limits.{key}"


def test_lower_above_upper_and_wrong_shapes_are_refused():
    with pytest.raises(InputError, match="lower limit above upper limit"):
        JointLimits(["a"], [1.0], [0.0], [1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="2 values"):
        JointLimits(["a", "b"], [0.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0])


def test_joined_appends_other_joints_only():
    both = limits(["a"]).joined(limits(["b", "c"]))
    assert both.names == ["a", "b", "c"] and list(both.upper) == [1.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="both"):
        limits(["a"]).joined(limits(["a"]))


def test_tables_fill_defaults_then_overrides():
    base = {"lower": [-1.0, -1.0], "upper": [1.0, 1.0], "velocity": [np.nan, 5.0]}
    lim = from_tables(["a", "b"], base, {"acceleration": 20.0}, {"b": {"jerk": 300.0, "upper": 0.5}}, "bot.toml")
    assert list(lim.velocity) == [DEFAULT_VELOCITY, 5.0]          # NaN in the base: the built-in default
    assert list(lim.acceleration) == [20.0, 20.0]                 # [defaults]
    assert list(lim.jerk) == [DEFAULT_JERK, 300.0]                # [limits.b]
    assert list(lim.upper) == [1.0, 0.5]
    assert DEFAULT_ACCELERATION > 0


@pytest.mark.parametrize("defaults, tables, field, message", [
    ({"speed": 1.0}, {}, "defaults.speed", "expected velocity"),
    ({"jerk": 0}, {}, "defaults.jerk", "positive number"),
    ({}, {"z": {"upper": 1.0}}, "limits.z", "not one of the robot's joints"),
    ({}, {"a": 1.0}, "limits.a", "must be a table"),
    ({}, {"a": {"speed": 1.0}}, "limits.a.speed", "expected one of lower"),
    ({}, {"a": {"upper": True}}, "limits.a.upper", "finite number"),
    ({}, {"a": {"upper": float("nan")}}, "limits.a.upper", "finite number"),
    ({}, {"a": {"velocity": -2.0}}, "limits.a.velocity", "must be positive"),
    ({}, {"a": {"lower": 2.0}}, "limits.a", "lower limit above upper"),
    ([], {}, "defaults", "must be a table"),
])
def test_bad_table_values_name_their_field(defaults, tables, field, message):
    with pytest.raises(InputError, match=message) as info:
        from_tables(["a"], {"lower": [-1.0], "upper": [1.0]}, defaults, tables, "bot.toml")
    assert info.value.field == field and "bot.toml" in str(info.value)


def test_servo_ranges_narrow_positions_beyond_the_slack():
    servo_map = load_servo_map(RIG)                  # XL-320s: 1024 ticks over 300 degrees
    s = servo_map.servos[0]
    lo, hi = s.radian_range()
    tick = 1.0 / s.model.ticks_per_rad
    wide = JointLimits([s.joint], [lo - 0.4 * tick], [hi + 2 * tick], [1.0], [1.0], [1.0])
    exact = wide.within_servos(servo_map.servos)
    assert exact.lower[0] == lo and exact.upper[0] == hi
    tolerant = wide.within_servos(servo_map.servos, slack_ticks=0.5)
    assert tolerant.lower[0] == lo - 0.4 * tick and tolerant.upper[0] == hi   # within half a tick: kept
    assert wide.lower[0] == lo - 0.4 * tick                                     # a new object, not an edit
    outside = JointLimits([s.joint], [hi + 0.1], [hi + 0.2], [1.0], [1.0], [1.0])
    with pytest.raises(InputError, match=f"joint {s.joint}: its limits and servo {s.id}'s tick range do not overlap"):
        outside.within_servos(servo_map.servos, where=RIG)
    assert limits(["other"]).within_servos(servo_map.servos).lower[0] == -1.0  # a joint without a servo


def test_bare_rig_limits_come_from_its_ranges_and_tables():
    servo_map = load_servo_map(RIG)
    lim = servo_joint_limits(servo_map)
    assert lim.names == servo_map.joints
    for j, spec in enumerate(servo_map.servos):
        lo, hi = spec.radian_range()
        assert lo <= lim.lower[j] <= lim.upper[j] <= hi
    elbow = lim.names.index("elbow")
    assert lim.upper[elbow] == 1.2                   # [limits.elbow] upper, inside the tick range
    assert np.all(lim.velocity == 4.0) and np.all(lim.acceleration == 20.0) and np.all(lim.jerk == 400.0)


def test_a_bare_rig_table_for_an_unmapped_joint_is_named():
    servo = {"protocol": "dynamixel2", "model": "XL-320", "map": [{"id": 1, "joint": "a"}]}
    with pytest.raises(InputError, match="not one of the robot's joints") as info:
        servo_joint_limits(parse_servo_map({"servo": servo, "limits": {"b": {"upper": 1.0}}}, "rig.toml"))
    assert info.value.field == "limits.b"


def test_robot_limits_sit_inside_the_servo_ranges_to_half_a_tick():
    robot = RobotModel.load("gesturebot")
    assert robot.servo_map is not None and robot.servo_map.protocol == "dynamixel2"
    for s in robot.servo_map.servos:
        if s.joint in robot.joint_names:
            i = robot.joint_names.index(s.joint)
            lo, hi = s.radian_range()
            half = 0.5 / s.model.ticks_per_rad
            assert lo - half <= robot.limits.lower[i] <= robot.limits.upper[i] <= hi + half
    # the streamer's limits: the model's where it has the joint, inside the tick range exactly, in map order
    streamed = servo_joint_limits(robot.servo_map, robot.limits)
    assert streamed.names == robot.servo_map.joints
    for j, s in enumerate(robot.servo_map.servos):
        lo, hi = s.radian_range()
        assert lo <= streamed.lower[j] <= streamed.upper[j] <= hi
    hip = streamed.names.index("hip_pitch")        # not a decoder joint: servo range and [defaults]
    assert streamed.acceleration[hip] == 30.0 and streamed.velocity[hip] == DEFAULT_VELOCITY


def test_a_robot_whose_limits_miss_a_servo_range_names_the_servo(tmp_path):
    text = (Path(__file__).resolve().parents[1] / "robots" / "gesturebot.toml").read_text(encoding="utf-8")
    urdf = Path(__file__).resolve().parents[1] / "robots" / "gesturebot" / "gesturebot.urdf"
    text = text.replace('urdf = "gesturebot/gesturebot.urdf"', f'urdf = "{urdf}"')
    text = text.replace("[defaults]", "[limits.head_pitch]\nlower = 1.2\nupper = 1.3\n\n[defaults]", 1)
    path = tmp_path / "bot.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match="joint head_pitch: its limits and servo 1's tick range do not overlap"):
        RobotModel.load(path)


@pytest.mark.parametrize("module", ["retarget.limits", "retarget.servo.config"])
def test_limits_and_servo_maps_load_without_the_robot_model(module):
    """One way only: robot.py parses [servo] with servo/config.py, which needs nothing of robot.py."""
    code = f"import sys, {module}; print('retarget.robot' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
