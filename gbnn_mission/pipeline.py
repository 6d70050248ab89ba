"""Survey -> grid -> plan -> route -> mission parts -> layers and report: the one pipeline the
``plan`` command, the demo and the replanning service call.

:func:`plan_on_grid` is the planning path itself (planner, route, mission parts) from a start cell,
with the covered cells and the heading as inputs: :func:`plan_survey` calls it for a new survey and
the service's replans (replan/remainder.py) call it for the rest of one. The planner is called in one
place, :func:`run_planner`, so the planning mode and the sweep can be switched.
"""

from __future__ import annotations

import functools
import gc
from dataclasses import dataclass, replace

import numpy as np
import shapely

from gbnn_mission.export.layers import MapLayers
from gbnn_mission.export.qgc_plan import PlanFence
from gbnn_mission.geo.gridding import MAX_CELLS, Beside, Keepout, SurveyGrid, grid_survey, with_edge_margin
from gbnn_mission.geo.launch import DEFAULT_MAX_TRANSIT_M, default_launch, launch_entry, leg_from_outside_ok
from gbnn_mission.geo.survey import Survey
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.build import MissionOptions, build_mission
from gbnn_mission.mission.duration import estimate_duration_s
from gbnn_mission.mission.items import Mission
from gbnn_mission.path.metrics import path_metrics
from gbnn_mission.path.route import Route, build_route, turn_angles
from gbnn_mission.path.swath import (EdgeOptions, EdgeResult, cell_squares, complete_edges, margin_buffer, pass_shapes,
                                    sail_area, unswept, water_m)
from gbnn_mission.planner import plan
from gbnn_mission.planner.base import SWEEPS, sweep_moves
from gbnn_mission.planner.result import PlanResult

#: ArduSub's WPNAV_SPEED default (100 cm/s), for the duration estimate when no --speed is given.
DEFAULT_SPEED_M_S = 1.0


#: The pipeline's default sweep: survey-grade lanes (README, section Survey-grade paths).
DEFAULT_SWEEP = "lanes"


def run_planner(grid_map: GridMap, start: tuple[int, int], *, algorithm: str = "gbnn",
                sweep: str = DEFAULT_SWEEP, covered: np.ndarray | None = None, heading=None,
                progress=None) -> PlanResult:
    """The single planner call of the pipeline (GBNN in its fast mode; ``algorithm="bnn"``: the
    BNN baseline, for comparison). ``sweep``: "lanes" or "paper" (planner/base.py SWEEPS).
    ``covered`` ([y, x] bool) and ``heading`` carry a replan's state. ``progress(covered,
    reachable)`` is called now and then."""
    sweep_moves(sweep)  # an unknown sweep is refused before any work
    if algorithm == "bnn":
        from gbnn_mission.planner import bnn  # the baseline: imported when asked for
        return bnn.plan_grid(grid_map, start=start, covered=covered, heading=heading, sweep=sweep)
    return plan(grid_map, start=start, mode="fast", progress=progress, covered=covered,
                heading=heading, sweep=sweep)


def sailed_cells(path: np.ndarray) -> np.ndarray:
    """The path without BNN's stays (a wait in a cell is no waypoint); GBNN paths are unchanged."""
    return path[np.r_[True, np.any(path[1:] != path[:-1], axis=1)]] if len(path) else path


def leg_check(grid: SurveyGrid, *, edge_margin: float = 0.0):
    """``leg_ok(a, b)`` for :func:`build_route`: the straight leg between the centres of cells a
    and b lies inside the survey (``edge_margin`` metres inside its edge) and clear of every grown
    obstacle (exact, in metres)."""
    area = grid.area_m if edge_margin <= 0 else grid.area_m.buffer(-margin_buffer(edge_margin), quad_segs=8)
    keep = grid.keepout_union_m()
    shapely.prepare(area)
    if not keep.is_empty:
        shapely.prepare(keep)

    def leg_ok(a, b) -> bool:
        leg = shapely.LineString(grid.cell_to_metres([a, b]))
        return bool(area.covers(leg)) and (keep.is_empty or not keep.intersects(leg))

    def many(a, b) -> np.ndarray:  # (N, 2) cells a and b: the same tests, vectorised
        legs = shapely.linestrings(np.stack([grid.cell_to_metres(a), grid.cell_to_metres(b)], axis=1))
        ok = shapely.covers(area, legs)
        return ok if keep.is_empty else ok & ~shapely.intersects(keep, legs)
    leg_ok.many = many
    return leg_ok


