"""C3D captures: Plug-in Gait markers written with ezc3d from a simulated performer read back as its joints,
encode to the score it performed; a marker map for other marker sets; gaps; bad files fail by name."""

from __future__ import annotations

import json

import ezc3d
import numpy as np
import pytest

from retarget.errors import InputError
from retarget.io import read_capture
from retarget.notation import Direction, Entry, Level, Score, Symbol
from retarget.observe import encode
from retarget.pipeline import load_input
from retarget.synth import agreement, synthesize

# Plug-in Gait markers placed around the simulated joints (metres, in the capture's axes: x, y up, z)
OFFSETS = {
    "C7": ("spine_shoulder", (0, 0.02, 0.05)), "CLAV": ("spine_shoulder", (0, -0.02, -0.05)),
    "LFHD": ("head", (0.05, 0.03, -0.05)), "RFHD": ("head", (-0.05, 0.03, -0.05)),
    "LBHD": ("head", (0.05, -0.03, 0.05)), "RBHD": ("head", (-0.05, -0.03, 0.05)),
    "LSHO": ("shoulder_left", (0, 0, 0)), "RSHO": ("shoulder_right", (0, 0, 0)),
    "LELB": ("elbow_left", (0, 0, 0)), "RELB": ("elbow_right", (0, 0, 0)),
    "LWRA": ("wrist_left", (0.02, 0, 0)), "LWRB": ("wrist_left", (-0.02, 0, 0)),
    "RWRA": ("wrist_right", (0.02, 0, 0)), "RWRB": ("wrist_right", (-0.02, 0, 0)),
    "LFIN": ("hand_tip_left", (0, 0, 0)), "RFIN": ("hand_tip_right", (0, 0, 0)),
    "LASI": ("hip_left", (0, 0, -0.07)), "LPSI": ("hip_left", (0, 0, 0.07)),
    "RASI": ("hip_right", (0, 0, -0.07)), "RPSI": ("hip_right", (0, 0, 0.07)),
}


def score() -> Score:
    """Both arms up to the side, then forward, then down."""
    s = Score(parts={})
    for part, side in (("right_upper_arm", Direction.RIGHT), ("left_upper_arm", Direction.LEFT)):
        s.parts[part] = [Entry(0.0, 0.5, Symbol(Direction.PLACE, Level.LOW)), Entry(0.5, 1.5, Symbol(side, Level.MIDDLE)),
                         Entry(1.5, 2.5, Symbol(Direction.FORWARD, Level.MIDDLE)),
                         Entry(2.5, 3.5, Symbol(Direction.PLACE, Level.LOW))]
    return s


