"""The exporters' templates (.geojson, .kml, .plan) write what the dict-and-json.dumps writers
they replaced wrote: the references below are those writers, verbatim."""

import json
import math
import xml.etree.ElementTree as ET
from xml.sax.saxutils import escape as sax_escape

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import LineString, Point, mapping

from gbnn_mission.export.geofile import _command_name, _kml_geometry, render_geojson, render_kml
from gbnn_mission.export.layers import MapLayers
from gbnn_mission.export.qgc_plan import PlanFence, _p, render_plan
from gbnn_mission.export.waypoints import render_waypoints
from gbnn_mission.mission.items import Mission, MissionItem
from tests.export.golden_case import golden_plan


def ref_geojson(layers):
    feats = [{"type": "Feature", "properties": {"layer": "survey", "name": layers.name},
              "geometry": mapping(layers.survey)}]
    feats += [{"type": "Feature", "geometry": mapping(k.geometry),
               "properties": {"layer": "obstacle", "name": k.label, "clearance_m": k.clearance_m}}
              for k in layers.keepouts]
    if len(layers.track) >= 2:
        feats.append({"type": "Feature", "properties": {"layer": "track"},
                      "geometry": mapping(LineString(layers.track))})
    feats += [{"type": "Feature", "geometry": mapping(Point(lon, lat)),
               "properties": {"layer": "waypoint", "part": part, "seq": seq,
                              "command": _command_name(cmd), "z": z}}
              for part, seq, cmd, lat, lon, z in layers.waypoint_rows()]
    return json.dumps({"type": "FeatureCollection", "features": feats}, indent=1) + "\n"


def escape(text):
    """The standard library's XML escape, with " too (geofile.escape writes it for text and
    attribute values alike)."""
    return sax_escape(text, {'"': "&quot;"})


def ref_placemark(name, geom, data):
    ext = "".join(f'<Data name="{escape(k)}"><value>{escape(str(v))}</value></Data>'
                  for k, v in data.items())
    return (f"<Placemark><name>{escape(name)}</name><ExtendedData>{ext}</ExtendedData>"
            f"{_kml_geometry(geom)}</Placemark>")


def ref_kml(layers):
    marks = [ref_placemark(layers.name, layers.survey, {"layer": "survey"})]
    marks += [ref_placemark(k.label, k.geometry, {"layer": "obstacle", "role": "obstacle",
                                                   "clearance_m": k.clearance_m})
              for k in layers.keepouts]
    if len(layers.track) >= 2:
        marks.append(ref_placemark("track", LineString(layers.track), {"layer": "track"}))
    marks += [ref_placemark(f"part {part} item {seq}", Point(lon, lat),
                            {"layer": "waypoint", "command": _command_name(cmd), "z": z})
              for part, seq, cmd, lat, lon, z in layers.waypoint_rows()]
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">'
            f"<Document><name>{escape(layers.name)}</name>\n" + "\n".join(marks)
            + "\n</Document></kml>\n")


def ref_plan(mission, fence=PlanFence(), *, cruise_speed=1.0):
    home = mission.items[0]
    items = [{
        "type": "SimpleItem", "autoContinue": bool(it.autocontinue), "command": int(it.command),
        "doJumpId": it.seq, "frame": int(it.frame),
        "params": [_p(it.param1), _p(it.param2), _p(it.param3), _p(it.param4),
                   it.x / 1e7, it.y / 1e7, float(it.z)],
    } for it in mission.items[1:]]
    doc = {
        "fileType": "Plan", "version": 1, "groundStation": "gbnn-mission",
        "mission": {
            "version": 2, "firmwareType": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": mavlink.MAV_TYPE_SUBMARINE, "cruiseSpeed": cruise_speed,
            "hoverSpeed": cruise_speed, "plannedHomePosition": [home.x / 1e7, home.y / 1e7, float(home.z)],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "polygons": [{"inclusion": inc, "version": 1, "polygon": [[lat, lon] for lat, lon in poly]}
                         for inc, polys in ((True, fence.inclusion), (False, fence.exclusion))
                         for poly in polys],
            "circles": [{"inclusion": False, "version": 1,
                         "circle": {"center": [lat, lon], "radius": r}} for lat, lon, r in fence.circles],
        },
        "rallyPoints": {"version": 2, "points": [[lat, lon, alt] for lat, lon, alt in fence.rally]},
    }
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


def ref_waypoints(mission):
    def num(v):
        return "nan" if math.isnan(v) else format(float(v), ".9g")
    lines = ["QGC WPL 110"]
    for it in mission.items:
        lines.append("\t".join([
            str(it.seq), str(it.current), str(it.frame), str(it.command),
            num(it.param1), num(it.param2), num(it.param3), num(it.param4),
            f"{it.x / 1e7:.7f}", f"{it.y / 1e7:.7f}", num(it.z), str(it.autocontinue)]))
    return "\n".join(lines) + "\n"


def test_the_harbour_plan_in_every_format():
    plan = golden_plan()
    assert render_geojson(plan.layers) == ref_geojson(plan.layers)
    assert render_kml(plan.layers) == ref_kml(plan.layers)
    for m in plan.missions:
        assert render_plan(m, plan.fence, cruise_speed=0.8) == ref_plan(m, plan.fence, cruise_speed=0.8)
        assert render_waypoints(m) == ref_waypoints(m)


finite = st.floats(-1e6, 1e6, allow_nan=False)
param = st.floats(allow_infinity=False) | st.just(math.nan) | st.just(-math.nan) | st.integers(-5, 5)
item = st.builds(MissionItem, seq=st.just(0), frame=st.integers(0, 40), command=st.integers(0, 65535),
                 param1=param, param2=param, param3=param, param4=param,
                 x=st.integers(-900_000_000, 900_000_000), y=st.integers(-1_800_000_000, 1_800_000_000),
                 z=finite | st.integers(-50, 50), autocontinue=st.integers(0, 1))


@settings(max_examples=100, deadline=None)
@given(st.lists(item, min_size=1, max_size=6), st.integers(1, 3), st.text(max_size=6))
def test_random_missions(items, part, name):
    m = Mission.from_items(items, name=name or "m", meta={"part": part, "parts": 3})
    fence = PlanFence(((( -42.9, 147.3), (-42.8, 147.4), (-42.85, 147.35)),), (), ((-42.9, 147.3, 5.0),),
                      ((-42.9, 147.3, 0.0),))
    assert render_plan(m, fence) == ref_plan(m, fence)
    assert render_waypoints(m) == ref_waypoints(m)
    layers = MapLayers(name or "m", Point(147.3, -42.9).buffer(0.01), (), ((147.3, -42.9), (147.31, -42.91)),
                       (m,))
    assert render_geojson(layers) == ref_geojson(layers)
    assert render_kml(layers) == ref_kml(layers)


def test_kml_names_with_markup_characters_parse_back():
    name = 'bay "north" & <reef>'
    layers = MapLayers(name, Point(147.3, -42.9).buffer(0.01), (), ((147.3, -42.9), (147.31, -42.91)), ())
    doc = ET.fromstring(render_kml(layers))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert doc.find("k:Document/k:name", ns).text == name
    assert doc.find("k:Document/k:Placemark/k:name", ns).text == name