def make_route(grid: SurveyGrid, result: PlanResult, sweep: str = DEFAULT_SWEEP, *,
               edge_margin: float = 0.0) -> Route:
    """The route the vehicle sails for ``result``: with the "lanes" sweep, transits pulled taut over
    the final map's navigable cells (each pulled leg checked exactly against the survey and the
    grown obstacles); with the paper's sweep, the cell path as the paper sails it."""
    passable = result.free if sweep == "lanes" else None
    return build_route(result.path, result.move_kind_codes, passable, overlaps=result.move_overlaps,
                       leg_ok=leg_check(grid, edge_margin=edge_margin) if passable is not None else None,
                       see_through=~grid.navigable, steps=(result.steps, result.step_codes))


def _home_cell(grid: SurveyGrid, free: np.ndarray, lat: float, lon: float, *, candidates: int = 400):
    """The free cell nearest home (lat, lon) whose straight leg to home is clear of every grown
    obstacle and of every cell blocked since gridding (a dynamic obstacle), and stays inside the
    survey but for the piece at home when home is outside it (a dock: geo/launch.py); None if none
    of the nearest ``candidates`` is."""
    e, n = (float(v) for v in grid.lonlat_to_metres(lon, lat))
    ys, xs = np.nonzero(free)
    if not len(xs):
        return None
    cells = np.column_stack([xs, ys])
    centres = grid.cell_to_metres(cells)
    order = np.argsort(np.hypot(centres[:, 0] - e, centres[:, 1] - n))[:candidates]
    area, keep = grid.area_m, grid.keepout_union_m()
    shapely.prepare(area)
    dynamic = grid.navigable & ~free
    s = grid.cell_size
    for i in order:
        leg = shapely.LineString([(e, n), tuple(centres[i])])
        if leg.length and not ((keep.is_empty or not keep.intersects(leg))
                               and leg_from_outside_ok(area, (e, n), tuple(centres[i]))):
            continue
        if dynamic.any():  # sample the leg every quarter cell against the dynamic obstacles
            k = max(int(leg.length / (0.25 * s)), 1)
            pts = np.array([leg.interpolate(t, normalized=True).coords[0] for t in np.linspace(0, 1, k + 1)])
            u, v = grid.frame.to_grid(pts[:, 0], pts[:, 1])
            cx, cy = np.floor(np.asarray(u) / s).astype(int), np.floor(np.asarray(v) / s).astype(int)
            inside = (cx >= 0) & (cy >= 0) & (cx < grid.width) & (cy < grid.height)
            if dynamic[cy[inside], cx[inside]].any():
                continue
        return (int(cells[i, 0]), int(cells[i, 1]))
    return None


def return_route(grid: SurveyGrid, free: np.ndarray, frm: tuple[int, int],
                 home_latlon: tuple[float, float]) -> np.ndarray:
    """The cells (vertices, after ``frm``) of a clear route from cell ``frm`` back to the cell
    from which home is in straight sight: a shortest path over the free cells, pulled taut
    (each leg in sight and checked exactly, as transits are). Raises :class:`MissionError` when
    home cannot be reached that way (e.g. home outside the survey): choose another end."""
    from gbnn_mission.errors import MissionError
    from gbnn_mission.grid.moves import geodesic_path
    from gbnn_mission.path.transit import pull_path
    target = _home_cell(grid, free, *home_latlon)
    where = f"--end rtl: home {home_latlon[0]:.7f},{home_latlon[1]:.7f}"
    if target is None:
        raise MissionError(f"{where} is not in straight, clear sight of any navigable cell (behind "
                           "an obstacle, or reached only by leaving and re-entering the survey); use "
                           "--end surface or loiter")
    if tuple(target) == tuple(frm):
        return np.zeros((0, 2), np.int64)
    goal = np.zeros_like(free)
    goal[target[1], target[0]] = True
    path = geodesic_path(free, tuple(frm), goal)
    if path is None:
        raise MissionError(f"{where}: no navigable route from the end of the survey back to it; "
                           "use --end surface or loiter")
    cells = np.asarray([tuple(frm)] + [tuple(c) for c in path], dtype=np.int64)
    keep = pull_path(free, cells)
    ok = leg_check(grid)
    out = []
    for a, b in zip(keep[:-1].tolist(), keep[1:].tolist()):
        if b - a > 1 and not ok(cells[a], cells[b]):
            out.extend(cells[a + 1:b + 1].tolist())
        else:
            out.append(cells[b].tolist())
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


