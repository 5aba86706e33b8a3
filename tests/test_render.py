"""Text table and SVG staff of a score."""

import xml.etree.ElementTree as ET

from retarget.demo import wave_score
from retarget.notation import Entry, Score, Symbol
from retarget.render.score_svg import score_svg
from retarget.render.table import score_table

SVG = "{http://www.w3.org/2000/svg}"


def test_table_has_a_row_per_time_and_cells_only_where_a_part_arrives():
    score = Score({"right_upper_arm": [Entry(0, 0, Symbol("place", "low")), Entry(0.2, 0.5, Symbol("right", "middle"))],
                   "torso": [Entry(0, 0, rotation_deg=0.0), Entry(0.5, 1.0, rotation_deg=-30.0)]})
    lines = score_table(score).splitlines()
    assert lines[0].split() == ["time", "R.upper", "torso"]
    rows = [line.split() for line in lines[2:]]
    assert rows == [["0.00s", "place/low", "+0deg"], ["0.50s", "right/middle"], ["1.00s", "-30deg"]]


def test_svg_is_well_formed_with_one_shape_per_direction_state():
    score = wave_score()
    root = ET.fromstring(score_svg(score, "wave <hello>"))
    polygons = root.findall(f"{SVG}polygon")
    direction_states = sum(len(v) for k, v in score.parts.items() if k != "torso")
    assert len(polygons) == direction_states
    fills = {p.get("fill") for p in polygons}
    assert {"black", "white"} <= fills          # low and middle levels both appear in the wave
    assert any("wave <hello>" == t.text for t in root.findall(f"{SVG}text"))
