"""Dynamic obstacles: what arrives while the vehicle is under way (HTTP API, a watched folder,
the vehicle's own sonar), each with an id, a clearance and where it came from."""

from __future__ import annotations

import json
import math
import uuid
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, mapping, shape

from gbnn_mission.errors import InputError
from gbnn_mission.geo.features import clearance_of
from gbnn_mission.geo.geojson import parse_geojson
from gbnn_mission.textio import parse_json

#: Ids are echoed in URLs and file names of the state folder: keep them tame.
_ID_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.")


@dataclass(frozen=True)
class DynamicObstacle:
    id: str
    geometry: object        # shapely, lon/lat
    clearance_m: float
    source: str             # "api", "folder:NAME", "sonar"
    label: str = ""

    def to_feature(self) -> dict:
        return {"type": "Feature", "id": self.id, "geometry": mapping(self.geometry),
                "properties": {"id": self.id, "buffer_m": self.clearance_m, "source": self.source,
                               "name": self.label}}


def check_id(oid) -> str:
    oid = str(oid)
    if not oid or len(oid) > 64 or set(oid) - _ID_CHARS:
        raise InputError(f"obstacle id {oid!r} must be 1-64 characters of letters, digits, '-', '_', '.'")
    return oid


def parse_layer(text: str, *, source: str, default_clearance: float,
                max_buffer_m: float = math.inf) -> list[DynamicObstacle]:
    """A GeoJSON obstacle layer -> obstacles. A feature's id is its ``id`` member or
    ``properties.id`` (generated when it has neither); ``buffer_m`` is its clearance, a JSON
    number (``"5"``, a string, is refused: a sender that quotes numbers may mean something else),
    at most ``max_buffer_m`` (see :func:`buffer_limit`), ``default_clearance`` when absent.
    Raises :class:`InputError` / :class:`GeometryError` naming the feature."""
    doc = parse_json(text, source=source, expect="a GeoJSON obstacle layer")
    # carry the Feature-level ids into the properties, which the reader keeps
    feats = doc.get("features") if isinstance(doc, dict) and doc.get("type") == "FeatureCollection" else None
    for f in (feats if isinstance(feats, list) else [doc] if isinstance(doc, dict) and doc.get("type") == "Feature" else []):
        if isinstance(f, dict) and "id" in f and isinstance(f.get("properties") or {}, dict):
            f["properties"] = {"id": f["id"], **(f.get("properties") or {})}
    out = []
    for feat in parse_geojson(json.dumps(doc), source=source):
        value = feat.properties.get("buffer_m")
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise InputError(f"{feat.label}: buffer_m {json.dumps(value)} is not a JSON number; give the "
                             f"clearance in metres as a number, without quotes (e.g. \"buffer_m\": 5)")
        oid = feat.properties.get("id")
        oid = check_id(oid) if oid is not None else uuid.uuid4().hex[:12]
        clearance = clearance_of(feat, default_clearance)
        if clearance > max_buffer_m:
            given = (f"buffer_m {value:g} m" if value is not None
                     else f"its default clearance {clearance:g} m (service.obstacle_clearance_m)")
            raise InputError(f"{feat.label} (id {oid!r}): {given} is over the {max_buffer_m:g} m an obstacle's "
                             f"clearance may be (service.max_buffer_m; by default a quarter of the survey's "
                             f"smaller extent); give a smaller buffer_m, or draw the area it should close off")
        out.append(DynamicObstacle(oid, feat.geometry, clearance, source, str(feat.properties.get("name", ""))))
    if not out:
        raise InputError(f"{source}: the layer holds no obstacle geometry")
    return out


def default_max_buffer_m(grid) -> float:
    """A quarter of the survey area's smaller extent (the shorter side of its minimum rotated
    rectangle, so the figure does not depend on how the survey lies): the largest clearance the
    service takes by default. Half the extent would let one point in the middle close the whole
    width; a quarter leaves at least half of it, whatever the obstacle's place."""
    ring = np.asarray(shapely.minimum_rotated_rectangle(grid.area_m).exterior.coords)
    sides = np.hypot(*np.diff(ring[:3], axis=0).T)
    return 0.25 * float(sides.min())


def buffer_limit(sv, grid) -> float:
    """The largest ``buffer_m`` the service takes: ``sv.max_buffer_m`` (a
    :class:`~gbnn_mission.service.config.ServiceSection`) when set, else
    :func:`default_max_buffer_m`, and never below the service's own default clearance."""
    if sv.max_buffer_m is not None:
        return float(sv.max_buffer_m)
    return max(default_max_buffer_m(grid), sv.obstacle_clearance_m)