@dataclass(frozen=True)
class GridPlan:
    """One planning run on a grid: the planner's result, the route, the mission parts, and the
    track the missions sail (``track``: (N, 2) float cell coordinates, the route finished to the
    water's edges by path/swath.py; the route's own cells when edges were not completed)."""

    result: PlanResult
    route: Route
    missions: tuple[Mission, ...]
    track: np.ndarray | None = None
    edges: EdgeResult | None = None


@dataclass(frozen=True)
class EdgeWater:
    """The water the edge stage finishes a route to (grid metres): ``water_g``, the sail area
    ``safe`` inside it, and ``shapes``, the passes' shapes being made on a thread
    (path/swath.py :func:`pass_shapes`; None without passes)."""

    water_g: object
    safe: object
    shapes: object = None


def edge_water_of(grid: SurveyGrid, *, free: np.ndarray | None = None, hazards_m=None, edge_margin: float = 0.0,
                  passes: bool = True) -> EdgeWater:
    """The survey minus every grown keepout, ``hazards_m`` (obstacles added since, grown,
    projected metres) and the cells ``free`` lost, in grid metres, its sail area (``edge_margin``
    inside the survey's edge) and, with ``passes``, its passes' shapes started on a thread: made
    before the planner runs, while it runs (the C planner and GEOS both run without the GIL)."""
    water_g = grid.frame.geometry_to_grid(water_m(grid, hazards=hazards_m, free=free))
    safe = sail_area(water_g, grid.area_grid(), edge_margin=edge_margin)
    return EdgeWater(water_g, safe, pass_shapes(water_g, safe, grid.cell_size) if passes else None)


def edge_track(grid: SurveyGrid, route: Route, *, free: np.ndarray | None = None, hazards_m=None,
               swept_m=None, covered: np.ndarray | None = None, edge_margin: float = 0.0, at_end: bool = True,
               edges: EdgeOptions = EdgeOptions(), water: EdgeWater | None = None) -> EdgeResult:
    """``route`` finished to the water's edges (path/swath.py :func:`complete_edges`), in grid
    metres: lane ends run on to the edge, passes where water is left unswept. The water
    (``water``, or :func:`edge_water_of` of ``free``, ``hazards_m`` and ``edge_margin``: legs keep
    that far inside the survey's edge) is the survey minus every grown keepout, ``hazards_m`` and
    the cells ``free`` lost; ``swept_m`` (projected metres; without it, the squares of the
    ``covered`` cells) was swept already."""
    s = grid.cell_size
    fr = grid.frame
    if water is None:
        water = edge_water_of(grid, free=free, hazards_m=hazards_m, edge_margin=edge_margin, passes=edges.passes)
    water_g, safe = water.water_g, water.safe
    pts = (np.asarray(route.cells, float) + 0.5) * s
    swept_g = None if swept_m is None else fr.geometry_to_grid(swept_m)
    if swept_g is None and covered is not None and covered.any():
        # without the water the vehicle's track swept (``swept_m``), the covered cells' squares
        # count as swept: this vehicle's before a replan, or the fleet's other vehicles' parts
        swept_g = cell_squares(covered, s)
    return complete_edges(pts, route.transit, water_g, safe, s, at_end=at_end, swept_g=swept_g,
                          options=edges, shapes=water.shapes)


def collector_paused(fn):
    """``fn`` run with Python's cyclic garbage collector paused (as it was again after it): a plan
    makes a hundred thousand short-lived geometries and arrays and no reference cycles, and the
    collections their allocations set off found nothing to free (the 2 km survey's plan: 213-214
    collections, two of them over every object, 54-81 ms on the loaded 2-core machine). Reference
    counting frees everything as before. Planning on two threads at once only loses the pause."""
    @functools.wraps(fn)
    def paused(*args, **kwargs):
        was = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if was:
                gc.enable()
    return paused


