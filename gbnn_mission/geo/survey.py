"""The Survey value: the area to cover and the obstacles to keep clear of, in WGS84 lon/lat.

>>> s = Survey.from_file("gbnn_mission/examples/harbour.survey.geojson",
...                      obstacles=["gbnn_mission/examples/harbour.obstacles.geojson"])
>>> s.area.geom_type, len(s.obstacles) > 0
('Polygon', True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import GeometryError, InputError, ParameterError
from gbnn_mission.geo.features import Feature, clearance_of
from gbnn_mission.geo.geojson import read_geojson
from gbnn_mission.geo.qgcfence import read_plan_fence


def read_kml(path):
    """geo/kml.py's reader, imported when a KML is read (its XML parser, defusedxml, is ~10 ms
    of a start-up that reads GeoJSON)."""
    from gbnn_mission.geo import kml
    return kml.read_kml(path)


_READERS = {".geojson": read_geojson, ".json": read_geojson, ".kml": read_kml,
            ".plan": read_plan_fence}


@dataclass(frozen=True)
class Obstacle:
    """An obstacle in lon/lat and the clearance (metres) to keep around it; ``cause`` says what it
    is for the map ("obstacle", a chart class such as "LNDARE (land)", "shallow water"...)."""

    geometry: BaseGeometry
    clearance_m: float
    label: str
    cause: str = "obstacle"


@dataclass(frozen=True)
class Survey:
    """The survey area (Polygon or MultiPolygon, holes are islands) and its obstacles, lon/lat."""

    area: Polygon | MultiPolygon
    obstacles: tuple[Obstacle, ...] = ()
    name: str = "survey"
    #: clearance (m) kept from the survey's holes (islands) and obstacles without ``buffer_m``.
    clearance_m: float = 0.0
    #: what the readers said about their inputs (a chart's classes taken: geo/charts.py)
    inputs: tuple[str, ...] = ()

    @property
    def representative_lonlat(self) -> tuple[float, float]:
        c = self.area.centroid
        return (float(c.x), float(c.y))

    def with_obstacles(self, extra: Iterable[Obstacle]) -> "Survey":
        return Survey(self.area, self.obstacles + tuple(extra), self.name, self.clearance_m, self.inputs)

    @classmethod
    def from_features(cls, features: list[Feature], *, name: str, clearance: float = 0.0,
                      obstacle_features: Iterable[Feature] = ()) -> "Survey":
        """Survey polygons are the features without ``role: obstacle``; the rest are obstacles.
        Raises :class:`GeometryError` if no survey polygon is found."""
        areas, obstacles = [], []
        for f in features:
            if f.role == "obstacle":
                obstacles.append(_obstacle(f, clearance))
            elif f.geometry.geom_type in ("Polygon", "MultiPolygon"):
                areas.append(f.geometry)
            else:
                raise GeometryError(
                    f"{f.label}: a {f.geometry.geom_type} cannot be a survey area; give it the "
                    "property \"role\": \"obstacle\" or move it to an --obstacles file")
        if not areas:
            raise GeometryError(f"{name}: no survey polygon found; the survey file needs a Polygon "
                                "or MultiPolygon (a .plan needs an inclusion fence polygon)")
        area = shapely.union_all(areas) if len(areas) > 1 else areas[0]
        obstacles += [_obstacle(f, clearance) for f in obstacle_features]
        return cls(area, tuple(obstacles), name, float(clearance))

    @classmethod
    def from_file(cls, path: str | Path, *, obstacles: Iterable[str | Path] = (),
                  clearance: float = 0.0, keel_safe_depth: float = 0.0) -> "Survey":
        """Read a survey (``.geojson``/``.json``, ``.kml`` or QGC ``.plan``) and obstacle layers
        (GeoJSON, KML, or any vector format GDAL reads: Shapefile, GeoPackage, an S-57 chart...,
        geo/charts.py). ``clearance`` (m) applies to obstacles without a ``buffer_m``;
        ``keel_safe_depth`` (m): a chart's depth areas shallower than this are obstacles.

        Raises :class:`InputError` (unreadable, unknown extension), :class:`GeometryError`
        (invalid geometry, not lon/lat) or :class:`ParameterError` (bad clearance).
        """
        if not math.isfinite(clearance) or clearance < 0:
            raise ParameterError(f"--clearance {clearance!r} must be a finite number >= 0 metres")
        path = Path(path)
        feats = read_features(path)
        obs, said = [], []
        for op in obstacles:
            op = Path(op)
            if op.suffix.lower() == ".plan":
                raise InputError(f"{op}: obstacle layers are GeoJSON, KML or a GDAL vector format; a .plan "
                                 "can only be the survey (its exclusion fences become obstacles)")
            if op.suffix.lower() in _READERS:
                layer = read_features(op)
            else:
                from gbnn_mission.geo.charts import read_vector  # pyogrio (GDAL): only for such files
                got = read_vector(op, keel_safe_depth=keel_safe_depth)
                layer = list(got.features)
                said.append(got.describe(op.name))
            for f in layer:
                obs.append(f if f.role == "obstacle" else Feature(f.geometry, f.label,
                                                                  {**f.properties, "role": "obstacle"}))
        s = cls.from_features(feats, name=path.name, clearance=clearance, obstacle_features=obs)
        return Survey(s.area, s.obstacles, s.name, s.clearance_m, tuple(said)) if said else s


def read_features(path: Path) -> list[Feature]:
    """Features of a GeoJSON, KML or .plan file, by extension."""
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(f"{path}: unknown extension {path.suffix!r}; use .geojson, .json, .kml "
                         "or .plan")
    return reader(path)


def _obstacle(f: Feature, default: float) -> Obstacle:
    # A .plan exclusion circle's radius is part of the obstacle: clearance adds to it.
    radius = float(f.properties.get("radius_m", 0.0))
    return Obstacle(f.geometry, clearance_of(f, default) + radius, f.label,
                    str(f.properties.get("cause") or "obstacle"))
