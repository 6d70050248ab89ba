"""Where a vehicle enters the grid for a division (gbnn_mission/service/division.py): the rules
of a replan's start (:func:`~gbnn_mission.replan.remainder.replan`), for one position."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point

from gbnn_mission.geo.launch import launch_entry
from gbnn_mission.replan.remainder import NoClearLeg, clear_entry


def start_cell(grid, free: np.ndarray, hazards, lat: float, lon: float, *, max_transit_m: float,
               name: str) -> tuple[int, int] | None:
    """The cell vehicle ``name`` at (lat, lon) enters ``grid`` by: its own cell when ``free``,
    else the end of a clear transit from its dock (outside the survey, at most
    ``max_transit_m``: :func:`~gbnn_mission.geo.launch.launch_entry`) or of a clear leg out of a
    clearance (:func:`~gbnn_mission.replan.remainder.clear_entry`; ``hazards`` the grown
    obstacles, projected metres). None when no cell is free. Raises :class:`NoClearLeg` when
    every leg to the nearest free cells crosses a hazard (never the nearest cell across one:
    the vehicle holds), and :class:`~gbnn_mission.errors.GeometryError` from ``launch_entry``."""
    x, y = grid.lonlat_to_cell(lon, lat)
    if 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x]:
        return (int(x), int(y))
    e, n = (float(c) for c in grid.lonlat_to_metres(lon, lat))
    if not grid.area_m.covers(Point(e, n)):
        return launch_entry(grid, lat, lon, free=free, keepout_m=hazards, max_transit_m=max_transit_m,
                            what=f"vehicle {name} at", limit="survey.max_transit_m").cell
    cell = clear_entry(grid, free, e, n, hazards)
    if cell is None and free.any():
        raise NoClearLeg(f"no clear first leg from vehicle {name} at {lat:.7f},{lon:.7f}: every straight leg "
                         "to the nearest navigable cells crosses a grown obstacle; it keeps holding")
    return cell