def write_c3d(path, motion, markers=OFFSETS, prefix="Subject:", units="mm", gaps=()) -> None:
    """Write the markers of a Motion as a C3D file with ezc3d (gaps: (marker, frame) pairs marked invalid)."""
    labels = list(markers)
    scale = {"mm": 1000.0, "m": 1.0}[units]
    xyz = np.stack([motion.joint(joint) + np.array(off) for joint, off in markers.values()], axis=0)   # [M, T, 3]
    points = np.ones((4, len(labels), motion.n_frames))
    points[:3] = np.moveaxis(xyz, -1, 0) * scale
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [30.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(prefix + m for m in labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    c3d["data"]["points"] = points
    residuals = np.zeros((1, len(labels), motion.n_frames))
    for marker, frame in gaps:
        residuals[0, labels.index(marker), frame] = -1.0
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d.write(str(path))


@pytest.fixture(scope="module")
def performer():
    """A clean simulated capture of score() at 30 fps."""
    return synthesize(score(), fps=30.0, noise_mm=1.0, drop=0.0, inferred=0.0, seed=3)


def test_plug_in_gait_markers_read_as_the_joints_and_encode_to_the_score(tmp_path, performer):
    path = tmp_path / "take.c3d"
    write_c3d(path, performer)
    motion = load_input(path)
    assert motion.meta["format"] == "c3d" and motion.up_axis == "y"
    np.testing.assert_allclose(motion.times, np.arange(performer.n_frames) / 30.0)
    for joint in ("shoulder_left", "elbow_right", "wrist_left", "hand_tip_right", "spine_shoulder"):
        np.testing.assert_allclose(motion.joint(joint), performer.joint(joint), atol=1e-4)
    assert motion.meta["markers"]["wrist_left"] == ["LWRA", "LWRB"]
    assert motion.meta["markers"]["spine_base"] == ["LASI", "RASI", "LPSI", "RPSI"]
    parts = ("right_upper_arm", "left_upper_arm")
    assert agreement(score(), encode(motion), parts).fraction == 1.0


def test_an_upper_body_session_without_pelvis_stands_on_the_thorax_markers(tmp_path, performer):
    markers = {m: v for m, v in OFFSETS.items() if m not in ("LASI", "RASI", "LPSI", "RPSI")}
    markers |= {"T10": ("spine_mid", (0, 0, 0.08)), "STRN": ("spine_mid", (0, 0, -0.08))}
    write_c3d(tmp_path / "upper.c3d", performer, markers, prefix="", units="m")
    motion = read_capture(tmp_path / "upper.c3d")
    assert motion.meta["markers"]["spine_base"] == ["T10", "STRN"]
    assert not motion.has("hip_left")
    np.testing.assert_allclose(motion.joint("spine_base"), performer.joint("spine_mid"), atol=1e-6)
    assert agreement(score(), encode(motion), ("right_upper_arm", "left_upper_arm")).fraction == 1.0


def test_a_gap_makes_that_joint_unseen_in_that_frame_only(tmp_path, performer):
    write_c3d(tmp_path / "gap.c3d", performer, gaps=[("LWRB", 10)])
    motion = read_capture(tmp_path / "gap.c3d")
    k = motion.index("wrist_left")
    assert motion.confidence[10, k] == 0.0 and np.isnan(motion.positions[10, k]).all()
    assert motion.confidence[:, k].sum() == motion.n_frames - 1
    assert motion.confidence[10, motion.index("wrist_right")] == 1.0


def test_a_marker_map_names_another_marker_set(tmp_path, performer):
    renamed = {f"M_{m}": v for m, v in OFFSETS.items()}
    write_c3d(tmp_path / "other.c3d", performer, renamed)
    with pytest.raises(InputError, match=r"other\.c3d: markers missing for shoulder_left: LSHO"):
        read_capture(tmp_path / "other.c3d")
    mapping = {"spine_base": [["M_LASI", "M_RASI"]], "spine_shoulder": ["M_C7", "M_CLAV"],
               "shoulder_left": ["M_LSHO"], "elbow_left": ["M_LELB"], "wrist_left": ["M_LWRA", "M_LWRB"],
               "shoulder_right": ["M_RSHO"], "elbow_right": ["M_RELB"], "wrist_right": [["M_NONE"], ["M_RWRA"]]}
    (tmp_path / "map.json").write_text(json.dumps(mapping))
    motion = load_input(tmp_path / "other.c3d", marker_map=tmp_path / "map.json")
    assert motion.meta["markers"]["wrist_right"] == ["M_RWRA"]
    assert sorted(motion.joints) == sorted(mapping)
    np.testing.assert_allclose(motion.joint("wrist_right"), performer.joint("wrist_right") + [0.02, 0, 0], atol=1e-4)


@pytest.mark.parametrize("content, message", [
    ([], r"map\.json: a marker map is a JSON object"),
    ({"knee": ["LKNE"]}, r"map\.json, field 'knee': unknown joint"),
    ({"shoulder_left": "LSHO"}, r"map\.json, field 'shoulder_left': expected a list of marker names"),
    ({"shoulder_left": [["LSHO"], []]}, r"field 'shoulder_left': expected a list"),
])
def test_a_bad_marker_map_is_refused_by_field(tmp_path, performer, content, message):
    write_c3d(tmp_path / "take.c3d", performer)
    (tmp_path / "map.json").write_text(json.dumps(content))
    with pytest.raises(InputError, match=message):
        read_capture(tmp_path / "take.c3d", marker_map=tmp_path / "map.json")


def test_a_corrupt_or_truncated_c3d_is_one_error_naming_the_file(tmp_path, performer):
    (tmp_path / "junk.c3d").write_bytes(b"not a c3d file at all" * 20)
    with pytest.raises(InputError, match=r"junk\.c3d: not a readable C3D file"):
        read_capture(tmp_path / "junk.c3d")
    write_c3d(tmp_path / "whole.c3d", performer)
    (tmp_path / "cut.c3d").write_bytes((tmp_path / "whole.c3d").read_bytes()[:700])
    with pytest.raises(InputError, match=r"cut\.c3d: "):
        read_capture(tmp_path / "cut.c3d")


def test_an_unknown_point_unit_is_refused_by_field(tmp_path, performer):
    write_c3d(tmp_path / "take.c3d", performer)
    c3d = ezc3d.c3d(str(tmp_path / "take.c3d"))
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["furlong"]
    c3d.write(str(tmp_path / "odd.c3d"))
    with pytest.raises(InputError, match=r"odd\.c3d, field 'POINT:UNITS': unknown point unit 'furlong'"):
        read_capture(tmp_path / "odd.c3d")