def check_count(items, layer, *, limit: int, source: str, replacing: str | None = None) -> None:
    """Raise :class:`InputError` if adding ``layer`` to ``items`` ({id: DynamicObstacle}, the
    obstacles stored; those of source ``replacing`` are about to go) makes more than ``limit``
    obstacles from the API and the watched folder (the vehicle's sonar contacts do not count: a
    long survey gathers many, and the operator must still be able to add one)."""
    kept = {k for k, o in items.items() if o.source != "sonar" and o.source != replacing}
    total = len(kept | {o.id for o in layer})
    if total > limit:
        raise InputError(f"{source}: {len(layer)} obstacle(s) would make {total} obstacles, over the "
                         f"{limit} allowed (service.max_obstacles); remove some (DELETE /api/obstacles/ID, "
                         f"or their file from the watched folder) or merge them into fewer features")


def outside_survey(grid, o: DynamicObstacle) -> bool:
    """True when obstacle ``o`` grown by its clearance is wholly outside the survey area: it can
    block no cell, so it is stored (a later transit is planned around it) but asks for no replan."""
    d = float(grid.area_m.distance(grid.geometry_to_metres(o.geometry)))
    return not d <= o.clearance_m  # a position that does not project (inf, nan) is far away too


def needs_replan(grid, touched) -> bool:
    """True if a change of obstacles ``touched`` (added or removed) may change the plan: one of
    them is not wholly outside the survey area (:func:`outside_survey`)."""
    return any(not outside_survey(grid, o) for o in touched)


def survey_share(grid, covered: np.ndarray) -> float:
    """The share of the survey's own navigable cells ``covered`` ([y, x] bool): the coverage
    figure when obstacles leave no cell to reach (covered / reachable would be 0 / 0)."""
    base = grid.navigable
    n = int(base.sum())
    return float((covered & base).sum() / n) if n else 0.0


def nothing_navigable(grid, covered: np.ndarray) -> str:
    """What the service says when the obstacles leave none of the survey's cells navigable."""
    return (f"the obstacles leave none of the survey's {int(grid.navigable.sum())} navigable cells free: "
            f"nothing can be covered while they stand ({survey_share(grid, covered):.1%} of the survey is "
            f"covered, not 100%); remove one (DELETE /api/obstacles/ID) to go on")


def collection(obstacles) -> dict:
    return {"type": "FeatureCollection", "features": [o.to_feature() for o in obstacles]}


def from_collection(doc: dict) -> list[DynamicObstacle]:
    """Inverse of :func:`collection` (the state folder's obstacles.geojson)."""
    return [DynamicObstacle(f["id"], shape(f["geometry"]), float(f["properties"]["buffer_m"]),
                            f["properties"]["source"], f["properties"].get("name", ""))
            for f in doc.get("features", [])]


def sonar_points(e: float, n: float, heading_deg: float, msg) -> list[tuple[float, float]]:
    """OBSTACLE_DISTANCE -> contact points in projected metres (E, N).

    ``distances[i]`` (cm) is the range at angle ``angle_offset + i * increment`` (degrees,
    clockwise, from the vehicle's heading in MAV_FRAME_BODY_FRD; from north in a NED/earth
    frame). UINT16_MAX means unknown, ``max_distance + 1`` nothing within range; both, and
    readings below ``min_distance``, give no contact.
    """
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    inc = msg.increment_f if getattr(msg, "increment_f", 0) else float(msg.increment)
    body = msg.frame in (mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_BODY_OFFSET_NED)
    base = heading_deg if body else 0.0
    pts = []
    for i, d in enumerate(msg.distances):
        if d == 65535 or d > msg.max_distance or d < msg.min_distance or (inc == 0 and i > 0):
            continue
        b = math.radians(base + msg.angle_offset + i * inc)
        r = d / 100.0
        pts.append((e + r * math.sin(b), n + r * math.cos(b)))
    return pts


def sonar_obstacle(points_lonlat: np.ndarray, clearance_m: float) -> DynamicObstacle:
    """A sonar contact cluster as one obstacle (points with the sonar clearance)."""
    geom = MultiPoint([tuple(p) for p in points_lonlat])
    return DynamicObstacle("sonar-" + uuid.uuid4().hex[:8], shapely.normalize(geom), clearance_m, "sonar")
