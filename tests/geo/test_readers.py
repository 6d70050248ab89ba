"""Survey and obstacle readers: GeoJSON, KML, QGC .plan fence; every bad input's error; fuzzing."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from gbnn_mission.errors import (
    GBNNMissionError,
    GeometryError,
    InputError,
    ParameterError,
)
from gbnn_mission.geo.geojson import parse_geojson
from gbnn_mission.geo.kml import parse_kml
from gbnn_mission.geo.qgcfence import parse_plan_fence
from gbnn_mission.geo.survey import Survey
from tests.conftest import EXAMPLES

SQUARE = [[8.0, 47.0], [8.001, 47.0], [8.001, 47.001], [8.0, 47.001], [8.0, 47.0]]


def fc(*geoms, props=None):
    return json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": props or {}, "geometry": g} for g in geoms]})


def test_lake_bay_reads(shared_scenarios):
    s = Survey.from_file(shared_scenarios / "geo" / "lake-bay.survey.geojson",
                         obstacles=[shared_scenarios / "geo" / "lake-bay.obstacles.geojson"], clearance=2)
    assert s.area.geom_type == "Polygon" and len(s.area.interiors) == 1
    clear = {o.label.split("'")[1]: o.clearance_m for o in s.obstacles}
    assert clear == {"pier": 2.0, "barge": 5.0, "buoy": 6.0}  # buffer_m wins over --clearance


def test_the_three_example_formats_give_the_same_area():
    g = Survey.from_file(EXAMPLES / "harbour.survey.geojson")
    k = Survey.from_file(EXAMPLES / "harbour.kml")
    p = Survey.from_file(EXAMPLES / "harbour-fence.plan", clearance=1)
    assert g.area.exterior.equals_exact(k.area.exterior, 1e-9)
    assert len(k.area.interiors) == 1 and k.obstacles[0].clearance_m == 5.0
    assert p.area.symmetric_difference(Polygon(g.area.exterior)).area < 1e-14  # no hole in a fence
    kinds = sorted(o.geometry.geom_type for o in p.obstacles)
    assert kinds == ["Point", "Polygon"]
    circle = [o for o in p.obstacles if o.geometry.geom_type == "Point"][0]
    assert circle.clearance_m == 6.0  # radius 5 + default clearance 1


def test_multipolygon_feature_and_bare_geometry():
    mp = {"type": "MultiPolygon", "coordinates": [[SQUARE], [[[8.01, 47.0], [8.011, 47.0],
                                                                [8.011, 47.001], [8.01, 47.0]]]]}
    feats = parse_geojson(json.dumps(mp))
    assert feats[0].geometry.geom_type == "MultiPolygon"
    assert parse_geojson(json.dumps({"type": "Feature", "properties": None,
                                     "geometry": {"type": "Polygon", "coordinates": [SQUARE]}}))


@pytest.mark.parametrize("text, match", [
    ("{not json", "invalid JSON at line 1"),
    ("[]", "not a GeoJSON object"),
    ('{"type": "Topology"}', "is not a FeatureCollection"),
    (fc({"type": "Polygon", "coordinates": [[[500000, 5200000], [500100, 5200000],
                                            [500100, 5200100], [500000, 5200000]]]}),
     "looks like projected metres"),
    (fc({"type": "Polygon", "coordinates": [[[47.0, 98.0], [47.1, 98.0], [47.1, 98.1], [47.0, 98.0]]]}),
     "look swapped"),
    (fc({"type": "Polygon", "coordinates": [[[8, 47], [8.001, 47.001], [8.001, 47], [8, 47.001], [8, 47]]]},
        props={"name": "bow-tie"}), r"feature 0 \('bow-tie'\): self-intersection at lon 8.0005"),
    (fc({"type": "Polygon", "coordinates": [[[8, 47], [8.1, 47], [8.1, 47.1]]]}), "must be closed"),
    (fc({"type": "Point", "coordinates": ["a", 1]}), "not two finite numbers"),
    (fc({"type": "Circle", "coordinates": [8, 47]}), "unknown geometry type"),
])
def test_bad_geojson(text, match):
    with pytest.raises(InputError, match=match):
        parse_geojson(text, source="x.geojson")


def test_survey_file_errors(tmp_path):
    p = tmp_path / "s.geojson"
    with pytest.raises(InputError, match="no such file"):
        Survey.from_file(p)
    p.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(InputError, match="not UTF-8"):
        Survey.from_file(p)
    with pytest.raises(InputError, match="unknown extension '.shp'"):
        Survey.from_file(tmp_path / "s.shp")
    p.write_text(fc({"type": "Point", "coordinates": [8, 47]}))
    with pytest.raises(GeometryError, match="no survey polygon|cannot be a survey area"):
        Survey.from_file(p)
    p.write_text(fc({"type": "Polygon", "coordinates": [SQUARE]}))
    with pytest.raises(ParameterError, match="--clearance"):
        Survey.from_file(p, clearance=-1)
    o = tmp_path / "o.geojson"
    o.write_text(fc({"type": "Point", "coordinates": [8.0005, 47.0005]}, props={"buffer_m": "far"}))
    with pytest.raises(InputError, match="buffer_m 'far' is not a number"):
        Survey.from_file(p, obstacles=[o])


@pytest.mark.parametrize("text, match", [
    ("<kml><Document>", "invalid XML"),
    ("<html/>", "root element is <html>"),
    ('<!DOCTYPE kml [<!ENTITY x "y">]><kml>&x;</kml>', "refused XML feature"),
    ("<kml><Placemark><Point><coordinates>500000,5200000</coordinates></Point></Placemark></kml>",
     "projected metres"),
    ("<kml><Placemark><name>p</name><Polygon><outerBoundaryIs><LinearRing><coordinates>8,47 8.001,47.001 "
     "8.001,47 8,47.001 8,47</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>",
     r"feature 0 \('p'\): self-intersection"),
    ("<kml><Placemark><Point><coordinates>8;47</coordinates></Point></Placemark></kml>", "not lon,lat"),
])
def test_bad_kml(text, match):
    with pytest.raises(InputError, match=match):
        parse_kml(text, source="x.kml")


@pytest.mark.parametrize("doc, match", [
    ({"fileType": "Plan"}, "no \"geoFence\""),
    ({"fileType": "Mission"}, "not a QGroundControl plan"),
    ({"fileType": "Plan", "geoFence": {"circles": [{"circle": {"center": [47, 8], "radius": -1}}]}},
     "radius -1"),
    ({"fileType": "Plan", "geoFence": {"polygons": [{"inclusion": True, "polygon": [[98, 47], [98, 47.1],
                                                                                    [98.1, 47]]}]}},
     "look swapped"),
])
def test_bad_plan_fence(doc, match):
    with pytest.raises(InputError, match=match):
        parse_plan_fence(json.dumps(doc), source="x.plan")


# -- fuzzing: any text, and any JSON, gives a result or one of our errors, never a crash -----

json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=5) | st.dictionaries(
        st.sampled_from(["type", "features", "geometry", "coordinates", "properties", "buffer_m",
                         "fileType", "geoFence", "polygons", "circles", "polygon", "inclusion",
                         "circle", "center", "radius"]), kids, max_size=5),
    max_leaves=30)
geo_types = st.sampled_from(["FeatureCollection", "Feature", "Point", "LineString", "Polygon",
                             "MultiPolygon", "MultiPoint", "MultiLineString", "Plan"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(json_values, geo_types)
def test_fuzz_json_readers(value, kind):
    if isinstance(value, dict):
        value = {**value, "type": kind, "fileType": kind}
    text = json.dumps(value)
    for parse in (parse_geojson, parse_plan_fence):
        try:
            parse(text)
        except GBNNMissionError as err:
            assert str(err)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_fuzz_text_readers(text):
    for parse in (parse_geojson, parse_kml, parse_plan_fence):
        try:
            parse(text)
        except GBNNMissionError as err:
            assert str(err)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200)), min_size=0, max_size=6))
def test_fuzz_kml_coordinates(pts):
    coords = " ".join(f"{a},{b}" for a, b in pts)
    text = (f"<kml><Placemark><Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
            "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>")
    try:
        feats = parse_kml(text)
    except GBNNMissionError:
        return
    assert feats[0].geometry.is_valid and feats[0].geometry.area > 0
