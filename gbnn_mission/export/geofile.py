"""GeoJSON and KML of a planned survey: the track, the waypoints, the survey and the grown
obstacles (see :class:`MapLayers`)."""

from __future__ import annotations

import json
from xml.sax.saxutils import escape

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import LineString, Point, mapping

from gbnn_mission.export.layers import MapLayers


def _command_name(cmd: int) -> str:
    e = mavlink.enums["MAV_CMD"].get(cmd)
    return e.name if e is not None else str(cmd)


def render_geojson(layers: MapLayers) -> str:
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


def _kml_coords(coords) -> str:
    return " ".join(f"{x:.7f},{y:.7f}" for x, y, *_ in coords)


def _kml_geometry(geom) -> str:
    kind = geom.geom_type
    if kind == "Polygon":
        inner = "".join(f"<innerBoundaryIs><LinearRing><coordinates>{_kml_coords(r.coords)}"
                        "</coordinates></LinearRing></innerBoundaryIs>" for r in geom.interiors)
        return (f"<Polygon><outerBoundaryIs><LinearRing><coordinates>"
                f"{_kml_coords(geom.exterior.coords)}</coordinates></LinearRing></outerBoundaryIs>"
                f"{inner}</Polygon>")
    if kind == "LineString":
        return f"<LineString><coordinates>{_kml_coords(geom.coords)}</coordinates></LineString>"
    if kind == "Point":
        return f"<Point><coordinates>{_kml_coords(geom.coords)}</coordinates></Point>"
    return "<MultiGeometry>" + "".join(_kml_geometry(g) for g in geom.geoms) + "</MultiGeometry>"


def _placemark(name: str, geom, data: dict) -> str:
    ext = "".join(f'<Data name="{escape(k)}"><value>{escape(str(v))}</value></Data>'
                  for k, v in data.items())
    return (f"<Placemark><name>{escape(name)}</name><ExtendedData>{ext}</ExtendedData>"
            f"{_kml_geometry(geom)}</Placemark>")


def render_kml(layers: MapLayers) -> str:
    marks = [_placemark(layers.name, layers.survey, {"layer": "survey"})]
    marks += [_placemark(k.label, k.geometry, {"layer": "obstacle", "role": "obstacle",
                                                "clearance_m": k.clearance_m})
              for k in layers.keepouts]
    if len(layers.track) >= 2:
        marks.append(_placemark("track", LineString(layers.track), {"layer": "track"}))
    marks += [_placemark(f"part {part} item {seq}", Point(lon, lat),
                         {"layer": "waypoint", "command": _command_name(cmd), "z": z})
              for part, seq, cmd, lat, lon, z in layers.waypoint_rows()]
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">'
            f"<Document><name>{escape(layers.name)}</name>\n" + "\n".join(marks)
            + "\n</Document></kml>\n")