@collector_paused
def plan_on_grid(grid: SurveyGrid, start: tuple[int, int], *, launch_latlon: tuple[float, float],
                 options: MissionOptions = MissionOptions(), free: np.ndarray | None = None,
                 covered: np.ndarray | None = None, heading=None, sweep: str = DEFAULT_SWEEP,
                 algorithm: str = "gbnn", progress=None, edges: EdgeOptions | None = EdgeOptions(),
                 edge_margin: float = 0.0, hazards_m=None, swept_m=None,
                 edge_water: np.ndarray | None = None, end_at_route: bool = False) -> GridPlan:
    """Plan coverage on ``grid`` from cell ``start`` and build the mission parts (home =
    ``launch_latlon``). ``free`` ([y, x] bool, default the navigable cells) is the map as it is now
    (a replan's dynamic obstacles); ``covered`` and ``heading`` carry what the vehicle has done.
    The first leg of the missions goes from home to ``start``. ``edges``: how the route is
    finished to the water's edges (:func:`edge_track`; None: the route as planned, through the
    cell centres), with ``edge_margin``, ``hazards_m`` (obstacles added since gridding, grown,
    projected metres), ``swept_m`` (the water the vehicle has swept already) and ``edge_water``
    ([y, x] bool, default ``free``: the cells whose water the edge stage may sail; a fleet's
    vehicle gets its own part, the others' kept a cell away as obstacles are). ``end_at_route``:
    the track ends at the route's last cell (always with a way home), not at an edge pass after
    it: a replan's vehicle then holds in a cell the planner reached, where the next plan starts."""
    if edge_water is None and swept_m is None and covered is not None and covered.any():
        # what a vehicle swept is known only by its covered cells: their water was swept when it
        # sailed them (a plan finished to the edges), so a replan finishes the edges of the rest
        # only (else each replan would sail the same passes again)
        edge_water = (grid.navigable if free is None else free) & ~covered
    # the edge stage's water and its passes' shapes, made while the planner runs
    water = None if edges is None else edge_water_of(grid, free=free if edge_water is None else edge_water,
                                                     hazards_m=hazards_m, edge_margin=edge_margin,
                                                     passes=edges.passes)
    grid_map = GridMap(grid.navigable if free is None else free, name=grid.survey.name)
    result = run_planner(grid_map, start, algorithm=algorithm, sweep=sweep, covered=covered,
                         heading=heading, progress=progress)
    route = make_route(grid, result, sweep, edge_margin=edge_margin)
    back = None
    if options.end == "rtl":
        back = return_route(grid, result.free, tuple(route.cells[-1]), launch_latlon)
    track, done = finished_track(grid, route, sweep=sweep, free=free, covered=covered, hazards_m=hazards_m,
                                 swept_m=swept_m, edge_margin=edge_margin, edges=edges,
                                 edge_water=edge_water, at_end=options.end != "rtl",
                                 end_at_route=end_at_route or back is not None, water=water)
    missions = tuple(build_mission(track, grid, options, launch_latlon=launch_latlon,
                                   return_cells=back))
    return GridPlan(result, route, missions, np.asarray(track, float), done)


def finished_track(grid: SurveyGrid, route: Route, *, sweep: str = DEFAULT_SWEEP,
                   free: np.ndarray | None = None, covered: np.ndarray | None = None, hazards_m=None,
                   swept_m=None, edge_margin: float = 0.0, edges: EdgeOptions | None = EdgeOptions(),
                   edge_water: np.ndarray | None = None, at_end: bool = True,
                   end_at_route: bool = False, water: EdgeWater | None = None) -> tuple[np.ndarray, EdgeResult | None]:
    """The track the missions of ``route`` sail, in float cells (for build_mission), and what the
    edge stage did (:func:`edge_track`; None with ``edges=None``: the route's own cells).
    ``at_end``: passes may follow the route's last vertex; ``end_at_route``: the track ends at
    the route's last cell (a way home or the next horizon starts there); ``water``: the edge
    stage's water, made already (:func:`edge_water_of`). The other parameters are
    :func:`plan_on_grid`'s."""
    if edges is None or len(route.cells) < 2:
        return route.cells, None
    if sweep != "lanes":
        # the paper's route is its cell path: a transit leg there may pass over cells nothing else
        # sweeps (the lanes sweep ends a transit at the first such cell), so no pass replaces one
        edges = replace(edges, transits=False)
    done = edge_track(grid, route, free=free if edge_water is None else edge_water, hazards_m=hazards_m,
                      swept_m=swept_m, covered=covered, edge_margin=edge_margin,
                      at_end=at_end and not end_at_route, edges=edges, water=water)
    track = done.track / grid.cell_size - 0.5   # float cells: build_mission's cell_to_lonlat
    if end_at_route and not np.allclose(track[-1], route.cells[-1]):
        track = np.vstack([track, route.cells[-1:]])   # back along the lane it ran on
    return track, done


