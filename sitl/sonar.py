"""A simulated scanning sonar: OBSTACLE_DISTANCE from obstacle polygons given in lon/lat.

Rays are cast every ``increment_deg`` from north, clockwise (MAV_FRAME_GLOBAL: north-aligned, as
the MAVLink message defines for that frame). A sector with nothing within range reports
``max_distance + 1`` cm (MAVLink's "no obstacle"); inside an obstacle every sector reports 0.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

from sitl.geo import LocalFrame

SECTORS = 72  # OBSTACLE_DISTANCE carries 72 distances


class Sonar:
    def __init__(self, frame: LocalFrame, *, max_range_m: float = 30.0, min_range_m: float = 0.2,
                 increment_deg: int = 5):
        if increment_deg * SECTORS < 360:
            raise ValueError(f"increment {increment_deg} deg x {SECTORS} sectors does not cover 360 deg")
        self.frame = frame
        self.max_range_m, self.min_range_m, self.increment_deg = max_range_m, min_range_m, increment_deg
        self.polygons_lonlat: list[Polygon] = []
        self._local: list[Polygon] = []

    def add(self, ring_lonlat) -> int:
        """Add an obstacle: a shapely Polygon or a sequence of (lon, lat); returns its index."""
        poly = ring_lonlat if isinstance(ring_lonlat, Polygon) else Polygon(ring_lonlat)
        if not poly.is_valid or poly.is_empty:
            raise ValueError(f"obstacle polygon is invalid: {shapely.is_valid_reason(poly)}")
        self.polygons_lonlat.append(poly)
        self._local.append(Polygon([self.frame.to_en(lat, lon) for lon, lat in poly.exterior.coords]))
        return len(self.polygons_lonlat) - 1

    def clear(self) -> None:
        self.polygons_lonlat.clear()
        self._local.clear()

    def inside(self, east: float, north: float) -> bool:
        p = shapely.Point(east, north)
        return any(poly.covers(p) for poly in self._local)

    def scan(self, east: float, north: float) -> list[int]:
        """72 distances in cm (unused sectors beyond 360 deg are UINT16_MAX, "unknown")."""
        far = int(round(self.max_range_m * 100)) + 1
        out = [far] * SECTORS
        n = min(SECTORS, int(math.ceil(360 / self.increment_deg)))
        for k in range(n, SECTORS):
            out[k] = 65535
        if not self._local:
            return out
        if self.inside(east, north):
            return [0] * n + out[n:]
        ang = np.radians(np.arange(n) * self.increment_deg)
        ends = np.stack([east + self.max_range_m * np.sin(ang), north + self.max_range_m * np.cos(ang)], axis=1)
        rays = shapely.linestrings([[(east, north), tuple(e)] for e in ends])
        walls = shapely.union_all([p.boundary for p in self._local])
        hits = shapely.intersection(rays, walls)
        origin = shapely.Point(east, north)
        for k, h in enumerate(hits):
            if not h.is_empty:
                d = max(self.min_range_m, origin.distance(h))
                out[k] = int(round(d * 100))
        return out
