"""The launch point: checks, and the lead-in leg to the first cell of the coverage."""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from gbnn_mission.errors import GeometryError
from gbnn_mission.geo.gridding import SurveyGrid

Cell = tuple[int, int]


def parse_latlon(text: str) -> tuple[float, float]:
    """``"LAT,LON"`` -> (lat, lon). Raises :class:`GeometryError` saying how to write it."""
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise GeometryError(f"--start {text!r} is not LAT,LON in degrees (e.g. 47.3012,8.5521)") from None
    if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
        hint = " (it looks like LON,LAT: write LAT first)" if abs(lat) > 90 >= abs(lon) else ""
        raise GeometryError(f"--start {text!r} is not a latitude in -90..90 and a longitude in "
                            f"-180..180{hint}")
    return lat, lon


def entry_cell(grid: SurveyGrid, lat: float, lon: float, *, candidates: int = 400) -> Cell:
    """The navigable cell the vehicle sails to first from the launch point (lat, lon): the nearest
    one that a straight leg reaches inside the survey and clear of every grown obstacle.

    Raises :class:`GeometryError` if the launch point is outside the survey, inside a grown
    obstacle, or no navigable cell is in straight sight.
    """
    e, n = (float(v) for v in grid.lonlat_to_metres(lon, lat))
    p = Point(e, n)
    where = f"--start {lat:.7f},{lon:.7f}"
    if not grid.area_m.covers(p):
        d = grid.area_m.distance(p)
        raise GeometryError(f"{where} is outside the survey area ({d:.1f} m from its edge); "
                            "choose a launch point inside the survey")
    for k in grid.keepouts:
        if k.geometry.intersects(p):
            raise GeometryError(f"{where} is inside {k.label} grown by its {k.clearance_m:g} m "
                                "clearance; move the launch point out of it")
    ys, xs = np.nonzero(grid.navigable)
    cells = np.column_stack([xs, ys])
    centres = grid.cell_to_metres(cells)
    order = np.argsort(np.hypot(centres[:, 0] - e, centres[:, 1] - n))[:candidates]
    keepout = grid.keepout_union_m()
    shapely.prepare(grid.area_m)
    for i in order:
        leg = LineString([(e, n), tuple(centres[i])])
        if leg.length == 0 or (grid.area_m.covers(leg) and not keepout.intersects(leg)):
            return (int(cells[i, 0]), int(cells[i, 1]))
    raise GeometryError(f"{where}: none of the {len(order)} nearest navigable cells can be reached "
                        "in a straight line clear of the obstacles; move the launch point")
