"""Reader of a QGroundControl ``.plan`` geoFence: inclusion polygons are the survey, exclusion
polygons and circles are obstacles. QGC writes positions as [lat, lon] (not GeoJSON's order)."""

from __future__ import annotations

import math
from pathlib import Path

from shapely.geometry import Point, Polygon

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.features import Feature, check_lonlat, check_valid
from gbnn_mission.textio import parse_json, read_text


def read_plan_fence(path: str | Path) -> list[Feature]:
    """Features of a .plan's geoFence: role ``survey`` (inclusion polygons) or ``obstacle``
    (exclusion polygons; circles as a Point with ``radius_m``). Raises :class:`InputError`."""
    return parse_plan_fence(read_text(path), source=Path(path).name)


def parse_plan_fence(text: str, *, source: str = "<plan>") -> list[Feature]:
    doc = parse_json(text, source=source, expect="a QGroundControl .plan")
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise InputError(f"{source}: not a QGroundControl plan (\"fileType\" is not \"Plan\")")
    fence = doc.get("geoFence")
    if not isinstance(fence, dict):
        raise InputError(f"{source}: the plan has no \"geoFence\" section; draw the survey as an "
                         "inclusion fence polygon in QGroundControl")
    out = []
    for i, p in enumerate(_list(fence, "polygons", source)):
        label = f"{source}, geoFence polygon {i}"
        if not isinstance(p, dict) or not isinstance(p.get("polygon"), list):
            raise InputError(f"{label}: expected {{\"inclusion\": ..., \"polygon\": [[lat, lon], ...]}}")
        pts = check_lonlat([_swap(v, label) for v in p["polygon"]], label)
        if len(pts) < 3:
            raise GeometryError(f"{label}: a fence polygon needs at least 3 vertices")
        role = "survey" if p.get("inclusion", True) else "obstacle"
        out.append(Feature(check_valid(Polygon(pts), label), label, {"role": role}))
    for i, c in enumerate(_list(fence, "circles", source)):
        label = f"{source}, geoFence circle {i}"
        circ = c.get("circle") if isinstance(c, dict) else None
        if not isinstance(circ, dict) or "center" not in circ or "radius" not in circ:
            raise InputError(f"{label}: expected {{\"circle\": {{\"center\": [lat, lon], \"radius\": m}}}}")
        r = circ["radius"]
        if not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise InputError(f"{label}: radius {r!r} must be a positive number of metres")
        if c.get("inclusion", False):
            raise GeometryError(f"{label}: inclusion circles are not supported as a survey; draw "
                                "the survey as an inclusion polygon")
        (pt,) = check_lonlat([_swap(circ["center"], label)], label)
        out.append(Feature(Point(pt), label, {"role": "obstacle", "radius_m": float(r)}))
    return out


def _list(fence: dict, key: str, source: str) -> list:
    v = fence.get(key, [])
    if not isinstance(v, list):
        raise InputError(f"{source}: geoFence \"{key}\" must be a list")
    return v


def _swap(v, label: str):
    if not isinstance(v, list) or len(v) < 2:
        raise GeometryError(f"{label}: vertex {v!r} is not [lat, lon]")
    return [v[1], v[0]]
