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
        n = min(SECTORS, int(math.ceil(360 / increment_deg)))
        ang = np.radians(np.arange(n) * increment_deg)
        #: each ray's end relative to the sonar (east, north), metres
        self._ray_ends = self.max_range_m * np.stack([np.sin(ang), np.cos(ang)], axis=1)
        self._walls = None     # every obstacle's boundary, one geometry (made when obstacles change)
        self._bounds = None    # (min e, min n, max e, max n) of the walls

    def add(self, ring_lonlat) -> int:
        """Add an obstacle: a shapely Polygon or a sequence of (lon, lat); returns its index."""
        poly = ring_lonlat if isinstance(ring_lonlat, Polygon) else Polygon(ring_lonlat)
        if not poly.is_valid or poly.is_empty:
            raise ValueError(f"obstacle polygon is invalid: {shapely.is_valid_reason(poly)}")
        self.polygons_lonlat.append(poly)
        local = Polygon([self.frame.to_en(lat, lon) for lon, lat in poly.exterior.coords])
        shapely.prepare(local)
        self._local.append(local)
        self._walls_changed()
        return len(self.polygons_lonlat) - 1

    def clear(self) -> None:
        self.polygons_lonlat.clear()
        self._local.clear()
        self._walls_changed()

    def _walls_changed(self) -> None:
        # the walls are the same for every scan until the obstacles change: made once here, not
        # at each of the 5 scans per simulated second (50 times as many at speed-up 10)
        self._walls = shapely.union_all([p.boundary for p in self._local]) if self._local else None
        if self._walls is not None:
            shapely.prepare(self._walls)
        self._bounds = self._walls.bounds if self._walls is not None else None

    def inside(self, east: float, north: float) -> bool:
        p = shapely.Point(east, north)
        return any(poly.covers(p) for poly in self._local)

    def inside_any(self, east, north) -> np.ndarray:
        """Per point (arrays of east, north): whether it lies in (or on) an obstacle."""
        pts = shapely.points(np.asarray(east, float), np.asarray(north, float))
        out = np.zeros(pts.shape, bool)
        for poly in self._local:
            out |= shapely.covers(poly, pts)
        return out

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
        x0, y0, x1, y1 = self._bounds
        r = self.max_range_m
        if east < x0 - r or east > x1 + r or north < y0 - r or north > y1 + r:
            return out  # no wall within any ray's reach (a ray is max_range_m long)
        ends = self._ray_ends + (east, north)
        rays = shapely.linestrings(np.stack([np.broadcast_to((east, north), ends.shape), ends], axis=1))
        # the (prepared) walls tell cheaply which rays meet them; only those are intersected
        hit = np.flatnonzero(shapely.intersects(self._walls, rays))
        if len(hit):
            hits = shapely.intersection(rays[hit], self._walls)
            d = np.maximum(self.min_range_m, shapely.distance(shapely.Point(east, north), hits))
            for k, dk, h in zip(hit, d, hits):
                if not h.is_empty:
                    out[k] = int(round(float(dk) * 100))
        return out
