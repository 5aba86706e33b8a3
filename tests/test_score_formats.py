"""Score formats: canonical JSON, LabanEditor JSON, gestureBot JSON, and `retarget convert`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from retarget.errors import InputError
from retarget.io import labaneditor, read_score, score_to_text, write_score
from retarget.notation import Direction, Entry, Level, Score, Symbol


def _laban_files(shared: Path) -> list[Path]:
    """Every LabanEditor file in the shared data: the 12 reference outputs and the 92-gesture library."""
    root = shared / "labanotationsuite"
    return sorted((root / "reference").glob("*.json")) + sorted((root / "library").glob("*.json"))


# ----------------------------------------------------------------------------- LabanEditor

def test_labaneditor_files_round_trip_byte_identical(shared_data):
    files = _laban_files(shared_data)
    assert len(files) == 104
    identical = [f.name for f in files if score_to_text(read_score(f), "labaneditor") == f.read_text()]
    assert len(identical) == len(files)


def test_labaneditor_mapping_of_a_position(shared_data):
    score = read_score(shared_data / "labanotationsuite/reference/Ges01_wavehand.total.json")
    assert score.meta["name"] == "Ges01_wavehand"
    first = {part: entries[0] for part, entries in score.parts.items()}
    assert first["right_upper_arm"].symbol == Symbol(Direction.PLACE, Level.LOW)      # "right elbow"
    assert first["right_forearm"].symbol == Symbol(Direction.FORWARD, Level.LOW)      # "right wrist"
    assert first["head"].symbol == Symbol(Direction.FORWARD, Level.MIDDLE)            # "Normal"
    assert first["torso"].rotation_deg == 0.0
    assert first["right_upper_arm"].end == pytest.approx(0.067)                       # "start time" 67 ms
    assert first["right_upper_arm"].end - first["right_upper_arm"].start == pytest.approx(0.001)
    n = len(json.loads((shared_data / "labanotationsuite/reference/Ges01_wavehand.total.json").read_text())
            ["Ges01_wavehand"])
    assert all(len(entries) == n for entries in score.parts.values())


def test_labaneditor_rotation_signs(shared_data):
    lib = shared_data / "labanotationsuite/library"
    lets_go = read_score(lib / "lets_go4.json")            # has ["ToLeft", "45"] and ["ToRight", "0"]
    rotations = lets_go.states("torso")
    assert 45.0 in rotations
    assert any(r == 0.0 and str(r) == "-0.0" for r in rotations)
    beat = read_score(lib / "beat_rotate.json")           # ["ToRight", "30"] is -30 degrees
    assert -30.0 in beat.states("torso") and 30.0 in beat.states("torso")


def test_labaneditor_export_without_hints_formats_like_labaneditor():
    sym = Symbol(Direction.RIGHT_FORWARD, Level.HIGH)
    score = Score(parts={"right_upper_arm": [Entry(0.0, 0.5, sym), Entry(1.0, 1.5, Symbol("place", "low"))],
                         "torso": [Entry(0.2, 0.7, rotation_deg=1.917664)],
                         "right_hand": [Entry(0.0, 0.5, sym)]},
                  meta={"name": "g"})
    data = json.loads(score_to_text(score, "labaneditor"))
    body = data["g"]
    assert list(body) == ["Position0", "Position1", "Position2"]
    p0, p1, p2 = body.values()
    assert list(p0) == ["start time", "duration", "head", "right elbow", "right wrist", "left elbow",
                        "left wrist", "rotation"]
    assert p0["start time"] == ["500"] and p0["duration"] == ["500"]
    assert p0["right elbow"] == ["Right Forward", "High"]
    assert p0["head"] == ["Forward", "Normal"] and p0["left wrist"] == ["Place", "Low"]  # absent parts
    assert p0["rotation"] == ["ToLeft", "1.91766"]      # torso reaches its first state later: shown already
    assert p1["start time"] == ["700"] and p1["right elbow"] == ["Right Forward", "High"]
    assert p2["start time"] == ["1500"] and p2["right elbow"] == ["Place", "Low"]
    text = score_to_text(score, "labaneditor")
    assert text.startswith('{\n  "g": {\n    "Position0": {\n      "start time": [\n        "500"\n      ], \n')


def test_labaneditor_reimport_of_plain_export_is_same_score():
    score = Score(parts={p: [Entry(0.0, 0.25, Symbol("left", "middle")), Entry(0.25, 1.0, Symbol("forward", "low"))]
                         for p in labaneditor.LIMB_COLUMNS.values()}, meta={"name": "x"})
    score.parts["torso"] = [Entry(0.0, 0.25, rotation_deg=-0.0), Entry(0.25, 1.0, rotation_deg=-12.5)]
    back = labaneditor.parse(json.loads(score_to_text(score, "labaneditor")), Path("x.json"))
    for part, entries in score.parts.items():
        assert [(e.start, e.end, e.symbol, e.rotation_deg) for e in back.parts[part]] == \
               [(pytest.approx(e.start), pytest.approx(e.end), e.symbol, e.rotation_deg) for e in entries]
    assert json.loads(score_to_text(back, "labaneditor"))["x"]["Position0"]["rotation"] == ["ToRight", "0"]


def _laban_doc(**position) -> dict:
    """A one-Position LabanEditor document with fields overridden."""
    pos = {"start time": ["1"], "duration": ["0"], "head": ["Forward", "Normal"], "right elbow": ["Place", "Low"],
           "right wrist": ["Place", "Low"], "left elbow": ["Place", "Low"], "left wrist": ["Place", "Low"],
           "rotation": ["ToLeft", "0"]}
    pos.update(position)
    return {"g": {"Position0": {k: v for k, v in pos.items() if v is not None}}}


@pytest.mark.parametrize("override, field", [
    ({"right elbow": ["Upward", "Low"]}, "Position0.right elbow"),
    ({"left wrist": ["Left", "Medium"]}, "Position0.left wrist"),
    ({"right knee": ["Place", "Low"]}, "Position0.right knee"),
    ({"start time": ["NaN"]}, "Position0.start time"),
    ({"start time": ["soon"]}, "Position0.start time"),
    ({"duration": ["inf"]}, "Position0.duration"),
    ({"rotation": ["Sideways", "0"]}, "Position0.rotation"),
    ({"head": None}, "Position0.head"),
])
def test_labaneditor_bad_input_names_file_and_field(tmp_path, override, field):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_laban_doc(**override)))
    with pytest.raises(InputError) as err:
        read_score(path)
    assert str(path) in str(err.value) and f"'{field}'" in str(err.value)
