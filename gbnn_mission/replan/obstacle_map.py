"""The dynamic obstacles on the survey grid: which cells each one takes, and what is left free.

Each obstacle is rasterised once, on the window of cells around it, and kept as that window;
a count per cell of the obstacles on it keeps the free mask up to date window by window, so
adding or removing one obstacle costs its window, not the grid times the obstacles.

Not thread-safe by itself: the service calls it under its lock.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping

import numpy as np
import shapely

from gbnn_mission.replan import obstacles as obs


class _Window:
    """An obstacle's blocked cells: ``mask`` over rows y0:y1 and columns x0:x1 of the grid."""

    __slots__ = ("y0", "y1", "x0", "x1", "mask", "grown_m")

    def __init__(self, full: np.ndarray, grown_m):
        ys, xs = np.nonzero(full.any(axis=1))[0], np.nonzero(full.any(axis=0))[0]
        if len(ys):
            self.y0, self.y1, self.x0, self.x1 = int(ys[0]), int(ys[-1]) + 1, int(xs[0]), int(xs[-1]) + 1
        else:
            self.y0 = self.y1 = self.x0 = self.x1 = 0
        self.mask = full[self.y0:self.y1, self.x0:self.x1].copy()
        self.grown_m = grown_m

    @property
    def box(self) -> tuple[slice, slice]:
        return slice(self.y0, self.y1), slice(self.x0, self.x1)


class _Blocked(Mapping):
    """``blocked[id]``: the full-grid mask [y, x] of the cells obstacle ``id`` blocks (built on
    demand from its window)."""

    def __init__(self, windows: dict, shape):
        self._w, self._shape = windows, shape

    def __getitem__(self, oid: str) -> np.ndarray:
        w = self._w[oid]
        out = np.zeros(self._shape, dtype=bool)
        out[w.box] = w.mask
        return out

    def __iter__(self):
        return iter(self._w)

    def __len__(self) -> int:
        return len(self._w)


class ObstacleMap:
    """Dynamic obstacles by id, with the cells each blocks (its geometry grown by its clearance
    touches the cell's square), over the survey grid's own navigable cells."""

    def __init__(self, survey_grid):
        self.grid = survey_grid
        self.base_free = survey_grid.navigable.copy()
        self.items: dict[str, obs.DynamicObstacle] = {}
        self._windows: dict[str, _Window] = {}
        self._count = np.zeros(self.base_free.shape, dtype=np.uint16)  # obstacles on each cell
        self._free = self.base_free.copy()
        #: full-grid masks by id (a read-only view)
        self.blocked = _Blocked(self._windows, self.base_free.shape)

    def __len__(self) -> int:
        return len(self.items)

    def put(self, o: obs.DynamicObstacle) -> None:
        """Add (or replace, same id) an obstacle: its window of cells is rasterised (geo/gridding.py
        ``blocked_cells``), and the free mask updated there."""
        g = self.grid.geometry_to_metres(o.geometry)
        w = _Window(self.grid.blocked_cells(o.geometry, o.clearance_m),  # raises before any change
                    g.buffer(o.clearance_m) if o.clearance_m > 0 else g)
        self.remove(o.id)
        self.items[o.id] = o
        self._windows[o.id] = w
        box = w.box
        self._count[box] += w.mask
        self._free[box] &= ~w.mask

    def remove(self, oid: str) -> bool:
        if oid not in self.items:
            return False
        del self.items[oid]
        w = self._windows.pop(oid)
        box = w.box
        self._count[box] -= w.mask
        self._free[box] = self.base_free[box] & (self._count[box] == 0)
        return True

    def replace_source(self, source: str, layer) -> None:
        """Every obstacle from ``source`` is replaced by ``layer``."""
        for oid in [k for k, o in self.items.items() if o.source == source]:
            self.remove(oid)
        for o in layer:
            self.put(o)

    def free(self) -> np.ndarray:
        """Navigable cells now: the survey's, less every dynamic obstacle's (a copy)."""
        return self._free.copy()

    def hazards_m(self):
        """Every grown obstacle (the survey's keepouts and the dynamic ones), projected metres."""
        return shapely.union_all([k.geometry for k in self.grid.keepouts]
                                 + [w.grown_m for w in self._windows.values()])

    def grown_m(self, oid: str):
        """Obstacle ``oid`` grown by its clearance (projected metres): what no leg may touch."""
        return self._windows[oid].grown_m

    def sensed(self) -> np.ndarray:
        """[y, x] cells blocked by sonar contacts: what the sonar saw is a face of the hazard, not
        its extent, so the edge stage keeps a cell away from them rather than sailing up to the
        contacts' grown points (an obstacle of known shape, from the API or a file, it may)."""
        out = np.zeros(self._free.shape, bool)
        for oid, w in self._windows.items():
            if self.items[oid].source == "sonar":
                out[w.box] |= w.mask
        return out

    def dynamic_hazards_m(self):
        """The dynamic obstacles only, grown by their clearances (projected metres; empty if none)."""
        return shapely.union_all([w.grown_m for w in self._windows.values()])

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


class SonarScans:
    """One vehicle's OBSTACLE_DISTANCE scans since the control loop last looked, each with the
    vehicle's state when it came (its fix before it, on the reader thread: a fast vehicle is
    metres on by the time the loop reads it). The one sonar intake of the service, per vehicle."""

    #: the newest scans taken at a time: older ones were taken from where the vehicle was before
    NEWEST = 3

    def __init__(self):
        self._lock = threading.Lock()
        self._msgs: list = []

    def take(self, fields: dict, status) -> None:
        """Keep one scan (the message's fields) and the vehicle's ``status`` when it came."""
        with self._lock:
            self._msgs.append((fields, status))

    def contact(self, obstacles: ObstacleMap, clearance_m: float):
        """The obstacle the newest scans show on cells still free (:meth:`ObstacleMap.sonar_contact`),
        placed from where the vehicle was at the newest; None if none (or no fix yet)."""
        with self._lock:
            msgs, self._msgs = self._msgs, []
        if not msgs:
            return None
        st = msgs[-1][1]
        if st is None or st.lat is None:
            return None
        scans = [_Fields(f) for f, _ in msgs[-self.NEWEST:]]
        return obstacles.sonar_contact(st.lon, st.lat, st.heading_deg, scans, clearance_m)


class _Fields:
    """Attribute access to a message's fields dict (what sonar_points reads)."""

    def __init__(self, f: dict):
        self.__dict__.update(f)