@dataclass(frozen=True)
class SurveyPlan:
    """Everything one planning run produced."""

    grid: SurveyGrid
    result: PlanResult
    launch_latlon: tuple[float, float]
    missions: tuple[Mission, ...]
    layers: MapLayers
    fence: PlanFence
    report: dict


@collector_paused
def plan_survey(survey: Survey, *, cell_size: float, lane_angle: float | str = "auto",
                crs: str | int | None = None, start_latlon: tuple[float, float] | None = None,
                options: MissionOptions = MissionOptions(), max_cells: int = MAX_CELLS,
                algorithm: str = "gbnn", sweep: str = DEFAULT_SWEEP, progress=None,
                max_transit_m: float = DEFAULT_MAX_TRANSIT_M, edge_margin: float = 0.0,
                edges: EdgeOptions | None = EdgeOptions()) -> SurveyPlan:
    """Grid ``survey``, plan coverage from the launch point, and build the mission parts.

    ``start_latlon`` (lat, lon) is the launch point, inside the survey or outside it (a dock; at
    most ``max_transit_m`` from it): the mission sails a clear straight transit from it to the
    nearest cell it can reach (geo/launch.py). By default the launch point is the centre of the
    first navigable cell in lane order. ``sweep``: "lanes" (default, survey-grade) or "paper".
    ``edges`` and ``edge_margin`` (metres the track keeps inside the survey's edge): how the route
    is finished to the water's edges (:func:`plan_on_grid`; docs/swath.md).
    Raises the package's errors (see :func:`grid_survey`, :func:`launch_entry`, :func:`build_mission`).
    """
    if sweep not in SWEEPS:
        sweep_moves(sweep)  # raises, naming the choices
    grid = grid_survey(survey, cell_size=cell_size, lane_angle=lane_angle, crs=crs, max_cells=max_cells)
    grid = with_edge_margin(grid, edge_margin)
    if start_latlon is None:
        start, start_latlon = default_launch(grid)
    else:
        start = launch_entry(grid, *start_latlon, max_transit_m=max_transit_m).cell
    # the report's covered area needs, for each cell across the survey's edge, its square's
    # intersection with the survey: the survey alone decides those, and GEOS runs them without
    # the GIL, so they are computed on a thread while the planner (C, without the GIL too) runs;
    # the thread gets geometries of its own (the route prepares the grid's survey meanwhile)
    areas = Beside(grid.cell_areas, grid.navigable, area_grid=grid.area_grid())
    try:
        gp = plan_on_grid(grid, start, launch_latlon=start_latlon, options=options, sweep=sweep,
                          algorithm=algorithm, progress=progress, edges=edges, edge_margin=edge_margin)
    finally:
        areas.join()
    swept = measure_swept(grid, track_metres(grid, gp.missions, start_latlon), gp.edges)
    layers = map_layers(grid, gp.missions, start_latlon, swept=swept)
    return SurveyPlan(grid, gp.result, start_latlon, gp.missions, layers,
                      plan_fence(grid, start_latlon, first_cell=start),
                      survey_report(grid, gp, start_latlon, options, sweep=sweep,
                                    cell_areas=areas.result(), edge_margin=edge_margin, swept=swept))


def map_layers(grid: SurveyGrid, missions, launch_latlon, *, swept: "SweptFigures | None" = None) -> MapLayers:
    lat, lon = _positions(missions, launch_latlon)
    track = ((launch_latlon[1], launch_latlon[0]), *zip(lon[1:].tolist(), lat[1:].tolist()))
    # every geometry to lon/lat in one transform: the keepouts, then the swept and unswept water
    shown = [k.geometry for k in grid.keepouts] + ([] if swept is None else [swept.swept_m, swept.unswept_m])
    ll = grid.geometries_to_lonlat(shown)
    keep = tuple(Keepout(g, k.label, k.clearance_m, k.source, k.cause) for g, k in zip(ll, grid.keepouts))
    extra = {} if swept is None else {"swath": ll[-2], "unswept": ll[-1], "swept_share": swept.share}
    return MapLayers(grid.survey.name, grid.survey.area, keep, track, tuple(missions), grid.epsg, **extra)


