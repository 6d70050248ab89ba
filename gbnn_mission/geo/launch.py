"""The launch point: parsing, checks, and the transit leg from it to the first cell of the coverage.

A surveyor launches from the shore, a pier or a boat, rarely inside the survey polygon. The water
between the launch point and the survey is not mapped, so the only leg trusted outside the survey
is the straight one from the launch point itself: the transit is that leg, clear of every known
grown obstacle, entering the survey once and then staying inside it (:func:`leg_from_outside_ok`).
When the straight leg to the nearest cell is blocked, the nearest cell whose leg is clear is taken,
so the transit goes around the obstacle. The same rule brings an ``--end rtl`` mission back to a
home outside the survey, and the service's first plan out to a vehicle that starts outside.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import GeometryError, ParameterError
from gbnn_mission.geo.gridding import SurveyGrid, cells_where

Cell = tuple[int, int]

#: the farthest a launch point may be from the survey by default, metres (``--max-transit``)
DEFAULT_MAX_TRANSIT_M = 1000.0

#: ``LAT,LON`` (and ``LAT,LON,ALT``) as a shell word; the CLI uses it to tell a negative
#: coordinate from an option
LATLON_WORD = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)\s*,\s*[-+]?(\d+\.?\d*|\.\d+)(\s*,.*)?$")


def parse_latlon(text: str, *, option: str = "--start") -> tuple[float, float]:
    """``"LAT,LON"`` -> (lat, lon). Raises :class:`GeometryError` naming ``option`` and saying
    how to write it.

    >>> parse_latlon("-33.8497,151.2503")
    (-33.8497, 151.2503)
    """
    text = text.strip()
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise GeometryError(f"{option} {text!r} is not LAT,LON in degrees (e.g. 47.3012,8.5521 or "
                            "-33.8497,151.2503)") from None
    if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
        hint = " (it looks like LON,LAT: write LAT first)" if abs(lat) > 90 >= abs(lon) else ""
        raise GeometryError(f"{option} {text!r} is not a latitude in -90..90 and a longitude in "
                            f"-180..180{hint}")
    return lat, lon


@dataclass(frozen=True)
class Launch:
    """Where the coverage begins for a launch point: ``cell`` (the first cell), ``transit_m`` (the
    straight leg from the launch point to that cell's centre), ``outside_m`` (how far the launch
    point is from the survey area; 0 inside)."""

    cell: Cell
    transit_m: float
    outside_m: float


def leg_from_outside_ok(area: BaseGeometry, p, q) -> bool:
    """The straight leg from ``p`` (the launch point or home, maybe outside the survey) to ``q``
    (inside it) leaves the survey ``area`` at most once, on the piece that starts at ``p``: once
    inside, it stays inside. Obstacles are checked apart."""
    leg = LineString([p, q])
    if leg.length == 0 or area.covers(leg):
        return True
    out = [g for g in shapely.get_parts(leg.difference(area)) if g.length > 1e-6]
    return len(out) == 0 or (len(out) == 1 and out[0].distance(Point(p)) < 1e-6)


def _nearest_first(grid: SurveyGrid, mask: np.ndarray, e: float, n: float, batch: int = 512):
    """The cells of ``mask`` ([y, x] bool) as (cells (k, 2) x, y, their centres in metres),
    ``batch`` at a time, nearest (e, n) first: the order of a stable sort of every cell's
    distance (ties in row-major order). Found in windows around the point, four times wider
    each round, so that a million cells are neither measured nor sorted when the nearest few
    hundred hold the answer."""
    s, (h, w) = grid.cell_size, mask.shape
    u, v = (float(c) for c in grid.frame.to_grid(e, n))
    reach, done = 32.0 * s, -np.inf
    while True:
        x0, x1 = max(0, math.floor((u - reach) / s) - 1), min(w, math.ceil((u + reach) / s) + 1)
        y0, y1 = max(0, math.floor((v - reach) / s) - 1), min(h, math.ceil((v + reach) / s) + 1)
        whole = x0 == 0 and y0 == 0 and x1 == w and y1 == h
        ys, xs = cells_where(mask[y0:y1, x0:x1])
        cells = np.column_stack([xs + x0, ys + y0])   # row-major, as over the whole mask
        centres = grid.cell_to_metres(cells)
        d = np.hypot(centres[:, 0] - e, centres[:, 1] - n)
        # a centre outside the window is more than ``reach`` from the point across or along the
        # lanes, so farther in metres than ``bound`` (rounding of the frame's rotation aside)
        bound = np.inf if whole else reach * (1 - 1e-9) - 1e-6
        new = np.flatnonzero((d > done) & (d <= bound))
        order = new[np.argsort(d[new], kind="stable")]
        for lo in range(0, len(order), batch):
            idx = order[lo:lo + batch]
            yield cells[idx], centres[idx]
        if whole:
            return
        done, reach = bound, reach * 4


def _first_clear(grid: SurveyGrid, e: float, n: float, mask: np.ndarray, keep: BaseGeometry,
                 blocked=None) -> tuple[int, int] | None:
    """The cell of ``mask`` nearest (e, n) whose leg from there is clear, or None."""
    area = grid.area_m
    shapely.prepare(area)
    if not keep.is_empty:
        shapely.prepare(keep)
    for cells, centres in _nearest_first(grid, mask, e, n):  # a batch of legs at a time
        legs = shapely.linestrings(np.stack([np.broadcast_to([e, n], (len(cells), 2)), centres], axis=1))
        ok = ~shapely.intersects(keep, legs) if not keep.is_empty else np.ones(len(cells), bool)
        inside = shapely.covers(area, legs)
        for j in np.flatnonzero(ok):
            if not inside[j] and not leg_from_outside_ok(area, (e, n), tuple(centres[j])):
                continue
            if blocked is not None and blocked(legs[j]):
                continue
            return (int(cells[j, 0]), int(cells[j, 1]))
    return None


def launch_entry(grid: SurveyGrid, lat: float, lon: float, *, free: np.ndarray | None = None,
                 keepout_m: BaseGeometry | None = None, max_transit_m: float = DEFAULT_MAX_TRANSIT_M,
                 what: str = "--start", limit: str = "--max-transit", blocked=None) -> Launch:
    """The cell the coverage starts from for a vehicle launched at (lat, lon), and the transit to it.

    The launch point may be inside the survey or outside it (a dock, a pier, a boat). The first cell
    is the nearest free cell (``free`` [y, x], default the navigable cells) whose straight leg from
    the launch point is clear of every grown obstacle (``keepout_m``, default the grid's) and, once
    inside the survey, stays inside it. ``blocked(leg)``: an extra check of a leg in metres (the
    service's obstacles that are not polygons yet). ``what`` names the input in messages,
    ``limit`` the setting of ``max_transit_m``.

    Raises :class:`GeometryError`, with the distance, when the launch point is inside a grown
    obstacle, farther than ``max_transit_m`` from the survey, or no free cell is in clear sight.
    """
    if not (math.isfinite(max_transit_m) and max_transit_m >= 0):
        raise ParameterError(f"{limit} {max_transit_m!r} must be a distance >= 0 m")
    e, n = (float(v) for v in grid.lonlat_to_metres(lon, lat))
    p = Point(e, n)
    where = f"{what} {lat:.7f},{lon:.7f}"
    for k in grid.keepouts:
        if k.geometry.intersects(p):
            raise GeometryError(f"{where} is inside {k.label} grown by its {k.clearance_m:g} m "
                                "clearance; move the launch point out of it")
    keep = grid.keepout_union_m() if keepout_m is None else keepout_m
    if keepout_m is not None and not keep.is_empty and keep.intersects(p):
        raise GeometryError(f"{where} is inside an obstacle's clearance; move the launch point out of it")
    outside = float(grid.area_m.distance(p))
    if outside > max_transit_m:
        raise GeometryError(f"{where} is {outside:.0f} m from the survey area, farther than "
                            f"{limit} {max_transit_m:g} m; launch closer or raise {limit}")
    mask = grid.navigable if free is None else free
    if not mask.any():
        raise GeometryError(f"{where}: the survey has no navigable cell to sail to")
    c = _first_clear(grid, e, n, mask, keep, blocked)
    if c is None:
        raise GeometryError(f"{where}: no navigable cell can be reached in a straight leg clear of "
                            "the obstacles (and, inside the survey, of its edge); move the launch point")
    ce, cn = grid.cell_to_metres([c])[0]
    return Launch(c, float(math.hypot(ce - e, cn - n)), outside)


def default_launch(grid: SurveyGrid) -> tuple[Cell, tuple[float, float]]:
    """The launch point when none is given, as (cell, (lat, lon)): the centre of the first
    navigable cell in lane order (the lowest cell of the first lane that has one). Raises
    :class:`GeometryError` when no cell is navigable."""
    nav = grid.navigable
    lanes = nav.any(axis=0)
    if not lanes.any():
        raise GeometryError(f"{grid.survey.name}: the survey has no navigable cell to launch from")
    x = int(np.argmax(lanes))
    cell = (x, int(np.argmax(nav[:, x])))
    lon, lat = grid.cell_to_lonlat([cell])[0]
    return cell, (float(lat), float(lon))


def entry_cell(grid: SurveyGrid, lat: float, lon: float, **kw) -> Cell:
    """The first cell of :func:`launch_entry` (kept for callers that need only the cell)."""
    return launch_entry(grid, lat, lon, **kw).cell
