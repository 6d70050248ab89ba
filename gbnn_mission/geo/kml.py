"""KML reader: Placemarks with Polygon (inner boundaries = holes), LineString, Point and
MultiGeometry. ``buffer_m`` and ``role`` come from ExtendedData (``Data`` or ``SimpleData``).
Parsed with defusedxml: a KML file is untrusted XML."""

from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import ParseError

import defusedxml.ElementTree as ET
from defusedxml import DefusedXmlException
from shapely.geometry import LineString, Point, Polygon

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.features import Feature, check_lonlat, check_valid, feature_label
from gbnn_mission.textio import read_text


def _local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _children(el, name: str):
    return [c for c in el if _local(c.tag) == name]


def _find(el, name: str):
    """Descendants named ``name`` (any namespace)."""
    return [c for c in el.iter() if _local(c.tag) == name]


def read_kml(path: str | Path) -> list[Feature]:
    """Read every Placemark of a KML file. Raises :class:`InputError` / :class:`GeometryError`."""
    return parse_kml(read_text(path), source=Path(path).name)


def parse_kml(text: str, *, source: str = "<kml>") -> list[Feature]:
    """Parse KML text into features (see :func:`read_kml`)."""
    try:
        root = ET.fromstring(text.encode("utf-8"))
    except ParseError as err:
        line, col = getattr(err, "position", (0, 0))
        raise InputError(f"{source}: invalid XML at line {line}, column {col}; check the file "
                         "is KML") from err
    except DefusedXmlException as err:
        raise InputError(f"{source}: refused XML feature ({type(err).__name__}); KML needs no "
                         "entities or DTDs") from err
    if _local(root.tag) != "kml":
        raise InputError(f"{source}: root element is <{_local(root.tag)}>, not <kml>")
    out = []
    for i, pm in enumerate(_find(root, "Placemark")):
        props = _properties(pm)
        label = feature_label(source, i, props)
        # MultiGeometry just nests these; a Polygon's rings are LinearRings, not LineStrings.
        for g in (g for g in pm.iter() if _local(g.tag) in ("Polygon", "LineString", "Point")):
            out.append(Feature(check_valid(_geometry(g, label), label), label, props))
    return out


def _properties(pm) -> dict:
    props = {}
    for name in _children(pm, "name"):
        props["name"] = (name.text or "").strip()
    for data in _find(pm, "Data"):
        vals = _children(data, "value")
        props[data.get("name", "")] = (vals[0].text or "").strip() if vals else ""
    for sd in _find(pm, "SimpleData"):
        props[sd.get("name", "")] = (sd.text or "").strip()
    return props


def _coords(el, label: str) -> list[tuple[float, float]]:
    cs = _find(el, "coordinates")
    if not cs or not (cs[0].text or "").strip():
        raise GeometryError(f"{label}: <{_local(el.tag)}> has no <coordinates>")
    pos = []
    for tup in cs[0].text.split():
        try:
            pos.append([float(v) for v in tup.split(",")])
        except ValueError:
            raise GeometryError(f"{label}: coordinate {tup!r} is not lon,lat[,alt]") from None
    return check_lonlat(pos, label)


def _ring(el, label: str):
    rings = _find(el, "LinearRing")
    if not rings:
        raise GeometryError(f"{label}: polygon boundary without a <LinearRing>")
    pts = _coords(rings[0], label)
    if len(pts) < 3:
        raise GeometryError(f"{label}: a polygon ring needs at least 3 positions")
    return pts


def _geometry(g, label: str):
    kind = _local(g.tag)
    if kind == "Point":
        return Point(_coords(g, label)[0])
    if kind == "LineString":
        pts = _coords(g, label)
        if len(pts) < 2:
            raise GeometryError(f"{label}: a LineString needs at least 2 positions")
        return LineString(pts)
    outer = _children(g, "outerBoundaryIs")
    if not outer:
        raise GeometryError(f"{label}: <Polygon> without <outerBoundaryIs>")
    holes = [_ring(b, label) for b in _children(g, "innerBoundaryIs")]
    return Polygon(_ring(outer[0], label), holes)
