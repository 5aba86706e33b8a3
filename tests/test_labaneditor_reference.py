"""LabanEditor's modes reproduce its published outputs exactly (key frames, durations, symbols, bytes)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retarget.errors import InputError
from retarget.io import kinect_csv, score_to_text
from retarget.motion import Motion
from retarget.observe import labaneditor as le

CAPTURES = ("Ges01_wavehand", "Ges02_balancinghands", "Ges03_drawlines", "Ges04_comehere")
METHODS = ("total", "parallel", "naive")
COLUMNS = {"right elbow": "right_upper_arm", "right wrist": "right_forearm", "left elbow": "left_upper_arm",
           "left wrist": "left_forearm", "head": "head"}
WORDS = {"place": "Place", "forward": "Forward", "left_forward": "Left Forward", "left": "Left",
         "left_backward": "Left Backward", "backward": "Backward", "right_backward": "Right Backward",
         "right": "Right", "right_forward": "Right Forward", "high": "High", "middle": "Normal", "low": "Low"}


def _capture(shared_data, name: str) -> Motion:
    """A raw capture (no gap filling: encode applies LabanEditor's own)."""
    return kinect_csv.read(shared_data / "labanotationsuite" / "kinect" / f"{name}.csv")


def _reference(shared_data, name: str, method: str) -> tuple[str, dict]:
    """The reference file's text and its Positions."""
    text = (shared_data / "labanotationsuite" / "reference" / f"{name}.{method}.json").read_text()
    return text, json.loads(text)[name]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", CAPTURES)
def test_score_matches_reference(shared_data, name, method):
    """Compare the Score itself (not through the writer) with the reference Positions."""
    _, ref = _reference(shared_data, name, method)
    score = le.encode(_capture(shared_data, name), method)
    assert score.meta["name"] == name
    assert score.meta["method"] == method
    times_ms = [round(e.end * 1000) for e in score.parts["head"]]
    assert times_ms == [round(float(p["start time"][0])) for p in ref.values()]
    durations = [round((e.end - e.start) * 1000) for e in score.parts["head"]]
    assert durations == [max(int(p["duration"][0]), 0) for p in ref.values()]
    assert [h["key"] for h in score.meta["labaneditor"]["positions"]] == list(ref)
    assert [h["duration"] for h in score.meta["labaneditor"]["positions"]] == [p["duration"][0] for p in ref.values()]
    for column, part in COLUMNS.items():
        entries = score.parts[part]
        assert len(entries) == len(ref)
        assert [e.end for e in entries] == [e.end for e in score.parts["head"]]
        ours = [[WORDS[e.symbol.direction.value], WORDS[e.symbol.level.value]] for e in entries]
        assert ours == [p[column] for p in ref.values()], column
    assert [e.rotation_deg for e in score.parts["torso"]] == [float(p["rotation"][1]) for p in ref.values()]
    assert all(p["rotation"][0] == "ToLeft" for p in ref.values())


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", CAPTURES)
def test_written_file_is_byte_identical(shared_data, name, method):
    text, _ = _reference(shared_data, name, method)
    assert score_to_text(le.encode(_capture(shared_data, name), method), "labaneditor") == text


def test_cli_encode_matches_reference(shared_data, tmp_path, capsys):
    from retarget.cli import main

    for name in CAPTURES:
        csv = shared_data / "labanotationsuite" / "kinect" / f"{name}.csv"
        for method in METHODS:
            out = tmp_path / f"{name}.{method}.json"
            assert main(["encode", str(csv), "--method", method, "--format", "labaneditor", "-o", str(out)]) == 0
            assert out.read_text() == _reference(shared_data, name, method)[0]
    capsys.readouterr()
    assert main(["encode", str(csv), "--method", "parallel", "--format", "labaneditor"]) == 0
    assert capsys.readouterr().out == _reference(shared_data, CAPTURES[-1], "parallel")[0]


def test_loader_times_and_gap_filling(shared_data):
    motion = _capture(shared_data, "Ges01_wavehand")
    frames = le.load_frames(motion)
    assert len(frames.times_ms) == 156 and int(frames.filled.sum()) == 2
    np.testing.assert_array_equal(frames.times_ms, 1 + 33 * np.arange(156))
    k = int(np.flatnonzero(frames.filled)[0])
    wrist = frames.joints["wrist_right"]
    np.testing.assert_allclose(wrist[k], 0.5 * (wrist[k - 1] + wrist[k + 1]))


def test_loader_uses_integer_division():
    """41 ms between frames: one 33 ms step and no filled frame; 95 ms: three steps, two filled frames."""
    ticks = np.array([9_000_000_000, 9_000_410_000, 9_001_360_000, 9_001_690_000])
    positions = np.random.default_rng(0).normal(size=(4, 25, 3))
    from retarget.motion import KINECT_JOINTS

    motion = Motion(positions, (ticks - ticks[0]) / 1e7, KINECT_JOINTS, meta={"ticks": ticks})
    frames = le.load_frames(motion)
    assert frames.times_ms.tolist() == [1, 34, 67, 100, 133, 166]
    assert frames.filled.tolist() == [False, False, True, True, False, False]
    elbow = motion.joint("elbow_left")
    np.testing.assert_allclose(frames.joints["elbow_left"][2], elbow[1] + (elbow[2] - elbow[1]) / 3)


def test_score_meta_and_parameters(shared_data):
    motion = _capture(shared_data, "Ges02_balancinghands")
    score = le.encode(motion, "total")
    assert score.meta["params"] == {"window": 31, "sigma": 5.0, "peak_delta": 1e-6}
    assert set(score.parts) == {"right_upper_arm", "right_forearm", "left_upper_arm", "left_forearm", "head", "torso"}
    narrower = le.encode(motion, "total", sigma=2.0)
    assert narrower.meta["params"]["sigma"] == 2.0
    assert len(narrower.parts["head"]) > len(score.parts["head"])  # less smoothing, more peaks
    with pytest.raises(InputError, match="unknown parameter"):
        le.encode(motion, "parallel", sigma_x=1.0)
    with pytest.raises(InputError, match="unknown LabanEditor method"):
        le.encode(motion, "fancy")


def test_too_short_capture_is_refused():
    from retarget.motion import KINECT_JOINTS

    motion = Motion(np.zeros((1, 25, 3)), np.zeros(1), KINECT_JOINTS)
    with pytest.raises(InputError, match="at least 2 frames"):
        le.encode(motion, "total")


def test_cells_follow_labaneditor_inequalities():
    theta = np.array([10.0, 30.0, 90.0, 130.0, 170.0, 90.0, 90.0, 90.0, 90.0])
    phi = np.array([0.0, 22.5, 67.5, 100.0, 0.0, -22.5, 180.0, -170.0, -90.0])
    sector, level = le.cells(theta, phi)
    assert sector.tolist() == [-1, 0, 1, 2, -1, 7, 4, 4, 6]
    assert level.tolist() == [0, 0, 1, 2, 2, 1, 1, 1, 1]


# ------------------------------------------------------------ the fast helpers agree with plain versions

def _plain_merge(per_part: list[list[int]], count: int, merge_frames: int) -> list[int]:
    """The merge written as plain list scanning (delete, then step past the next value)."""
    hits = [0] * count
    for part in per_part:
        for v in part:
            hits[v] += 1
    starts, ptr = [], 0
    while ptr < count:
        if hits[ptr]:
            starts.append(ptr)
            ptr += merge_frames
        else:
            ptr += 1
    pending = [list(p) for p in per_part]
    chosen = []
    for i, left in enumerate(starts):
        group = []
        for values in pending:
            ptr = 0
            while ptr < len(values):
                if left <= values[ptr] <= left + merge_frames:
                    group.append(values.pop(ptr))
                ptr += 1
        if group:
            chosen.append(min(group) if i == 0 else max(group) if i == len(starts) - 1
                          else sum(group) // len(group))
    return sorted(set(chosen))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(0, 79), max_size=12), min_size=4, max_size=4))
