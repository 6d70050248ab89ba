"""The dynamic obstacles on the survey grid: which cells each one takes, and what is left free.

Not thread-safe by itself: the service calls it under its lock.
"""

from __future__ import annotations

import numpy as np
import shapely

from gbnn_mission.service import obstacles as obs


class ObstacleMap:
    """Dynamic obstacles by id, with the cells each blocks (its geometry grown by its clearance
    touches the cell's square), over the survey grid's own navigable cells."""

    def __init__(self, survey_grid):
        self.grid = survey_grid
        self.base_free = survey_grid.navigable.copy()
        self.items: dict[str, obs.DynamicObstacle] = {}
        self.blocked: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.items)

    def put(self, o: obs.DynamicObstacle) -> None:
        """Add (or replace, same id) an obstacle."""
        self.items[o.id] = o
        self.blocked[o.id] = self.grid.blocked_cells(o.geometry, o.clearance_m)

    def remove(self, oid: str) -> bool:
        if oid not in self.items:
            return False
        del self.items[oid]
        del self.blocked[oid]
        return True

    def replace_source(self, source: str, layer) -> None:
        """Every obstacle from ``source`` is replaced by ``layer``."""
        for oid in [k for k, o in self.items.items() if o.source == source]:
            self.remove(oid)
        for o in layer:
            self.put(o)

    def free(self) -> np.ndarray:
        """Navigable cells now: the survey's, less every dynamic obstacle's."""
        free = self.base_free.copy()
        for m in self.blocked.values():
            free &= ~m
        return free

    def hazards_m(self):
        """Every grown obstacle (the survey's keepouts and the dynamic ones), projected metres."""
        dyn = []
        for o in self.items.values():
            g = self.grid.geometry_to_metres(o.geometry)
            dyn.append(g.buffer(o.clearance_m) if o.clearance_m > 0 else g)
        return shapely.union_all([k.geometry for k in self.grid.keepouts] + dyn)

    def collection(self) -> dict:
        return obs.collection(list(self.items.values()))

    def sonar_contact(self, lon: float, lat: float, heading_deg: float | None, scans, clearance_m: float):
        """OBSTACLE_DISTANCE scans taken at (lon, lat) -> one new obstacle of the contacts that
        fall on cells still free, or None when they are all on known obstacles (or out of range)."""
        e, n = self.grid.lonlat_to_metres(lon, lat)
        pts = []
        for scan in scans:
            pts += obs.sonar_points(float(e), float(n), heading_deg or 0.0, scan)
        if not pts:
            return None
        pts = np.asarray(pts)
        plon, plat = self.grid.metres_to_lonlat(pts[:, 0], pts[:, 1])
        free = self.free()
        new = []
        for p in np.column_stack([plon, plat]):
            x, y = self.grid.lonlat_to_cell(*p)
            if 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x]:
                new.append(p)
        return obs.sonar_obstacle(np.asarray(new), clearance_m) if new else None
