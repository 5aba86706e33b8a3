"""Kinect v2 CSV reader/writer: the real LabanotationSuite captures, round trips, and every bad input."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.errors import InputError
from retarget.io import kinect_csv, read_capture
from retarget.motion import KINECT_JOINTS, Motion

CAPTURES = {  # name: (frames, dropped frames, rows before each gap)
    "Ges01_wavehand": (154, 2, [88, 95]),
    "Ges02_balancinghands": (161, 2, [22, 148]),
    "Ges03_drawlines": (213, 5, [90, 104, 117, 161, 183]),
    "Ges04_comehere": (172, 5, [6, 20, 27, 93, 130]),
}


def _row(ticks: int, state: int = 2, value: str | None = None) -> list[str]:
    """One valid row as fields; `value` replaces every coordinate when given."""
    fields = [str(ticks)]
    for j in range(len(KINECT_JOINTS)):
        fields += [value or f"{0.1 * j:.3f}", value or "0.5", value or "2.0", str(state)]
    return fields


def _write_rows(path, rows: list[list[str]]) -> None:
    """Write rows the way KinectReader does (trailing comma)."""
    path.write_text("".join(",".join(r) + ",\n" for r in rows))


def _good_rows(n: int = 5) -> list[list[str]]:
    """n valid rows at 30 fps."""
    return [_row(1_000_000 + 333_333 * k) for k in range(n)]


@pytest.mark.parametrize("name", sorted(CAPTURES))
def test_real_capture(shared_data, name):
    frames, dropped, where = CAPTURES[name]
    motion = read_capture(shared_data / "labanotationsuite" / "kinect" / f"{name}.csv")
    assert motion.n_frames == frames
    assert motion.joints == list(KINECT_JOINTS)
    assert motion.up_axis == "y"
    assert motion.times[0] == 0.0
    assert motion.meta["ticks"].dtype == np.int64
    np.testing.assert_allclose(motion.times, (motion.meta["ticks"] - motion.meta["ticks"][0]) / 1e7)
    info = motion.meta["dropped_frames"]
    assert info["count"] == dropped
    assert [row for row, _ in info["gaps"]] == where
    assert 320_000 < info["period_ticks"] < 345_000
    assert set(np.unique(motion.confidence)) <= {0.5, 1.0}
    assert 0.9 < motion.positions[:, KINECT_JOINTS.index("spine_base"), 2].mean() < 4.0  # metres from camera

    filled = kinect_csv.read(shared_data / "labanotationsuite" / "kinect" / f"{name}.csv", fill_gaps=True)
    assert filled.n_frames == frames + dropped
    assert np.diff(filled.times).max() < 0.045
    assert int(filled.meta["filled"].sum()) == dropped
    kept = ~filled.meta["filled"]
    np.testing.assert_array_equal(filled.positions[kept], motion.positions)
    k = where[0]  # the first inserted frame lies midway between its neighbours
    np.testing.assert_allclose(filled.positions[k + 1], 0.5 * (motion.positions[k] + motion.positions[k + 1]))


def test_round_trip_exact(shared_data, tmp_path):
    motion = kinect_csv.read(shared_data / "labanotationsuite" / "kinect" / "Ges01_wavehand.csv")
    out = tmp_path / "copy.csv"
    kinect_csv.write(motion, out)
    again = kinect_csv.read(out)
    np.testing.assert_array_equal(again.positions, motion.positions)
    np.testing.assert_array_equal(again.confidence, motion.confidence)
    np.testing.assert_array_equal(again.meta["ticks"], motion.meta["ticks"])


def test_write_synthetic_with_start_ticks(tmp_path):
    rng = np.random.default_rng(3)
    t = np.arange(40) / 30.0
    conf = rng.choice([0.0, 0.5, 1.0], size=(40, len(KINECT_JOINTS)))
    conf[:, :12] = 1.0  # arms tracked
    motion = Motion(positions=rng.normal(size=(40, len(KINECT_JOINTS), 3)), times=t, joints=KINECT_JOINTS,
                    confidence=conf)
    out = tmp_path / "synth.csv"
    kinect_csv.write(motion, out, start_ticks=5_000_000)
    text = out.read_text().splitlines()
    assert len(text) == 40 and all(line.endswith(",") for line in text)
    assert text[0].startswith("5000000,")
    back = kinect_csv.read(out)
    np.testing.assert_array_equal(back.positions, motion.positions)
    np.testing.assert_array_equal(back.confidence, conf)
    np.testing.assert_allclose(back.times, t, atol=1e-7)
    assert back.meta["ticks"][0] == 5_000_000

    kinect_csv.write(motion, out, precision=6)
    short = kinect_csv.read(out)
    np.testing.assert_allclose(short.positions, motion.positions, rtol=1e-5, atol=1e-6)


def test_write_refuses_incomplete_skeleton(tmp_path):
    motion = Motion(positions=np.zeros((3, 2, 3)), times=np.arange(3) / 30, joints=["head", "neck"])
    with pytest.raises(InputError, match="missing"):
        kinect_csv.write(motion, tmp_path / "x.csv")
    assert not (tmp_path / "x.csv").exists()


def test_without_trailing_comma(tmp_path):
    path = tmp_path / "plain.csv"
    path.write_text("".join(",".join(r) + "\n" for r in _good_rows()))
    assert kinect_csv.read(path).n_frames == 5


def _bad(tmp_path, rows: list[list[str]], match: str, line: int | None, text: str | None = None):
    """Assert that reading the rows fails with the message and line number."""
    path = tmp_path / "bad.csv"
    if text is not None:
        path.write_text(text)
    else:
        _write_rows(path, rows)
    with pytest.raises(InputError, match=match) as info:
        kinect_csv.read(path)
    assert str(path) in str(info.value)
    assert info.value.line == line
    if line is not None:
        assert f"line {line}" in str(info.value)
    return info.value


def test_empty_file(tmp_path):
    _bad(tmp_path, [], "empty file", None, text="")
    _bad(tmp_path, [], "empty file", None, text="\n\n")


def test_truncated_row(tmp_path):
    rows = _good_rows()
    rows[2] = rows[2][:57]
    _bad(tmp_path, rows, "truncated", 3)


def test_wrong_joint_count(tmp_path):
    rows = _good_rows()
    rows[3] = rows[3][:1 + 4 * 20]
    _bad(tmp_path, rows, "20 joints in the row, expected 25", 4)


def test_non_numeric_field(tmp_path):
    rows = _good_rows()
    rows[1][1 + 4 * 9 + 1] = "abc"
    err = _bad(tmp_path, rows, "not a number: 'abc'", 2)
    assert err.field == "elbow_right y"


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "NaN"])
def test_nan_and_inf(tmp_path, value):
    rows = _good_rows()
    rows[4][1 + 4 * 5] = value
    err = _bad(tmp_path, rows, "not a finite number", 5)
    assert err.field == "elbow_left x"


def test_timestamp_backwards(tmp_path):
    rows = _good_rows()
    rows[3][0] = str(int(rows[1][0]) - 10)
    _bad(tmp_path, rows, "goes backwards", 4)


def test_timestamp_repeats(tmp_path):
    rows = _good_rows()
    rows[2][0] = rows[1][0]
    _bad(tmp_path, rows, "repeats", 3)


def test_timestamp_not_integer(tmp_path):
    rows = _good_rows()
    rows[1][0] = "1333333.5"
    _bad(tmp_path, rows, "not an integer", 2)


def test_bad_tracking_state(tmp_path):
    rows = _good_rows()
    rows[2][4] = "7"
    _bad(tmp_path, rows, "tracking state must be", 3)


def test_arms_never_tracked(tmp_path):
    rows = _good_rows()
    wrist = KINECT_JOINTS.index("wrist_right")
    for r in rows:
        r[1 + 4 * wrist + 3] = "0"
    err = _bad(tmp_path, rows, "arms are never tracked", None)
    assert err.field == "wrist_right"
    assert "lines 1-5" in str(err)


def test_arm_tracked_once_is_accepted(tmp_path):
    rows = _good_rows()
    wrist = KINECT_JOINTS.index("wrist_right")
    for r in rows[1:]:
        r[1 + 4 * wrist + 3] = "0"
    motion = kinect_csv.read(_write_and_return(tmp_path, rows))
    assert motion.confidence[1:, wrist].max() == 0.0 and motion.confidence[0, wrist] == 1.0


def _write_and_return(tmp_path, rows):
    """Write rows and return the path."""
    path = tmp_path / "ok.csv"
    _write_rows(path, rows)
    return path


def test_blank_lines_are_ignored_and_line_numbers_stay_true(tmp_path):
    rows = _good_rows()
    text = "\n".join(",".join(r) + "," for r in rows[:2]) + "\n\n" + ",".join(rows[2][:10]) + ",\n"
    _bad(tmp_path, [], "truncated", 4, text=text)


@pytest.mark.parametrize("blank", ["", " "])
def test_blank_field(tmp_path, blank):
    rows = _good_rows()
    rows[2][1 + 4 * 3 + 2] = blank
    err = _bad(tmp_path, rows, "not a number", 3)
    assert err.field == "head z"
