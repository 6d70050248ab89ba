"""What the readers hand over: features (a lon/lat geometry, its properties and a label naming
where it came from), and the lon/lat and geometry checks shared by every reader."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import shapely
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import GeometryError, InputError


@dataclass(frozen=True)
class Feature:
    """One input feature. ``geometry`` is shapely in WGS84 lon/lat (x = lon, y = lat);
    ``label`` names it for messages, e.g. ``"obstacles.geojson, feature 2 ('pier')"``."""

    geometry: BaseGeometry
    label: str
    properties: dict = field(default_factory=dict, compare=False)

    @property
    def role(self) -> str:
        return str(self.properties.get("role", "")).lower()


def feature_label(source: str, index: int, properties: dict) -> str:
    name = properties.get("name")
    return f"{source}, feature {index}" + (f" ({name!r})" if name not in (None, "") else "")


def check_lonlat(coords, label: str) -> list[tuple[float, float]]:
    """Validate a sequence of (lon, lat[, alt]) positions; return them as (lon, lat) floats.

    Raises :class:`GeometryError` naming ``label`` and the position when a value is not a number,
    looks like projected metres, or looks like (lat, lon) swapped.
    """
    out = []
    for i, pos in enumerate(coords):
        if not isinstance(pos, (list, tuple)) or len(pos) < 2:
            raise GeometryError(f"{label}: position {i} is {pos!r}; a position is [lon, lat]")
        lon, lat = pos[0], pos[1]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in (lon, lat)):
            raise GeometryError(f"{label}: position {i} {list(pos[:2])!r} is not two finite numbers")
        lon, lat = float(lon), float(lat)
        if abs(lon) > 180.0 or abs(lat) > 180.0:
            raise GeometryError(
                f"{label}: position {i} ({lon:g}, {lat:g}) is not lon/lat degrees (it looks like "
                "projected metres); reproject the file to WGS84 lon/lat (EPSG:4326) first")
        if abs(lat) > 90.0:
            raise GeometryError(
                f"{label}: position {i} has latitude {lat:g}, beyond +-90; the coordinates look "
                "swapped: GeoJSON and KML write [longitude, latitude], in that order")
        out.append((lon, lat))
    return out


_WHERE = re.compile(r"\[\s*(-?[\d.eE+-]+)\s+(-?[\d.eE+-]+)\s*\]")


def check_valid(geom: BaseGeometry, label: str) -> BaseGeometry:
    """Raise :class:`GeometryError` if ``geom`` is empty or invalid (e.g. self-intersecting),
    saying where (lon, lat) and how to fix it."""
    if geom.is_empty:
        raise GeometryError(f"{label}: the geometry is empty")
    if not geom.is_valid:
        reason = shapely.is_valid_reason(geom)
        m = _WHERE.search(reason)
        where = f" at lon {float(m.group(1)):.7f}, lat {float(m.group(2)):.7f}" if m else ""
        kind = reason.split("[")[0].strip() or "invalid geometry"
        raise GeometryError(
            f"{label}: {kind.lower()}{where}; fix the ring so it does not cross itself "
            "(e.g. reorder its vertices, or split it into separate polygons)")
    if geom.geom_type in ("Polygon", "MultiPolygon") and geom.area <= 0.0:
        raise GeometryError(f"{label}: the polygon has no area (all its points are on a line)")
    return geom


def clearance_of(feature: Feature, default: float) -> float:
    """The feature's ``buffer_m`` property, or ``default``. Raises :class:`InputError` if it is
    not a non-negative number."""
    value = feature.properties.get("buffer_m")
    if value is None:
        return float(default)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{feature.label}: buffer_m {value!r} is not a number of metres") from None
    if not math.isfinite(v) or v < 0.0:
        raise InputError(f"{feature.label}: buffer_m {value!r} must be a finite number >= 0 metres")
    return v