def _ring(ring) -> tuple:
    c = shapely.get_coordinates(ring)[:-1]
    return tuple(zip(c[:, 1].tolist(), c[:, 0].tolist()))


def plan_fence(grid: SurveyGrid, launch_latlon, *, first_cell=None) -> PlanFence:
    """Survey as inclusion polygon(s); islands and grown obstacles as exclusions (an obstacle
    given as a point becomes a circle of its clearance); the launch point as rally point. A launch
    point outside the survey (``first_cell``: where its transit enters) widens the inclusion by a
    corridor along the transit (a cell, at least 5 m, each side), so that a fence-enabled vehicle
    is not in breach at the dock."""
    area = grid.survey.area
    if first_cell is not None:
        e, n = (float(v) for v in grid.lonlat_to_metres(launch_latlon[1], launch_latlon[0]))
        if not grid.area_m.covers(shapely.Point(e, n)):
            leg = shapely.LineString([(e, n), tuple(grid.cell_to_metres([first_cell])[0])])
            corridor = leg.buffer(max(grid.cell_size, 5.0), quad_segs=4)
            area = shapely.union(area, grid.geometry_to_lonlat(corridor))
    inc = tuple(_ring(p.exterior) for p in shapely.get_parts(area))
    circle = [k.source is not None and k.source.geom_type == "Point" and k.clearance_m > 0 for k in grid.keepouts]
    circles = tuple((k.source.y, k.source.x, k.clearance_m) for k, c in zip(grid.keepouts, circle) if c)
    shapes = [k.geometry for k, c in zip(grid.keepouts, circle) if not c]
    # each as its buffer(0), a line or a point without clearance grown by 10 cm; to lon/lat at once
    grown = shapely.buffer(np.asarray(shapes, dtype=object), [0.0 if g.area else 0.1 for g in shapes], quad_segs=16)
    exc = tuple(_ring(p.exterior) for p in shapely.get_parts(grid.geometries_to_lonlat(grown)))
    return PlanFence(inc, exc, circles, ((launch_latlon[0], launch_latlon[1], 0.0),))


def covered_area_m2(grid: SurveyGrid, covered: np.ndarray, cell_areas=None) -> float:
    """Area of the survey (projected metres) inside the squares of the covered cells
    (``cell_areas``: :meth:`SurveyGrid.cell_areas` computed already)."""
    return grid.covered_area_m2(covered, cell_areas)


def _item_fields(missions, *fields: str) -> list[np.ndarray]:
    """The ``fields`` (float arrays) of every item of ``missions`` but each part's home
    (:meth:`Mission.column`: read at C speed once per part and field)."""
    return [np.concatenate([m.column(f)[1:] for m in missions]) if missions else np.zeros(0) for f in fields]


def _positions(missions, launch_latlon) -> tuple[np.ndarray, np.ndarray]:
    """(lat, lon) of the launch point, then of every positioned item of every part but a point
    equal to the one before (a part starts where the last ended: that point once)."""
    command, x, y = _item_fields(missions, "command", "x", "y")
    # MissionItem.has_position, item by item, and its lat / lon (x / 1e7: the same division)
    at = (command < mavcodes.MAV_CMD_NAV_LAST) & (command != mavcodes.MAV_CMD_NAV_RETURN_TO_LAUNCH) \
        & ((x != 0) | (y != 0))
    lat = np.r_[launch_latlon[0], x[at] / 1e7]
    lon = np.r_[launch_latlon[1], y[at] / 1e7]
    # a point equal to the one before is no new point (the one before was kept, or was equal
    # to the point kept before it)
    new = np.r_[True, (lat[1:] != lat[:-1]) | (lon[1:] != lon[:-1])]
    return lat[new], lon[new]


def track_metres(grid: SurveyGrid, missions, launch_latlon) -> np.ndarray:
    """The waypoint track the missions sail, in projected metres: the launch point, then every
    positioned item of every part (a part starts where the last ended: that point once; points
    within 1 cm of the last are one point)."""
    lat, lon = _positions(missions, launch_latlon)
    e, n = grid.lonlat_to_metres(lon, lat)
    pts = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
    # the launch point at a cell centre and the first waypoint differ by the 1e-7 degree rounding
    step = np.r_[np.inf, np.hypot(*np.diff(pts, axis=0).T)] if len(pts) > 1 else np.full(len(pts), np.inf)
    return pts[step > 0.01]


