"""The lane frame: projected metres (E, N) <-> grid metres (u across the lanes, v along them).

Lanes run along the grid's y axis (the planner's templates assume lanes along y, advancing along
x). ``lane_angle_deg`` is the lanes' bearing, clockwise from the projection's grid north (as
QGroundControl's survey angle). The lane direction is d = (sin a, cos a), the across direction
p = (cos a, -sin a); a point P has u = p.(P - O), v = d.(P - O) for the frame origin O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry


@dataclass(frozen=True)
class LaneFrame:
    origin_e: float
    origin_n: float
    lane_angle_deg: float

    @property
    def _pd(self):
        a = math.radians(self.lane_angle_deg)
        return (math.cos(a), -math.sin(a)), (math.sin(a), math.cos(a))

    def to_grid(self, e, n) -> tuple[np.ndarray, np.ndarray]:
        """Projected metres -> grid metres (u, v)."""
        (px, py), (dx, dy) = self._pd
        de, dn = np.asarray(e, float) - self.origin_e, np.asarray(n, float) - self.origin_n
        return px * de + py * dn, dx * de + dy * dn

    def from_grid(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Grid metres (u, v) -> projected metres (E, N)."""
        (px, py), (dx, dy) = self._pd
        u, v = np.asarray(u, float), np.asarray(v, float)
        return self.origin_e + px * u + dx * v, self.origin_n + py * u + dy * v

    def geometry_to_grid(self, geom: BaseGeometry) -> BaseGeometry:
        return shapely.transform(geom, lambda c: np.column_stack(self.to_grid(c[:, 0], c[:, 1])))

    def geometry_from_grid(self, geom: BaseGeometry) -> BaseGeometry:
        return shapely.transform(geom, lambda c: np.column_stack(self.from_grid(c[:, 0], c[:, 1])))


def long_axis_bearing(geom: BaseGeometry) -> float:
    """Bearing (degrees in [0, 180), clockwise from grid north) of the long side of the minimum
    rotated rectangle of ``geom``: lanes along it need the fewest turns."""
    rect = shapely.minimum_rotated_rectangle(geom)
    if rect.geom_type != "Polygon":
        return 0.0
    c = np.asarray(rect.exterior.coords)
    sides = np.diff(c[:3], axis=0)
    de, dn = sides[int(np.argmax(np.hypot(sides[:, 0], sides[:, 1])))]
    return math.degrees(math.atan2(de, dn)) % 180.0
