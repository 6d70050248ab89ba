"""Local tangent-plane metres around a reference point (good to centimetres over a few km)."""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0


class LocalFrame:
    """East/north metres relative to (lat0, lon0), spherical equirectangular approximation."""

    def __init__(self, lat0: float, lon0: float):
        self.lat0, self.lon0 = lat0, lon0
        self._m_per_deg_lat = math.radians(1.0) * EARTH_RADIUS_M
        self._m_per_deg_lon = self._m_per_deg_lat * math.cos(math.radians(lat0))

    def to_en(self, lat: float, lon: float) -> tuple[float, float]:
        return ((lon - self.lon0) * self._m_per_deg_lon, (lat - self.lat0) * self._m_per_deg_lat)

    def to_latlon(self, east: float, north: float) -> tuple[float, float]:
        return (self.lat0 + north / self._m_per_deg_lat, self.lon0 + east / self._m_per_deg_lon)