def test_merge_agrees_with_plain_scan(per_part):
    assert le._merge(per_part, 80, 9) == _plain_merge(per_part, 80, 9)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=8, max_size=60), st.data())
def test_valley_run_filter_agrees_with_plain_removal(values, data):
    y = np.cumsum(values)
    codes = np.array(data.draw(st.lists(st.integers(0, 2), min_size=len(y), max_size=len(y))))
    runs = le.symbol_runs(codes)
    assert all(a <= b for a, b in runs)
    assert all(b + 1 == c for (_, b), (c, _) in zip(runs, runs[1:]))  # disjoint, consecutive
    unfiltered = le.valleys(y, [])
    plain = list(unfiltered)
    for start, end in runs:
        inside = [j for j in range(start, end + 1) if j in plain]
        for j in inside[1:-1]:
            plain.remove(j)
    assert le.valleys(y, runs) == plain


def test_capture_without_ticks_keeps_its_own_times():
    """BVH-like input (120 fps, no Kinect ticks): LabanEditor's non-Kinect branch, times in whole ms."""
    from retarget.motion import KINECT_JOINTS

    rng = np.random.default_rng(1)
    times = np.arange(240) / 120.0
    positions = np.cumsum(rng.normal(scale=0.01, size=(240, 25, 3)), axis=0)
    positions[:, KINECT_JOINTS.index("shoulder_left")] += [-0.2, 0.0, 0.0]
    positions[:, KINECT_JOINTS.index("spine_mid")] += [0.0, -0.3, 0.0]
    frames = le.load_frames(Motion(positions, times, KINECT_JOINTS))
    np.testing.assert_allclose(frames.times_ms, 1 + 1000 * times)
    assert not frames.filled.any()
    score = le.encode(Motion(positions, times, KINECT_JOINTS), "parallel")
    assert score.parts["head"][-1].end == pytest.approx(0.001 + times[-1])
    assert json.loads(score_to_text(score, "labaneditor"))["capture"]["Position0"]["start time"][0] != ""

