"""The motion .npz format: exact round trip, dispatch by extension, one-line errors naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.errors import InputError
from retarget.io import motion_npz, read_capture
from retarget.motion import KINECT_JOINTS, Motion


def _motion(t: int = 7) -> Motion:
    rng = np.random.default_rng(3)
    joints = list(KINECT_JOINTS[:5])
    confidence = rng.choice([0.0, 0.5, 1.0], size=(t, len(joints)))
    return Motion(positions=rng.normal(size=(t, len(joints), 3)), times=np.arange(t) / 30.0, joints=joints,
                  confidence=confidence, up_axis="z", source="somewhere.bvh", meta={"format": "bvh"})


def test_round_trip_is_exact(tmp_path):
    m = _motion()
    path = tmp_path / "m.npz"
    motion_npz.write(m, path)
    back = motion_npz.read(path)
    assert np.array_equal(back.positions, m.positions)
    assert np.array_equal(back.times, m.times)
    assert np.array_equal(back.confidence, m.confidence)
    assert back.joints == m.joints and back.up_axis == "z"
    assert back.source == str(path)  # where it was read from
    assert back.meta == {}  # meta is not stored
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]  # no temporary file left


def test_read_capture_dispatches_npz(tmp_path):
    m = _motion()
    path = tmp_path / "m.NPZ"
    motion_npz.write(m, path)
    assert np.array_equal(read_capture(path).positions, m.positions)


@pytest.mark.parametrize("make, words", [
    (lambda p: p.write_text("not an archive"), "not a retarget motion file"),
    (lambda p: np.savez(p, positions=np.zeros((2, 1, 3)), times=np.zeros(2)), "confidence"),
    (lambda p: np.savez(p, positions=np.zeros((2, 1, 3)), times=np.zeros(3), confidence=np.ones((2, 1)),
                        joints=np.array(["head"]), up_axis=np.array("y"), source=np.array("")), "times must be"),
    (lambda p: np.savez(p, positions=np.zeros((2, 1, 3)), times=np.zeros(2), confidence=np.ones((2, 1)),
                        joints=np.array(["head"]), up_axis=np.array("w"), source=np.array("")), "up_axis"),
    (lambda p: p.open("wb").write(np.lib.format.magic(1, 0)), "not a retarget motion file"),
])
def test_bad_files_give_one_line_errors(tmp_path, make, words):
    path = tmp_path / "bad.npz"
    make(path)
    with pytest.raises(InputError) as err:
        motion_npz.read(path)
    assert str(err.value).startswith(f"{path}: not a retarget motion file")
    assert words in str(err.value) and "\n" not in str(err.value)


def test_bare_npy_array_is_an_input_error(tmp_path):
    path = tmp_path / "array.npz"
    with path.open("wb") as handle:
        np.save(handle, np.zeros(3))
    with pytest.raises(InputError, match="not a retarget motion file"):
        motion_npz.read(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_capture(tmp_path / "absent.npz")
    with pytest.raises(InputError, match="not a retarget motion file"):
        motion_npz.read(tmp_path / "absent.npz")


def test_write_into_a_directory_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        motion_npz.write(_motion(), tmp_path)
