"""GeoJSON and KML of a planned survey: the track, the waypoints, the survey and the grown
obstacles (see :class:`MapLayers`)."""

from __future__ import annotations

from shapely.geometry import mapping

from gbnn_mission.export import jsontext
from gbnn_mission.export.layers import MapLayers
from gbnn_mission.mission import mavcodes


def escape(text: str) -> str:
    """``text`` for KML text and attribute values: &, <, > and " escaped (xml.sax.saxutils's
    escape leaves " alone, which would end an attribute value)."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _command_name(cmd: int) -> str:
    return mavcodes.enum_name("MAV_CMD", cmd) or str(cmd)


def render_geojson(layers: MapLayers) -> str:
    feats = [{"type": "Feature", "properties": {"layer": "survey", "name": layers.name},
              "geometry": jsontext.geometry(mapping(layers.survey))}]
    feats += [{"type": "Feature", "geometry": jsontext.geometry(mapping(k.geometry)),
               "properties": {"layer": "obstacle", "name": k.label, "clearance_m": k.clearance_m}}
              for k in layers.keepouts]
    if len(layers.track) >= 2:
        feats.append({"type": "Feature", "properties": {"layer": "track"},
                      "geometry": {"type": "LineString", "coordinates": jsontext.positions(layers.track)}})
    feats = [jsontext.Raw(jsontext.dumps(f, indent=1)) for f in feats]
    feats += _waypoint_features(layers.waypoint_rows())
    return jsontext.dumps({"type": "FeatureCollection", "features": jsontext.array(feats)}, indent=1) + "\n"


def _waypoint_features(rows) -> list[jsontext.Raw]:
    """Each waypoint (part, seq, command, lat, lon, z) as the Feature (a Point; part, seq,
    command name, z) that json.dumps(indent=1) writes: one template per waypoint, a finite float
    written as its repr (json.dumps' text for it) in place."""
    j, r = jsontext.scalar_text, float.__repr__
    names: dict[int, str] = {}
    out = []
    for part, seq, cmd, lat, lon, z in rows:
        name = names.get(cmd)
        if name is None:
            name = names[cmd] = j(_command_name(cmd))
        lon, lat = float(lon), float(lat)
        out.append(jsontext.Raw(
            '{\n "type": "Feature",\n "geometry": {\n  "type": "Point",\n  "coordinates": [\n   '
            f'{r(lon) if lon - lon == 0.0 else j(lon)},\n   {r(lat) if lat - lat == 0.0 else j(lat)}\n  ]\n'
            ' },\n "properties": {\n  "layer": "waypoint",\n'
            f'  "part": {int.__repr__(part) if type(part) is int else j(part)},\n'
            f'  "seq": {int.__repr__(seq) if type(seq) is int else j(seq)},\n  "command": {name},\n'
            f'  "z": {r(z) if type(z) is float and z - z == 0.0 else j(z)}\n }}\n}}'))
    return out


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


def _data(data: dict) -> str:
    return "".join(f'<Data name="{escape(k)}"><value>{escape(str(v))}</value></Data>'
                   for k, v in data.items())


def _placemark(name: str, geom, data: dict) -> str:
    ext = _data(data)
    return (f"<Placemark><name>{escape(name)}</name><ExtendedData>{ext}</ExtendedData>"
            f"{_kml_geometry(geom)}</Placemark>")


def render_kml(layers: MapLayers) -> str:
    marks = [_placemark(layers.name, layers.survey, {"layer": "survey"})]
    marks += [_placemark(k.label, k.geometry, {"layer": "obstacle", "role": "obstacle",
                                                "clearance_m": k.clearance_m})
              for k in layers.keepouts]
    if len(layers.track) >= 2:
        marks.append(f"<Placemark><name>track</name><ExtendedData>{_data({'layer': 'track'})}"
                     f"</ExtendedData><LineString><coordinates>{_kml_coords(layers.track)}"
                     "</coordinates></LineString></Placemark>")
    # waypoints: _placemark's text for a Point, without a shapely object per waypoint
    names: dict[int, str] = {}
    for part, seq, cmd, lat, lon, z in layers.waypoint_rows():
        name = names.get(cmd)
        if name is None:
            name = names[cmd] = escape(_command_name(cmd))
        marks.append(f'<Placemark><name>part {part} item {seq}</name><ExtendedData><Data name="layer">'
                     f'<value>waypoint</value></Data><Data name="command"><value>{name}</value></Data>'
                     f'<Data name="z"><value>{escape(str(z))}</value></Data></ExtendedData><Point>'
                     f"<coordinates>{lon:.7f},{lat:.7f}</coordinates></Point></Placemark>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">'
            f"<Document><name>{escape(layers.name)}</name>\n" + "\n".join(marks)
            + "\n</Document></kml>\n")