def depth_plan(options: MissionOptions) -> list[dict]:
    """The report's depth of each part of the mission: the survey's frame and depth (or altitude),
    after the descent of an altitude mission (mission/build.py, docs/seabed.md)."""
    frame = mavcodes.enum_name("MAV_FRAME", options.frame)
    if options.altitude is None:
        return [{"part": "survey", "frame": frame, "depth_m": -options.z,
                 "describe": f"{-options.z:g} m below the surface ({frame})"}]
    parts = []
    if options.descent_depth is not None:
        f = mavcodes.enum_name("MAV_FRAME", mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        parts.append({"part": "descent", "frame": f, "depth_m": options.descent_depth,
                      "describe": f"down to {options.descent_depth:g} m below the surface ({f}) over the "
                                  f"first waypoint"})
    parts.append({"part": "survey", "frame": frame, "altitude_m": options.altitude,
                  "describe": f"{options.altitude:g} m above the seabed ({frame}, rangefinder)"})
    return parts


@dataclass(frozen=True)
class SweptFigures:
    """The water a track sweeps (path/swath.py, docs/swath.md), in projected metres: the
    navigable water within its swath (``swept_m``: the track grown by half the spacing), the
    water it leaves (``unswept_m``, pieces of at least 1 cm2), the ``share`` swept, the water's
    area."""

    swept_m: object
    unswept_m: object
    share: float
    water_m2: float


def measure_swept(grid: SurveyGrid, track_m: np.ndarray, edges: EdgeResult | None = None) -> SweptFigures:
    """:class:`SweptFigures` of the exported track ``track_m`` (projected metres): the water
    left unswept (path/swath.py :func:`unswept`), its share, and the water swept as the water
    less what is left (the same set as the water within the swath). With ``edges`` (what the
    edge stage did on the grid's own water, :func:`water_m`, with nothing swept before): from
    the water its track left (:func:`exported_left`), not from the whole swath again."""
    water = water_m(grid)
    left = unswept(track_m, water, grid.cell_size) if edges is None or edges.leaves is None \
        else exported_left(grid, track_m, edges)
    share = 1.0 if water.area == 0 else 1.0 - float(left.area / water.area)
    parts = shapely.get_parts(left)
    pieces = parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) >= 1e-4)]
    return SweptFigures(shapely.difference(water, left),
                        shapely.multipolygons(pieces) if len(pieces) else shapely.Polygon(), share, float(water.area))


def exported_left(grid: SurveyGrid, track_m: np.ndarray, edges: EdgeResult) -> object:
    """The water (projected metres) the exported track ``track_m`` leaves, from the water the
    edge stage's track left (:meth:`EdgeResult.left_of`, grid metres): a waypoint within 2 cm of
    a vertex of that track is that vertex (the 1e-7 degree rounding of the waypoints undone: the
    swath's radius has 1.2 cm for it, path/swath.py ROUNDING_M), and the legs the export added
    (the launch point's, the way home) or merged (collinear waypoints) are taken off or put back
    (path/swath_update.py). The water :func:`unswept` of the track so placed leaves (to the
    polygons of round ends, and within 2 cm of the swath's edge)."""
    fr = grid.frame
    tg = snapped(np.column_stack(fr.to_grid(track_m[:, 0], track_m[:, 1])), np.asarray(edges.track, float), 0.02)
    return fr.geometry_from_grid(edges.left_of(tg))


def snapped(pts: np.ndarray, to: np.ndarray, within: float) -> np.ndarray:
    """``pts`` ((N, 2)), each point within ``within`` of a point of ``to`` ((M, 2)) moved onto
    the nearest such one (the candidates of each found by its coordinate along the first axis)."""
    pts = np.array(pts, float)
    if not len(pts) or not len(to):
        return pts
    o = np.argsort(to[:, 0], kind="stable")
    xs = to[o, 0]
    lo = np.searchsorted(xs, pts[:, 0] - within, side="left")
    n = np.searchsorted(xs, pts[:, 0] + within, side="right") - lo
    i = np.repeat(np.arange(len(pts)), n)
    j = o[np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)]
    d = np.hypot(*(to[j] - pts[i]).T)
    keep = d <= within
    i, j, d = i[keep], j[keep], d[keep]
    best = np.lexsort((d, i))
    first = best[np.r_[True, i[best][1:] != i[best][:-1]]] if len(best) else best
    pts[i[first]] = to[j[first]]
    return pts


