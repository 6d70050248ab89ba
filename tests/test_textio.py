"""textio.py: JSON nested too deep is an InputError naming the input, for every reader."""

from __future__ import annotations

import json

import pytest

from gbnn_mission.errors import InputError
from gbnn_mission.geo.geojson import read_geojson
from gbnn_mission.textio import MAX_JSON_DEPTH, json_depth, parse_json


@pytest.mark.parametrize("text, depth", [
    ("1", 0), ("[]", 1), ('{"a": [1, [2]]}', 3), ('["]]]]", "[[[["]', 1), (r'["a\"[[", [["\\"]]]', 3),
    ('{"k{": {"[": []}}', 3),
])
def test_depth_counts_brackets_outside_strings(text, depth):
    assert json_depth(text) == depth
    json.loads(text)  # each is valid JSON


def test_nesting_up_to_the_limit_parses_and_deeper_is_an_input_error():
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH, source="ok.json") is not None
    deeper = "[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1)
    with pytest.raises(InputError, match=f"deep.json: JSON nested {MAX_JSON_DEPTH + 1} deep, deeper than the "
                                         f"{MAX_JSON_DEPTH} levels allowed; check the file is GeoJSON"):
        parse_json(deeper, source="deep.json", expect="GeoJSON")
    assert parse_json(deeper, source="x", max_depth=MAX_JSON_DEPTH + 1) is not None


def test_a_hundred_thousand_deep_file_is_an_input_error_not_a_recursion_error(tmp_path):
    f = tmp_path / "deep.geojson"
    f.write_text('{"type": "FeatureCollection", "features": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(InputError, match="deep.geojson: JSON nested 100001 deep"):
        read_geojson(f)
