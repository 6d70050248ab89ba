"""Gridding a survey in UTM: the SurveyGrid value and :func:`grid_survey`.

A cell is navigable when its centre is inside the survey area and its square does not touch any
obstacle (or island) grown by its clearance. Orthogonal legs between navigable neighbours then
stay inside the two squares, and diagonal legs (the planner never cuts corners) inside four, so
they are clear of every grown obstacle. Legs near the survey's outer boundary are checked one by
one, and a cell whose leg to a neighbour would leave the survey is dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from pyproj import CRS, Transformer
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import GeometryError, ParameterError
from gbnn_mission.geo.frame import LaneFrame, long_axis_bearing
from gbnn_mission.geo.survey import Survey
from gbnn_mission.geo.utm import resolve_crs
from gbnn_mission.grid.gridmap import GridMap

#: Default refusal threshold: the faithful planner keeps several float arrays per cell.
MAX_CELLS = 20_000_000
#: Centres must be this far inside the survey (m), so that 1e-7 degree rounding keeps them inside.
_INSET_M = 0.05


class Beside:
    """``fn(*args)`` run on a thread of its own from construction; :meth:`result` waits for it
    and returns its value (or raises its error in the caller's thread). For work that runs
    without the GIL (GEOS, the C planner) beside other such work."""

    def __init__(self, fn, *args, **kwargs) -> None:
        import threading
        self._out: dict = {}
        self._thread = threading.Thread(target=self._run, args=(fn, args, kwargs), daemon=True,
                                        name=f"gbnn-{getattr(fn, '__name__', 'work')}")
        self._thread.start()

    def _run(self, fn, args, kwargs) -> None:
        try:
            self._out["value"] = fn(*args, **kwargs)
        except BaseException as err:  # handed to result(), in the caller's thread
            self._out["error"] = err

    def join(self) -> None:
        self._thread.join()

    def result(self):
        self.join()
        if "error" in self._out:
            raise self._out["error"]
        return self._out["value"]


@dataclass(frozen=True)
class Keepout:
    """An obstacle or island grown by its clearance, in projected metres."""

    geometry: BaseGeometry
    label: str
    clearance_m: float
    #: the obstacle as given (lon/lat), None for an island of the survey
    source: BaseGeometry | None = None
    #: what it is, for the map: the obstacle's cause (geo/survey.py Obstacle), "island"
    cause: str = "obstacle"


@dataclass(frozen=True)
class SurveyGrid:
    """A survey laid on a grid of square cells in a rotated lane frame of a metric CRS.

    ``navigable[y, x]`` is cell (x, y); lanes run along y. Geometries are in projected metres.
    """

    survey: Survey
    crs: CRS
    cell_size: float
    frame: LaneFrame
    navigable: np.ndarray
    area_m: BaseGeometry
    keepouts: tuple[Keepout, ...]
    _to_m: Transformer = field(repr=False, compare=False)
    _to_ll: Transformer = field(repr=False, compare=False)

    @property
    def width(self) -> int:
        return int(self.navigable.shape[1])

    @property
    def height(self) -> int:
        return int(self.navigable.shape[0])

    @property
    def lane_angle_deg(self) -> float:
        return self.frame.lane_angle_deg

    @property
    def epsg(self) -> int | None:
        return self.crs.to_epsg()

    def grid_map(self, start=None) -> GridMap:
        """The planner's map (``free`` = navigable)."""
        return GridMap(self.navigable, start=start, name=self.survey.name)

    # -- transforms (built once, reused) -----------------------------------------------------

    def lonlat_to_metres(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        e, n = self._to_m.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(e), np.asarray(n)

    def metres_to_lonlat(self, e, n) -> tuple[np.ndarray, np.ndarray]:
        lon, lat = self._to_ll.transform(np.asarray(e, float), np.asarray(n, float))
        return np.asarray(lon), np.asarray(lat)

    def cell_to_metres(self, cells) -> np.ndarray:
        """(N, 2) cells (x, y) -> (N, 2) projected metres (E, N) of their centres."""
        c = np.asarray(cells, float).reshape(-1, 2)
        e, n = self.frame.from_grid((c[:, 0] + 0.5) * self.cell_size, (c[:, 1] + 0.5) * self.cell_size)
        return np.column_stack([e, n])

    def cell_to_lonlat(self, cells) -> np.ndarray:
        """(N, 2) cells (x, y) -> (N, 2) lon, lat of their centres."""
        m = self.cell_to_metres(cells)
        return np.column_stack(self.metres_to_lonlat(m[:, 0], m[:, 1]))

    def lonlat_to_cell(self, lon: float, lat: float) -> tuple[int, int]:
        """The cell (x, y) containing (lon, lat); it may be outside the grid."""
        e, n = self.lonlat_to_metres(lon, lat)
        u, v = self.frame.to_grid(e, n)
        return (int(math.floor(float(u) / self.cell_size)), int(math.floor(float(v) / self.cell_size)))

    def geometry_to_metres(self, geom: BaseGeometry) -> BaseGeometry:
        return shapely.transform(geom, lambda c: np.column_stack(self.lonlat_to_metres(c[:, 0], c[:, 1])))

    def geometry_to_lonlat(self, geom: BaseGeometry) -> BaseGeometry:
        return shapely.transform(geom, lambda c: np.column_stack(self.metres_to_lonlat(c[:, 0], c[:, 1])))

    def geometries_to_lonlat(self, geoms) -> np.ndarray:
        """:meth:`geometry_to_lonlat` of each of ``geoms`` (an array of geometries), their
        coordinates transformed in one call."""
        return self.geometry_to_lonlat(np.asarray(geoms, dtype=object))

    # -- obstacles ---------------------------------------------------------------------------

    def blocked_cells(self, geometry_lonlat: BaseGeometry, clearance_m: float = 0.0) -> np.ndarray:
        """Mask [y, x] of the cells whose square touches ``geometry_lonlat`` grown by
        ``clearance_m``: what a new obstacle takes away (for replanning)."""
        if not math.isfinite(clearance_m) or clearance_m < 0:
            raise ParameterError(f"clearance {clearance_m!r} must be a finite number >= 0 metres")
        grown = _grow(self.geometry_to_metres(geometry_lonlat), clearance_m)
        return touching_cells(self.frame.geometry_to_grid(grown), self.cell_size, self.navigable.shape)

    def keepout_union_m(self) -> BaseGeometry:
        return shapely.union_all([k.geometry for k in self.keepouts])

    def area_grid(self) -> BaseGeometry:
        """The survey area in grid metres (a new geometry)."""
        return self.frame.geometry_to_grid(self.area_m)

    def cell_areas(self, within: np.ndarray, *, area_grid: BaseGeometry | None = None) -> "CellAreas":
        """What each cell of ``within`` ([y, x] bool) adds to a covered area: its square whole
        (properly inside the survey), or the area of its intersection with the survey (a
        square across the survey's boundary; 0 for one outside it). For
        :meth:`covered_area_m2` of any covered cells inside ``within``; the survey alone decides
        it, so it may be computed before the plan (pipeline.plan_survey does, beside the
        planner: GEOS runs without the GIL). ``area_grid``: :meth:`area_grid`, made already (by
        the calling thread: a thread then touches no geometry of the grid's)."""
        s = self.cell_size
        area_g = self.area_grid() if area_grid is None else area_grid
        shapely.prepare(area_g)
        h, w = within.shape
        sure, unsure = _blocks(area_g, s, 0, w, 0, h, inside=shapely.contains_properly)
        whole = within & sure
        ys, xs = cells_where(within & unsure)   # row-major
        boxes = shapely.box(xs * s, ys * s, (xs + 1) * s, (ys + 1) * s)
        inner = shapely.contains_properly(area_g, boxes)
        whole[ys[inner], xs[inner]] = True
        edge = np.zeros((h, w))   # squares of blocks disjoint from the survey: 0
        edge[ys[~inner], xs[~inner]] = shapely.area(shapely.intersection(boxes[~inner], area_g))
        return CellAreas(within.copy(), whole, edge)

    def covered_area_m2(self, covered: np.ndarray, areas: "CellAreas | None" = None) -> float:
        """Area (projected square metres) of the survey inside the squares of the ``covered``
        ([y, x] bool) cells: the squares properly inside the survey count whole, the others by
        their intersection with it (summed in row-major order, so the figure does not depend on
        how the squares were sorted; the blocks of :func:`_blocks` only skip tests). ``areas``:
        :meth:`cell_areas` computed already, used when it holds every covered cell."""
        if areas is None or (covered & ~areas.within).any():
            areas = self.cell_areas(covered)
        s = self.cell_size
        n_inside = int(np.count_nonzero(covered & areas.whole))
        # the covered squares not counted whole, in row-major order: the same array (values,
        # zeros, order) the sum was always taken over, so the same float
        rest = covered & ~areas.whole
        edge = areas.edge[rest].sum() if rest.any() else 0.0
        return float(n_inside * s * s + edge)


@dataclass(frozen=True)
class CellAreas:
    """:meth:`SurveyGrid.cell_areas`: for the cells of ``within`` ([y, x] bool), ``whole``
    (the square counts whole) and ``edge`` (the area of a square across the survey's
    boundary inside it; 0 for the others)."""

    within: np.ndarray
    whole: np.ndarray
    edge: np.ndarray


def cells_where(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ys, xs) of the True cells of the 2-D ``mask``, in row-major order: ``np.nonzero(mask)``,
    found through the flat indices (numpy's 2-D nonzero takes several times longer on a grid of
    a million cells)."""
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


def _grow(geom: BaseGeometry, clearance: float) -> BaseGeometry:
    return geom.buffer(clearance, quad_segs=16) if clearance > 0 else geom


def touching_cells(geom_grid: BaseGeometry, s: float, shape) -> np.ndarray:
    """Mask [y, x] of cells whose closed square [x s, (x+1) s] x [y s, (y+1) s] touches
    ``geom_grid`` (grid-frame metres).

    Exactly the per-square ``intersects`` test, made one by one only for the squares of the
    blocks across a part's boundary (:func:`_blocks`)."""
    h, w = shape
    out = np.zeros((h, w), dtype=bool)
    parts = shapely.get_parts(geom_grid)
    for part in parts:
        if part.is_empty:
            continue
        minx, miny, maxx, maxy = part.bounds
        x0, x1 = max(0, int(math.floor(minx / s)) - 1), min(w - 1, int(math.floor(maxx / s)) + 1)
        y0, y1 = max(0, int(math.floor(miny / s)) - 1), min(h - 1, int(math.floor(maxy / s)) + 1)
        if x0 > x1 or y0 > y1:
            continue
        shapely.prepare(part)
        sure, unsure = _blocks(part, s, x0, x1 + 1, y0, y1 + 1, inside=shapely.covers)
        win = out[y0:y1 + 1, x0:x1 + 1]
        win |= sure
        ys, xs = cells_where(unsure)
        gx, gy = xs + x0, ys + y0
        win[ys, xs] |= shapely.intersects(part, shapely.box(gx * s, gy * s, (gx + 1) * s, (gy + 1) * s))
    return out


#: Sides (cells) of the blocks the cell tests are first made on, coarse to fine (see :func:`_blocks`).
_BLOCKS = (64, 16, 4)


def _blocks(geom: BaseGeometry, s: float, x0: int, x1: int, y0: int, y1: int, *, inside,
            sizes: tuple[int, ...] = _BLOCKS):
    """Sort the cells [x0, x1) x [y0, y1) by blocks, from the closed square of each block (the
    union of its cells' squares) against the prepared ``geom``: masks [y - y0, x - x0] of the
    cells of the blocks for which ``inside(geom, block_squares)`` holds (``sure``) and of the
    blocks of the finest size that are neither inside nor disjoint from ``geom`` (``unsure``).
    Blocks of ``sizes[0]`` cells are tested first; those neither inside nor disjoint are split
    into blocks of the next size, and so on (each size divides the one before). A cell's square
    (and centre) lies in its block's square, so what holds for every point of a block's square
    holds for its cells: the blocks save tests, they never change one. A size whose one block
    holds all the cells is skipped (an obstacle's window is often smaller than the first size)."""
    while len(sizes) > 1 and x1 - x0 <= sizes[0] and y1 - y0 <= sizes[0]:
        sizes = sizes[1:]
    shape = (y1 - y0, x1 - x0)
    sure = np.zeros(shape, dtype=bool)
    unsure = sure
    gy, gx = np.mgrid[y0:y1:sizes[0], x0:x1:sizes[0]]
    gx, gy = gx.ravel(), gy.ravel()
    for level, block in enumerate(sizes):
        boxes = shapely.box(gx * s, gy * s, np.minimum(gx + block, x1) * s, np.minimum(gy + block, y1) * s)
        touch = shapely.intersects(geom, boxes)
        full = np.zeros_like(touch)
        full[touch] = inside(geom, boxes[touch])
        sure = sure | _mark(gx[full], gy[full], x0, y0, block, shape)
        part = touch & ~full
        gx, gy = gx[part], gy[part]
        if level + 1 == len(sizes):
            unsure = _mark(gx, gy, x0, y0, block, shape)
            break
        gx, gy = _split(gx, gy, block, sizes[level + 1], x1, y1)
    return sure, unsure


def _split(gx, gy, block: int, sub: int, x1: int, y1: int):
    """The blocks of ``sub`` cells (first cells x, y) inside the blocks of ``block`` cells starting
    at (gx, gy), cut at x1, y1."""
    k = np.arange(0, block, sub)
    gx = (gx[:, None, None] + k[None, None, :]).repeat(len(k), axis=1).ravel()
    gy = (gy[:, None, None] + k[None, :, None]).repeat(len(k), axis=2).ravel()
    keep = (gx < x1) & (gy < y1)
    return gx[keep], gy[keep]


def _mark(bx, by, x0: int, y0: int, block: int, shape) -> np.ndarray:
    """Mask [y - y0, x - x0] of the cells of the blocks of ``block`` cells starting at (bx, by)."""
    m = np.zeros((-(-shape[0] // block), -(-shape[1] // block)), dtype=bool)
    m[(by - y0) // block, (bx - x0) // block] = True
    return _to_cells(m, block, shape)


def _to_cells(mask: np.ndarray, block: int, shape) -> np.ndarray:
    """A [by, bx] mask of blocks -> the [y, x] mask of their cells (cropped to ``shape``)."""
    return np.repeat(np.repeat(mask, block, axis=0), block, axis=1)[:shape[0], :shape[1]]


def grid_survey(survey: Survey, *, cell_size: float, lane_angle: float | str = "auto",
                crs: str | int | None = None, max_cells: int = MAX_CELLS) -> SurveyGrid:
    """Lay ``survey`` on a grid of ``cell_size`` metre cells (the lane spacing).

    Args:
        survey: area and obstacles in lon/lat.
        cell_size: cell side in metres (> 0): the sensor swath.
        lane_angle: lane bearing in degrees clockwise from grid north, or ``"auto"`` (the long
            axis of the survey's minimum rotated rectangle: fewest turns).
        crs: metric CRS override (``"EPSG:32632"``); default the survey's UTM zone.
        max_cells: refuse grids larger than this, before allocating anything.

    Raises:
        ParameterError: bad cell size / angle / CRS, or a grid too big (with a suggestion).
        GeometryError: nothing navigable left once obstacles are grown by their clearance.
    """
    if not isinstance(cell_size, (int, float)) or not math.isfinite(cell_size) or cell_size <= 0:
        raise ParameterError(f"--cell-size {cell_size!r} must be a positive number of metres "
                             "(the lane spacing, e.g. 4)")
    s = float(cell_size)
    lon0, lat0 = survey.representative_lonlat
    metric = resolve_crs(crs, lon0, lat0)
    to_m = Transformer.from_crs(CRS.from_epsg(4326), metric, always_xy=True)
    to_ll = Transformer.from_crs(metric, CRS.from_epsg(4326), always_xy=True)

    def proj(g):
        return shapely.transform(g, lambda c: np.column_stack(to_m.transform(c[:, 0], c[:, 1])))

    area = proj(survey.area)
    if not area.is_valid:
        raise GeometryError(f"{survey.name}: the survey polygon is invalid once projected to "
                            f"EPSG:{metric.to_epsg()}: {shapely.is_valid_reason(area)}")
    keepouts = [Keepout(_grow(proj(o.geometry), o.clearance_m), o.label, o.clearance_m, o.geometry, o.cause)
                for o in survey.obstacles]
    for k, hole in enumerate(_holes(area)):
        keepouts.append(Keepout(_grow(hole, survey.clearance_m), f"{survey.name}, island {k}",
                                survey.clearance_m, cause="island"))
    keepout = shapely.union_all([k.geometry for k in keepouts]) if keepouts else None
    water = area.difference(keepout) if keepout is not None else area
    if water.is_empty or water.area < s * s:
        raise GeometryError(f"{survey.name}: the survey is empty once the obstacles are grown by "
                            "their clearance; lower --clearance / buffer_m or check the layers")

    angle = _lane_angle(lane_angle, area)
    rot = LaneFrame(0.0, 0.0, angle)
    minu, minv, maxu, maxv = rot.geometry_to_grid(area).bounds
    o_e, o_n = rot.from_grid(minu, minv)
    frame = LaneFrame(float(o_e), float(o_n), angle)
    # round first: a survey exactly N cells wide must not get an N+1th column from float noise
    w = max(1, math.ceil(round((maxu - minu) / s, 6)))
    h = max(1, math.ceil(round((maxv - minv) / s, 6)))
    if w * h > max_cells:
        need = s * math.sqrt(w * h / max_cells)
        step = 10.0 ** (math.floor(math.log10(need)) - 1)  # round up to 2 significant digits
        suggest = round(math.ceil(need / step) * step, 10)
        raise ParameterError(
            f"--cell-size {s:g} m would make a {w} x {h} grid ({w * h:,} cells), more than "
            f"--max-cells {max_cells:,} (memory and planning time grow with the cell count); "
            f"use --cell-size {suggest:g} or larger")

    area_g = frame.geometry_to_grid(area).buffer(-_INSET_M)
    shapely.prepare(area_g)
    # the cells the obstacles touch on a thread beside the survey's own tests (GEOS runs
    # without the GIL; each thread has geometries of its own): they meet in nav
    touched = None if keepout is None else Beside(touching_cells, frame.geometry_to_grid(keepout), s, (h, w))
    try:
        nav, crossing = _centres_inside(area_g, s, (h, w))
        near = _near_boundary_cells(nav, area_g, s, crossing=crossing)
    finally:
        if touched is not None:
            touched.join()
    if touched is not None:
        nav &= ~touched.result()
    _drop_legs_leaving(nav, area_g, s, near=near)
    if not nav.any():
        raise GeometryError(f"{survey.name}: no cell of {s:g} m fits in the survey clear of the "
                            "grown obstacles; use a smaller --cell-size")
    nav.setflags(write=False)
    return SurveyGrid(survey, metric, s, frame, nav, area, tuple(keepouts), to_m, to_ll)


def _holes(area: BaseGeometry) -> list[BaseGeometry]:
    return [shapely.Polygon(r) for p in shapely.get_parts(area) for r in p.interiors]


def _lane_angle(lane_angle, area) -> float:
    if isinstance(lane_angle, str):
        if lane_angle.strip().lower() != "auto":
            try:
                lane_angle = float(lane_angle)
            except ValueError:
                raise ParameterError(f"--lane-angle {lane_angle!r} must be degrees or 'auto'") from None
        else:
            return round(long_axis_bearing(area), 2)
    if not math.isfinite(lane_angle):
        raise ParameterError(f"--lane-angle {lane_angle!r} must be a finite number of degrees")
    return float(lane_angle) % 180.0


def centres_inside(area_g: BaseGeometry, s: float, shape) -> np.ndarray:
    """Mask [y, x] of the cells whose centre ((x + 0.5) s, (y + 0.5) s) ``area_g`` contains
    (``shapely.contains_xy``; grid-frame metres, ``area_g`` prepared). Exactly that test, made
    one by one only for the cells of the blocks across the boundary (:func:`_blocks`)."""
    return _centres_inside(area_g, s, shape)[0]


def _centres_inside(area_g: BaseGeometry, s: float, shape) -> tuple[np.ndarray, np.ndarray]:
    """:func:`centres_inside`, and the mask [y, x] of the cells of the finest blocks whose closed
    square meets ``area_g``'s boundary (the blocks neither inside nor disjoint: a block holding a
    boundary point intersects ``area_g`` and is not properly inside it, nor is the coarser block
    holding it)."""
    h, w = shape
    nav, unsure = _blocks(area_g, s, 0, w, 0, h, inside=shapely.contains_properly)
    nav = nav.copy()
    ys, xs = cells_where(unsure)
    nav[ys, xs] = shapely.contains_xy(area_g, (xs + 0.5) * s, (ys + 0.5) * s)
    return nav, unsure


# Orthogonal moves, and diagonal moves with the two cells they pass (no corner cutting).
_LEGS = ((1, 0), (0, 1), (1, 1), (1, -1))
#: The 8 (dx, dy) leg directions of a cell, in the order the original loop tried them.
_DIRS = np.array([(sx * dx, sx * dy) for dx, dy in _LEGS for sx in (1, -1)], dtype=np.int64)


def _near_boundary(boundary: BaseGeometry, s: float, dist: float, shape,
                   sizes: tuple[int, ...] = _BLOCKS) -> np.ndarray:
    """Mask [y, x] of the cells of the blocks (of ``sizes`` cells, coarse to fine, as in
    :func:`_blocks`) whose square is within ``dist`` of ``boundary`` (prepared), a hair more
    against rounding: every cell whose centre is within ``dist`` is in it."""
    h, w = shape
    pad = dist * (1 + 1e-6) + 1e-9
    gy, gx = np.mgrid[0:h:sizes[0], 0:w:sizes[0]]
    gx, gy = gx.ravel(), gy.ravel()
    for level, block in enumerate(sizes):
        boxes = shapely.box(gx * s, gy * s, np.minimum(gx + block, w) * s, np.minimum(gy + block, h) * s)
        near = shapely.dwithin(boundary, boxes, pad)
        gx, gy = gx[near], gy[near]
        if level + 1 == len(sizes):
            break
        gx, gy = _split(gx, gy, block, sizes[level + 1], w, h)
    return _mark(gx, gy, 0, 0, sizes[-1], shape)


def _near_boundary_cells(nav: np.ndarray, area_g: BaseGeometry, s: float, *,
                         crossing: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(xs, ys) of the ``nav`` cells whose centre is within 0.75 s of ``area_g``'s boundary, in
    row-major order: the cells :func:`_drop_legs_leaving` visits (of a ``nav`` that has since
    lost cells, those still navigable). ``crossing``: the cells of the blocks across the
    boundary (:func:`_centres_inside`), from which the cells to test are found without block
    tests of their own, when ``area_g`` lies inside the grid."""
    boundary = area_g.boundary
    shapely.prepare(boundary)
    h, w = nav.shape
    minx, miny, maxx, maxy = area_g.bounds
    if crossing is not None and minx >= 0 and miny >= 0 and maxx <= w * s and maxy <= h * s:
        # a centre within 0.75 s of a boundary point has that point in its cell's closed square
        # grown by a quarter cell, so in its own or a neighbour's square: a cell of a block
        # holding a boundary point (every such block is one of ``crossing``'s)
        candidates = _grown_by_a_cell(crossing)
    else:
        candidates = _near_boundary(boundary, s, s * 0.75, nav.shape)
    ys, xs = cells_where(nav & candidates)
    near = shapely.dwithin(boundary, shapely.points((xs + 0.5) * s, (ys + 0.5) * s), s * 0.75)
    return xs[near], ys[near]


def _grown_by_a_cell(mask: np.ndarray) -> np.ndarray:
    """``mask`` ([y, x] bool) and the 8 neighbours of each of its cells."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    rows = out.copy()
    out[:, 1:] |= rows[:, :-1]
    out[:, :-1] |= rows[:, 1:]
    return out


def _drop_legs_leaving(nav: np.ndarray, area_g: BaseGeometry, s: float, *, near=None) -> None:
    """Drop navigable cells whose leg to a navigable neighbour leaves ``area_g`` (only cells
    near the boundary can have one: within s/sqrt(2) of it).

    The cells within 0.75 s of the boundary are visited in row-major order; a cell is dropped
    when one of its legs to a cell that is still navigable (a diagonal one only when the two
    cells it passes are navigable too) is not covered by ``area_g``; repeated until nothing
    changes. Which legs leave is geometry alone, so it is computed once for every candidate leg,
    in one vectorised ``covers``; only the visiting order, which decides which end of a leaving
    leg is dropped, is a loop, over the cells that have a leaving leg. ``near``: the
    :func:`_near_boundary_cells` of a ``nav`` with these cells and maybe more."""
    h, w = nav.shape
    # the navigable cells whose centre is within 0.75 s of the boundary, in row-major order
    xs, ys = _near_boundary_cells(nav, area_g, s) if near is None else near
    still = nav[ys, xs]
    xs, ys = xs[still], ys[still]
    if not len(xs):
        return
    nx, ny = xs[:, None] + _DIRS[:, 0], ys[:, None] + _DIRS[:, 1]
    inb = (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
    cx, cy = np.where(inb, nx, 0), np.where(inb, ny, 0)
    diag = np.all(_DIRS != 0, axis=1)[None, :]
    cand = inb & nav[cy, cx] & (~diag | (nav[ys[:, None], cx] & nav[cy, xs[:, None]]))
    ci, di = cells_where(cand)
    leaves = np.zeros(cand.shape, dtype=bool)
    if len(ci):
        a = np.column_stack([(xs[ci] + .5) * s, (ys[ci] + .5) * s])
        b = np.column_stack([(nx[ci, di] + .5) * s, (ny[ci, di] + .5) * s])
        legs = shapely.linestrings(np.stack([a, b], axis=1))
        leaves[ci, di] = ~shapely.covers(area_g, legs)
    rows = np.flatnonzero(leaves.any(axis=1))
    # nav only loses cells, so a leg that was no candidate never becomes one
    for _ in range(8):
        changed = False
        for i in rows.tolist():
            x, y = int(xs[i]), int(ys[i])
            if not nav[y, x]:
                continue
            for d in np.flatnonzero(leaves[i]).tolist():
                ex, ey = int(nx[i, d]), int(ny[i, d])
                if not nav[ey, ex]:
                    continue
                if diag[0, d] and not (nav[y, ex] and nav[ey, x]):
                    continue
                nav[y, x] = False
                changed = True
                break
        if not changed:
            return


def with_edge_margin(grid: SurveyGrid, margin_m: float) -> SurveyGrid:
    """``grid`` with the navigable cells kept ``margin_m`` (metres, >= 0) inside the survey's
    edge: a cell whose centre is nearer the edge is dropped, and so is one whose leg to a
    navigable neighbour comes nearer (as :func:`grid_survey` drops legs leaving the survey).
    Raises :class:`ParameterError` for a margin that is negative or not finite, and
    :class:`GeometryError` when no cell is left."""
    if not isinstance(margin_m, (int, float)) or not math.isfinite(margin_m) or margin_m < 0:
        raise ParameterError(f"--edge-margin {margin_m!r} must be a finite number >= 0 metres")
    if margin_m == 0:
        return grid
    s = grid.cell_size
    # a buffer's rounded corners are chords, nearer the edge than its radius: 16 segments a
    # quarter come at most 0.5 % nearer (path/swath.py margin_buffer)
    area_g = grid.area_grid().buffer(-_INSET_M - float(margin_m) / math.cos(math.pi / 64))
    shapely.prepare(area_g)
    inside, crossing = _centres_inside(area_g, s, grid.navigable.shape)
    nav = grid.navigable & inside
    _drop_legs_leaving(nav, area_g, s, near=_near_boundary_cells(nav, area_g, s, crossing=crossing))
    if not nav.any():
        raise GeometryError(f"{grid.survey.name}: no navigable cell is {margin_m:g} m inside the "
                            "survey's edge; lower --edge-margin")
    nav.setflags(write=False)
    from dataclasses import replace
    return replace(grid, navigable=nav)
