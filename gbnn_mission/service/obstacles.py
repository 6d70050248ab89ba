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


def parse_layer(text: str, *, source: str, default_clearance: float) -> list[DynamicObstacle]:
    """A GeoJSON obstacle layer -> obstacles. A feature's id is its ``id`` member or
    ``properties.id`` (generated when it has neither); ``buffer_m`` is its clearance.
    Raises :class:`InputError` / :class:`GeometryError` naming the feature."""
    doc = parse_json(text, source=source, expect="a GeoJSON obstacle layer")
    # carry the Feature-level ids into the properties, which the reader keeps
    feats = doc.get("features") if isinstance(doc, dict) and doc.get("type") == "FeatureCollection" else None
    for f in (feats if isinstance(feats, list) else [doc] if isinstance(doc, dict) and doc.get("type") == "Feature" else []):
        if isinstance(f, dict) and "id" in f and isinstance(f.get("properties") or {}, dict):
            f["properties"] = {"id": f["id"], **(f.get("properties") or {})}
    out = []
    for feat in parse_geojson(json.dumps(doc), source=source):
        oid = feat.properties.get("id")
        oid = check_id(oid) if oid is not None else uuid.uuid4().hex[:12]
        out.append(DynamicObstacle(oid, feat.geometry, clearance_of(feat, default_clearance), source,
                                   str(feat.properties.get("name", ""))))
    if not out:
        raise InputError(f"{source}: the layer holds no obstacle geometry")
    return out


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
