"""export/jsontext.py writes what json.dumps(indent=...) writes, character for character."""

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.export import jsontext

scalars = (st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=True, allow_infinity=True)
           | st.text(max_size=8))
docs = st.recursive(scalars, lambda inner: st.lists(inner, max_size=5) | st.tuples(inner, inner)
                    | st.dictionaries(st.text(max_size=5), inner, max_size=5), max_leaves=40)


@settings(max_examples=300, deadline=None)
@given(docs, st.integers(0, 3))
def test_dumps_is_json_dumps(doc, indent):
    assert jsontext.dumps(doc, indent=indent) == json.dumps(doc, indent=indent)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), max_size=6), st.integers(0, 4))
def test_positions_and_geometry_fragments_at_any_level(points, depth):
    doc = {"type": "LineString", "coordinates": points}
    for _ in range(depth):
        doc = {"a": [1, doc, "x"]}
    fast = {"type": "LineString", "coordinates": jsontext.positions(points)}
    for _ in range(depth):
        fast = {"a": [1, fast, "x"]}
    assert jsontext.dumps(fast) == json.dumps(doc, indent=1)
    poly = {"type": "Polygon", "coordinates": (tuple(points), tuple(points[::-1]))}
    assert jsontext.dumps(jsontext.geometry(poly)) == json.dumps(poly, indent=1)


def test_nan_is_refused_when_asked_and_keys_are_converted():
    with pytest.raises(ValueError):
        jsontext.dumps({"x": [math.nan]}, allow_nan=False)
    with pytest.raises(ValueError):
        jsontext.dumps(jsontext.positions([(math.inf, 0.0)], allow_nan=False))
    doc = {1: "a", 2.5: None, False: [], None: {}}
    assert jsontext.dumps(doc) == json.dumps(doc, indent=1)
    with pytest.raises(TypeError):
        jsontext.dumps({"x": object()})


@settings(max_examples=200, deadline=None)
@given(st.lists(docs, max_size=6), st.integers(0, 3), st.integers(0, 3))
def test_an_array_of_fragments_at_any_level(items, indent, depth):
    doc, fast = items, jsontext.array([jsontext.Raw(jsontext.dumps(x, indent=indent)) for x in items],
                                      indent=indent)
    for _ in range(depth):
        doc, fast = {"a": [1, doc, "x"]}, {"a": [1, fast, "x"]}
    assert jsontext.dumps(fast, indent=indent) == json.dumps(doc, indent=indent)
