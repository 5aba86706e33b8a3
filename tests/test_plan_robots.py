"""The planner on real gestures and real robots: the 92-gesture library decoded on every shipped robot.

The default run plans a different eighth of the library on each robot (together every gesture once, every robot
about a dozen gestures); RETARGET_FULL_LIBRARY=1 plans every gesture on every robot.
"""

from __future__ import annotations

import logging
import os

import pytest

from retarget.decode import decode
from retarget.io import read_score
from retarget.plan import plan
from retarget.robot import RobotModel, known_robots
from test_plan import assert_keyposes_reached, assert_within_limits

ROBOTS = known_robots()
FULL = os.environ.get("RETARGET_FULL_LIBRARY") == "1"


def gestures(shared_data, robot_index: int) -> list:
    """This robot's share of the library (all of it with RETARGET_FULL_LIBRARY=1)."""
    files = sorted((shared_data / "labanotationsuite" / "library").glob("*.json"))
    assert len(files) == 92
    return files if FULL else files[robot_index::8]


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_library_gestures_within_limits_on_every_robot(robot_name, shared_data, caplog):
    caplog.set_level(logging.ERROR)
    robot = RobotModel.load(robot_name)
    for path in gestures(shared_data, ROBOTS.index(robot_name)):
        keyposes = decode(read_score(path), robot)
        rest_to_rest = plan(keyposes, robot.limits)
        assert_within_limits(rest_to_rest.trajectory, robot.limits)
        assert_keyposes_reached(rest_to_rest, keyposes, robot.limits)
        through = plan(keyposes, robot.limits, pass_through=True)
        assert_within_limits(through.trajectory, robot.limits)
        # passing through never needs more time than stopping at every key pose
        assert through.key_times[-1] <= rest_to_rest.key_times[-1] + 1e-9, path.name
