"""`robots check`: a mirrored mapping or a flipped body frame is always caught (exit 2, one line); a good robot
passes with its coverage table and part map."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from retarget.cli import main
from retarget.errors import InputError
from retarget.notation import Entry, Score, Symbol
from retarget.robot import ROBOTS_DIR, RobotModel
from retarget.robot_check import check_robot, part_map

GOOD = ["talos", "romeo", "g1", "icub", "baxter"]


def mirrored(text: str) -> str:
    """Left and right swapped in the part table names (what a user mixing up the sides writes)."""
    return re.sub(r"\[parts\.(left|right)_", lambda m: f"[parts.{'right' if m[1] == 'left' else 'left'}_", text)


def vector(text: str, key: str, scale: float) -> str:
    """A `key = [x, y, z]` line scaled (-1: flipped)."""
    def flip(m):
        values = [scale * float(v) for v in m[2].split(",")]
        return f"{m[1]} = [{', '.join(repr(v + 0.0) for v in values)}]"
    return re.sub(rf"^({key}) = \[([^\]]*)\]", flip, text, flags=re.M)


def variant(tmp_path: Path, name: str, change) -> Path:
    """A shipped robot's TOML changed, written beside a copy of its URDF reference (absolute or example-robot-data)."""
    text = (ROBOTS_DIR / f"{name}.toml").read_text(encoding="utf-8")
    out = tmp_path / f"{name}.toml"
    out.write_text(change(text), encoding="utf-8")
    return out


@pytest.mark.parametrize("name", GOOD)
def test_shipped_humanoids_pass(name):
    report = check_robot(name, samples=300)
    assert not report.errors, report.text()


@pytest.mark.parametrize("name", GOOD)
@pytest.mark.parametrize("change, words", [
    (mirrored, "wrong side"),
    (lambda t: vector(vector(t, "forward", -1), "left", -1), "wrong side"),    # turned 180 degrees about up
    (lambda t: vector(t, "forward", -1), "backwards frame"),                  # forward flipped: up points down
    (lambda t: vector(t, "left", -1), "backwards frame"),
])
def test_a_wrong_side_or_backwards_frame_exits_2_with_one_line(tmp_path, capsys, name, change, words):
    path = variant(tmp_path, name, change)
    assert main(["robots", "check", str(path), "--samples", "100"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("retarget: error: ") and words in err and "\n" not in err and path.name in err


def test_a_head_looking_backward_is_caught(tmp_path):
    path = variant(tmp_path, "talos", lambda t: t.replace("xyz = [0.15, 0.0, 0.0]", "xyz = [-0.15, 0.0, 0.0]"))
    with pytest.raises(InputError, match="gaze points backward"):
        check_robot(path, samples=100).raise_errors()


def test_a_tilted_gaze_is_a_warning(tmp_path):
    path = variant(tmp_path, "talos", lambda t: t.replace("xyz = [0.15, 0.0, 0.0]", "xyz = [0.1, 0.0, 0.1]"))
    report = check_robot(path, samples=100)
    gaze = [f for f in report.findings if f.check == "gaze"]
    assert gaze[0].level == "warning" and "45 deg above" in gaze[0].message


def test_coverage_and_part_map():
    report = check_robot("talos", samples=2000)
    cov = report.coverage
    assert set(cov.cells) == {"left_upper_arm", "left_forearm", "left_hand", "right_upper_arm", "right_forearm",
                              "right_hand", "head"}
    assert len(cov.cells["left_forearm"]) >= 20 and 100 < cov.pairs["left"] <= 676
    assert len(cov.cells["head"]) < 26            # a head does not look behind itself
    text = report.text()
    assert "coverage (2000 samples" in text and "left arm pairs" in text
    # a score without hands: the hands are tied to the forearms; a one-arm robot performs no left arm
    score = Score(parts={"right_forearm": [Entry(0.0, 1.0, Symbol("right", "middle"))],
                         "left_upper_arm": [Entry(0.0, 1.0, Symbol("left", "low"))]})
    mapping = dict(part_map(RobotModel.load("talos"), score))
    assert "tied to right_forearm" in mapping["right_hand"] and "tied to left_upper_arm" in mapping["left_hand"]
    so100 = dict(part_map(RobotModel.load("so100"), score))
    assert so100["left_upper_arm"].startswith("not performed")
