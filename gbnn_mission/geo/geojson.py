"""GeoJSON reader (RFC 7946: WGS84 lon/lat): FeatureCollection, Feature, or a bare geometry."""

from __future__ import annotations

from pathlib import Path

from shapely.geometry import (
    LineString,
    MultiLineString,
    MultiPoint,
    MultiPolygon,
    Point,
    Polygon,
)

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.features import Feature, check_lonlat, check_valid, feature_label
from gbnn_mission.textio import parse_json, read_text

_GEOMETRY_TYPES = ("Point", "MultiPoint", "LineString", "MultiLineString", "Polygon", "MultiPolygon",
                   "GeometryCollection")


def read_geojson(path: str | Path) -> list[Feature]:
    """Read every feature of a GeoJSON file. Raises :class:`InputError` / :class:`GeometryError`
    naming the file, the feature and how to fix it."""
    return parse_geojson(read_text(path), source=Path(path).name)


def parse_geojson(text: str, *, source: str = "<geojson>") -> list[Feature]:
    """Parse GeoJSON text into features (see :func:`read_geojson`)."""
    doc = parse_json(text, source=source, expect="GeoJSON")
    if not isinstance(doc, dict) or "type" not in doc:
        raise InputError(f"{source}: not a GeoJSON object (no \"type\"); expected a "
                         "FeatureCollection, a Feature or a geometry")
    kind = doc["type"]
    if kind == "FeatureCollection":
        feats = doc.get("features")
        if not isinstance(feats, list):
            raise InputError(f"{source}: FeatureCollection without a \"features\" list")
        raw = feats
    elif kind == "Feature":
        raw = [doc]
    elif kind in _GEOMETRY_TYPES:
        raw = [{"type": "Feature", "properties": {}, "geometry": doc}]
    else:
        raise InputError(f"{source}: GeoJSON type {kind!r} is not a FeatureCollection, Feature or "
                         "geometry")
    out = []
    for i, f in enumerate(raw):
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise InputError(f"{source}, feature {i}: not a GeoJSON Feature object")
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"{source}, feature {i}: \"properties\" must be an object")
        label = feature_label(source, i, props)
        geom = f.get("geometry")
        if geom is None:
            continue  # RFC 7946 allows unlocated features; there is nothing to grid
        out.append(Feature(check_valid(_geometry(geom, label), label), label, props))
    return out


def _geometry(g, label: str):
    if not isinstance(g, dict) or "type" not in g:
        raise InputError(f"{label}: \"geometry\" is not a GeoJSON geometry object")
    kind = g["type"]
    if kind == "GeometryCollection":
        raise GeometryError(f"{label}: GeometryCollection is not supported; write one feature per "
                            "geometry")
    coords = g.get("coordinates")
    if coords is None and kind in _GEOMETRY_TYPES:
        raise GeometryError(f"{label}: the {kind} has no \"coordinates\"; write them as RFC 7946 "
                            "does, e.g. a Point's [lon, lat]")
    try:
        if kind == "Point":
            return Point(check_lonlat([coords], label)[0])
        if kind == "MultiPoint":
            return MultiPoint(check_lonlat(coords, label))
        if kind == "LineString":
            return _line(coords, label)
        if kind == "MultiLineString":
            return MultiLineString([_line(c, label) for c in _seq(coords, label)])
        if kind == "Polygon":
            return _polygon(coords, label)
        if kind == "MultiPolygon":
            return MultiPolygon([_polygon(c, label) for c in _seq(coords, label)])
    except (TypeError, ValueError) as err:
        raise GeometryError(f"{label}: malformed {kind} coordinates ({err})") from err
    raise InputError(f"{label}: unknown geometry type {kind!r}; use Polygon, MultiPolygon, "
                     "LineString or Point")


def _seq(coords, label: str) -> list:
    if not isinstance(coords, list) or not coords:
        raise GeometryError(f"{label}: \"coordinates\" must be a non-empty list")
    return coords


def _line(coords, label: str) -> LineString:
    pts = check_lonlat(_seq(coords, label), label)
    if len(pts) < 2:
        raise GeometryError(f"{label}: a LineString needs at least 2 positions")
    return LineString(pts)


def _polygon(rings, label: str) -> Polygon:
    rings = [check_lonlat(_seq(r, label), label) for r in _seq(rings, label)]
    for k, r in enumerate(rings):
        if len(r) < 4 or r[0] != r[-1]:
            raise GeometryError(f"{label}: ring {k} must be closed (first position repeated last) "
                                "and have at least 4 positions")
    return Polygon(rings[0], rings[1:])