def swept_figures(swept: SweptFigures, *, edge_margin: float = 0.0) -> dict:
    """The report's swept-water fields: ``swept_share`` (the share of the navigable water within
    half a spacing of the exported track), ``navigable_water_m2``, ``unswept_water_m2``,
    ``edge_margin_m``."""
    return {"swept_share": swept.share, "navigable_water_m2": swept.water_m2,
            "unswept_water_m2": swept.water_m2 * (1.0 - swept.share), "edge_margin_m": float(edge_margin)}


def survey_report(grid: SurveyGrid, gp: GridPlan, launch_latlon, options, *,
                  sweep: str = DEFAULT_SWEEP, cell_areas=None, edge_margin: float = 0.0,
                  swept: SweptFigures | None = None) -> dict:
    """The JSON report of ``plan`` (see the README, section From a geo-referenced survey for
    every field). ``cell_areas``: the grid's :meth:`SurveyGrid.cell_areas`, if computed already."""
    result, missions = gp.result, gp.missions
    cells = result.path[:1]  # the start cell (what sailed_cells keeps first), without a pass over the path
    pts = track_metres(grid, missions, launch_latlon)
    legs = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    length = float(legs.sum())
    speed = options.speed or DEFAULT_SPEED_M_S
    m = result.metrics()
    pm = path_metrics(result, gp.route)
    survey_area = float(grid.area_m.area)
    covered = covered_area_m2(grid, result.covered, cell_areas)
    nav = int(np.count_nonzero(grid.navigable))
    le, ln = (float(v) for v in grid.lonlat_to_metres(launch_latlon[1], launch_latlon[0]))
    ce, cn = grid.cell_to_metres(cells[:1])[0]
    transit = float(np.hypot(ce - le, cn - ln))  # the launch point's straight leg to the first cell
    return {
        "survey": grid.survey.name, "crs": f"EPSG:{grid.epsg}", "epsg": grid.epsg,
        "cell_size_m": grid.cell_size, "lane_angle_deg": grid.lane_angle_deg,
        "grid_width": grid.width, "grid_height": grid.height,
        "navigable_cells": nav, "unreachable_cells": m["unreachable_cells"],
        "covered_cells": m["covered_cells"],
        "survey_area_m2": survey_area, "covered_area_m2": covered,
        "coverage_rate": covered / survey_area if survey_area else 0.0,
        "navigable_coverage_rate": m["covered_cells"] / nav if nav else 0.0,
        # the water the sensor swept (docs/swath.md): the exported track grown by half the
        # spacing against the survey minus every grown obstacle; coverage_rate counts cells
        **swept_figures(swept or measure_swept(grid, pts), edge_margin=edge_margin),
        "sweep": sweep,
        "path_length_m": length, "path_length_cells": pm["path_length"],
        "transit_m": transit, "survey_path_m": length - transit,
        "transit_length_m": pm["transit_length"] * grid.cell_size,
        "length_per_cell": pm["length_per_cell"], "diagonal_moves": pm["diagonal_moves"],
        "turns": int(np.count_nonzero(turn_angles(pts) > np.radians(1.0))),
        "floor_m": nav * grid.cell_size,
        # ArduSub stops at every waypoint and loses time at each turn: mission/duration.py,
        # measured on the SITL; "length_duration_s" is the plain length / speed
        "estimated_duration_s": estimate_duration_s(
            pts, speed_m_s=options.speed,
            depth_m=-options.z if options.altitude is None else options.descent_depth),
        "length_duration_s": length / speed,
        "speed_m_s": speed,
        "launch": {"lat": launch_latlon[0], "lon": launch_latlon[1],
                   "outside_survey_m": float(grid.area_m.distance(shapely.Point(le, ln)))},
        "start_cell": [int(cells[0, 0]), int(cells[0, 1])],
        # NAV_WAYPOINT items; a part starts at the waypoint where the last one ended: once
        "waypoint_count": int(np.count_nonzero(_item_fields(missions, "command")[0] == mavcodes.MAV_CMD_NAV_WAYPOINT)
                              - max(len(missions) - 1, 0)),
        "mission_parts": len(missions), "mission_items": [len(x) for x in missions],
        "frame": mavcodes.enum_name("MAV_FRAME", options.frame), "z_m": options.z,
        "depth_plan": depth_plan(options),
        "end": options.end,
        "planner": {k: v for k, v in m.items() if k != "unreachable"},
        "unreachable": m["unreachable"],
    }
