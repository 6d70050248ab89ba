"""Replan the rest of a survey from where the vehicle is, keeping what it has covered.

Pure computation: map + covered cells + vehicle position in, cell path and mission parts out,
through the same pipeline as ``plan`` (gbnn_mission.pipeline.plan_on_grid). The safe hand-over to
the vehicle is :mod:`gbnn_mission.transport.handoff`'s job.

With a ``horizon`` (the service's replans after an obstacle change) only the next ``horizon``
planner moves are planned: the same planner, stopped early (GBNN is steppable and deterministic,
so those moves are exactly the first moves of the whole plan), and the same route and mission
building, the part ending at its last waypoint without an end item, as a split mission's parts
do. The rest is planned when that part is done. Planning a remainder of 250,000 cells takes
about a second; a horizon of :data:`HORIZON_MOVES` a few tens of milliseconds (docs/service.md,
section Replan latency).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from gbnn_mission.errors import GeometryError
from gbnn_mission.geo.launch import DEFAULT_MAX_TRANSIT_M, launch_entry
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.mission.build import MissionOptions, build_mission
from gbnn_mission.mission.items import Mission
from gbnn_mission.path.route import Route, build_route
from gbnn_mission.pipeline import (
    DEFAULT_SWEEP,
    finished_track,
    make_route,
    plan_on_grid,
    return_route,
    run_planner,
)
from gbnn_mission.planner import make_planner
from gbnn_mission.planner.base import CoveragePlanner, sweep_moves

#: Planner moves a horizon replan plans (one cell each): 40 km of survey at 4 m cells, 10 km at
#: 1 m; planned in about 40 ms on a 250,000-cell map (docs/service.md, Replan latency).
HORIZON_MOVES = 10_000

#: the 8 headings, for snapping the vehicle's heading into the grid
_DIRS = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]


@dataclass(frozen=True)
class Replan:
    """The outcome of a replan.

    Attributes:
        path: (N, 2) cells from the start cell; empty when nothing reachable is left to cover.
        missions: the mission parts for ``path`` (empty when ``path`` is).
        start_cell: where the plan starts (the vehicle's cell, or the nearest navigable one).
        vehicle_blocked: the vehicle's own cell is not navigable (inside a clearance, or off the grid).
        remaining_cells: navigable cells still uncovered and reachable from the start.
        unreachable_cells: navigable uncovered cells that cannot be reached.
        planning_seconds: time in the planner, route and mission building.
        route: the legs the missions sail (None when nothing is left).
        complete: ``path`` covers every remaining cell; False when it is a horizon's first
            moves (the last part then ends at its last waypoint, without the end item).
    """

    path: np.ndarray
    missions: list[Mission]
    start_cell: tuple[int, int] | None
    vehicle_blocked: bool
    remaining_cells: int
    unreachable_cells: int
    planning_seconds: float
    route: Route | None = None
    complete: bool = True
    #: the track the missions sail (float cells: the route finished to the water's edges,
    #: pipeline.finished_track); None when nothing is left
    track: np.ndarray | None = None

    @property
    def done(self) -> bool:
        return self.remaining_cells == 0


class NoClearLeg(GeometryError):
    """A vehicle inside a clearance (or off the grid) has no clear straight leg to a navigable cell."""


def snap_heading(grid_heading_rad: float | None):
    """A heading angle in the grid frame (radians from +x, counter-clockwise) -> a grid move."""
    if grid_heading_rad is None or not math.isfinite(grid_heading_rad):
        return None
    k = int(round(grid_heading_rad / (math.pi / 4))) % 8
    return _DIRS[k]


def nearest_free(free: np.ndarray, u: float, v: float) -> tuple[int, int] | None:
    """The free cell whose centre is nearest to grid position (u, v)."""
    ys, xs = np.nonzero(free)
    if len(xs) == 0:
        return None
    d2 = (xs + 0.5 - u) ** 2 + (ys + 0.5 - v) ** 2
    i = int(np.argmin(d2))
    return (int(xs[i]), int(ys[i]))


def clear_entry(survey_grid, free: np.ndarray, e: float, n: float, hazards_m, *, candidates: int = 200):
    """The nearest free cell that a straight leg from (e, n) reaches without touching a hazard
    (grown obstacles, in metres) other than those the vehicle is already inside; None if none."""
    here = Point(e, n)
    parts = [g for g in shapely.get_parts(hazards_m) if not g.is_empty and not g.covers(here)]
    keep = shapely.union_all(parts) if parts else None
    if keep is not None:
        shapely.prepare(keep)
    ys, xs = np.nonzero(free)
    if len(xs) == 0:
        return None
    centres = survey_grid.cell_to_metres(np.column_stack([xs, ys]))
    for i in np.argsort(np.hypot(centres[:, 0] - e, centres[:, 1] - n))[:candidates]:
        leg = LineString([(e, n), tuple(centres[i])])
        if keep is None or leg.length == 0 or not keep.intersects(leg):
            return (int(xs[i]), int(ys[i]))
    return None


def _start(free: np.ndarray, u: float, v: float, entry=None):
    """(start cell or None, vehicle_blocked) for grid position (u, v): see :func:`start_cell`.

    A blocked vehicle with an ``entry`` rule (a clear first leg) that finds no cell is never sent
    to the nearest cell anyway (that leg may cross a hazard): :class:`NoClearLeg` is raised, and
    the service keeps the vehicle holding and says why."""
    h, w = free.shape
    cell = (int(math.floor(u)), int(math.floor(v)))
    blocked = not (0 <= cell[0] < w and 0 <= cell[1] < h and free[cell[1], cell[0]])
    if blocked:
        cell = entry(free) if entry is not None else nearest_free(free, u, v)
        if cell is None and entry is not None and free.any():
            raise NoClearLeg(f"no clear first leg from the vehicle at grid ({u:.1f}, {v:.1f}): every straight leg "
                             "to the nearest navigable cells crosses a grown obstacle; it is not sent across "
                             "one (it keeps holding: move the obstacle, or steer it out by hand)")
    return cell, blocked


def start_cell(free: np.ndarray, covered: np.ndarray, u: float, v: float, *, entry=None):
    """Where a replan from grid position (u, v) starts: the vehicle's cell when it is free, else
    ``entry(free)`` (default: the nearest free cell). Returns (cell or None, vehicle_blocked,
    remaining reachable uncovered cells, unreachable uncovered cells)."""
    cell, blocked = _start(free, u, v, entry)
    todo = free & ~covered
    if cell is None:
        return None, True, 0, int(todo.sum())
    reach = reachable_mask(free, cell)
    remaining = int(np.count_nonzero(todo & reach & ~_one(cell, free.shape)))
    return cell, blocked, remaining, int(np.count_nonzero(todo & ~reach))


def plan_remaining(free, covered, u, v, *, heading=None, entry=None, sweep: str = DEFAULT_SWEEP):
    """Cell path covering the uncovered reachable cells of ``free`` from grid position (u, v),
    through the pipeline's planner call. Returns (path, start_cell, vehicle_blocked, remaining,
    unreachable, seconds)."""
    cell, blocked, remaining, unreachable = start_cell(free, covered, u, v, entry=entry)
    if cell is None or remaining == 0:
        return np.zeros((0, 2), np.int64), cell, blocked, remaining, unreachable, 0.0
    t0 = time.perf_counter()
    result = run_planner(GridMap(free, name="remaining"), cell, covered=covered & free,
                         heading=heading, sweep=sweep)
    return result.path, cell, blocked, remaining, unreachable, time.perf_counter() - t0


def _within_reach(edge_water, free: np.ndarray, cell) -> np.ndarray | None:
    """``edge_water`` less what lies beyond the cells reachable from ``cell`` and the cells next to
    them (the partial water of the cells an obstacle blocks at the edge of that reach): the
    edge stage must not sail through a gap the cells do not have into water the planner cannot
    reach, where the coverage of cells would then count cells left as reachable."""
    if edge_water is None:
        return None
    wide = reachable_mask(free, cell)
    for _ in range(2):  # two cells: the cells left out are taken off grown by one (water_m)
        near = wide.copy()
        near[1:] |= wide[:-1]
        near[:-1] |= wide[1:]
        wide = near.copy()
        wide[:, 1:] |= near[:, :-1]
        wide[:, :-1] |= near[:, 1:]
    return edge_water & wide


def _one(cell, shape) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    m[cell[1], cell[0]] = True
    return m


def replan(survey_grid, free: np.ndarray, covered: np.ndarray, lon: float, lat: float, *,
           options: MissionOptions, home_latlon: tuple[float, float], heading_deg: float | None = None,
           hazards_m=None, sweep: str = DEFAULT_SWEEP, max_transit_m: float = DEFAULT_MAX_TRANSIT_M,
           horizon: int | None = None, swept_m=None, edge_water: np.ndarray | None = None,
           keep_off_m: float = 0.0) -> Replan:
    """Replan from the vehicle at (lon, lat) with compass heading ``heading_deg``: the pipeline's
    :func:`~gbnn_mission.pipeline.plan_on_grid` with the covered cells, the start cell and the
    heading as inputs (the same sweep, transits and mission building as ``plan``).

    ``horizon``: plan only that many planner moves (module doc; ``Replan.complete`` says whether
    they reached the end); None plans the whole remainder.

    ``hazards_m``: every grown obstacle in projected metres, or a function returning them (called
    only when needed); when the vehicle is not in a free cell, its first leg goes to the nearest
    free cell it reaches without crossing one of them.
    A vehicle outside the survey (at its dock) is treated as ``plan`` treats a launch point there
    (geo/launch.py): a clear straight transit in, refused (:class:`GeometryError`) farther than
    ``max_transit_m`` from the survey or inside an obstacle's clearance.

    ``swept_m``: the water the vehicle's own track has swept so far (projected metres:
    :class:`gbnn_mission.path.swath.SweptWater`); the remainder is judged by the water not yet
    swept (path/swath.py); without it, the covered cells' water counts as swept (only the edges of
    the cells not yet covered are finished). ``edge_water`` ([y, x] bool): the cells whose water
    the edge stage may sail (default: every free cell with ``swept_m``, else those not covered);
    a fleet's vehicle leaves out the others' shares, kept a cell away as obstacles are. Cells a
    new obstacle blocks may be in it: ``hazards_m`` keeps the stage off the obstacles exactly.
    Every replan's track ends at its route's last cell, not at an edge pass after it: the vehicle
    holds in a cell the planner reached, where the next replan starts and which the service's
    coverage rate counts from (one held in a partly-water cell counted every navigable cell).
    """
    e, n = survey_grid.lonlat_to_metres(lon, lat)
    gu, gv = survey_grid.frame.to_grid(e, n)
    s = survey_grid.cell_size
    u, v = float(gu) / s, float(gv) / s
    grid_heading = None
    if heading_deg is not None:
        # compass bearing -> a unit step in E/N -> the same step in the grid frame
        b = math.radians(heading_deg)
        e2, n2 = survey_grid.frame.to_grid(e + math.sin(b), n + math.cos(b))
        grid_heading = math.atan2(float(n2) - float(gv), float(e2) - float(gu))
    entry = None

    def hazards():
        return hazards_m() if callable(hazards_m) else hazards_m

    def kept_off():
        h = hazards()
        return h if h is None or h.is_empty or keep_off_m <= 0 else h.buffer(keep_off_m, quad_segs=8)
    if not survey_grid.area_m.covers(Point(float(e), float(n))):
        def entry(f):
            return launch_entry(survey_grid, lat, lon, free=f, keepout_m=hazards(),
                                max_transit_m=max_transit_m, what="the vehicle at",
                                limit="survey.max_transit_m").cell
    elif hazards_m is not None:
        def entry(f):
            return clear_entry(survey_grid, f, float(e), float(n), hazards())
    heading = snap_heading(grid_heading)
    if horizon is not None:
        cell, blocked = _start(free, u, v, entry)
        if cell is None:
            todo = int(np.count_nonzero(free & ~covered))
            return Replan(np.zeros((0, 2), np.int64), [], None, True, 0, todo, 0.0)
        return plan_ahead(survey_grid, free, covered, cell, blocked, heading=heading, moves=horizon,
                          options=options, home_latlon=home_latlon, sweep=sweep,
                          hazards_m=kept_off() if hazards_m is not None else None, swept_m=swept_m,
                          edge_water=_within_reach(edge_water, free, cell))
    cell, blocked, remaining, unreachable = start_cell(free, covered, u, v, entry=entry)
    if cell is None or remaining == 0:
        return Replan(np.zeros((0, 2), np.int64), [], cell, blocked, remaining, unreachable, 0.0)
    t0 = time.perf_counter()
    gp = plan_on_grid(survey_grid, cell, launch_latlon=home_latlon, options=options, free=free,
                      covered=covered & free, heading=heading, sweep=sweep,
                      hazards_m=kept_off() if hazards_m is not None else None, swept_m=swept_m,
                      edge_water=_within_reach(edge_water, free, cell), end_at_route=True)
    secs = time.perf_counter() - t0
    path = gp.result.path
    missions = list(gp.missions) if len(path) > 1 else []
    return Replan(path, missions, cell, blocked, remaining, unreachable, secs, gp.route, track=gp.track)


def plan_ahead(survey_grid, free: np.ndarray, covered: np.ndarray, cell: tuple[int, int],
               blocked: bool = False, *, heading, moves: int, options: MissionOptions,
               home_latlon: tuple[float, float], sweep: str = DEFAULT_SWEEP, hazards_m=None,
               swept_m=None, edge_water: np.ndarray | None = None) -> Replan:
    """The next ``moves`` planner moves from ``cell`` (module doc), as a :class:`Replan`.

    The planner is :func:`~gbnn_mission.pipeline.run_planner`'s (GBNN, fast mode, ``sweep``),
    stepped ``moves`` moves instead of to the end; the route and the missions are built as
    :func:`~gbnn_mission.pipeline.plan_on_grid` builds them. When the moves reach the end of the
    coverage the result is what ``plan_on_grid`` gives (the end item and, for ``rtl``, the way
    home included); otherwise the last part ends at its last waypoint with no end item.
    The counts of remaining and unreachable cells come from the planner's own reachability (one
    labelling of the map, not two).
    """
    t0 = time.perf_counter()
    sweep_moves(sweep)  # an unknown sweep is refused before any work
    cov = covered & free
    planner = make_planner(GridMap(free, name=survey_grid.survey.name), start=cell, mode="fast",
                           covered=cov, heading=heading, sweep=sweep)
    remaining = planner.remaining()  # reachable, uncovered, the start cell excepted
    todo = int(np.count_nonzero(free)) - int(np.count_nonzero(cov))
    unreachable = todo - remaining - int(not cov[cell[1], cell[0]])
    if remaining == 0:
        return Replan(np.zeros((0, 2), np.int64), [], cell, blocked, 0, unreachable, 0.0)
    result = _moves(planner, max(int(moves), 1))
    complete = bool(planner.done)
    route = make_route(survey_grid, result, sweep)
    # finished to the water's edges as plan_on_grid finishes a plan; a horizon short of the end
    # only within the water of the cells it newly covers (what the track left in the cells
    # covered before is the last part's: an obstacle's replan must be quick) and ending at its
    # last cell, where the next horizon starts
    # (without swept_m, the covered cells' water counts as swept when they were sailed: only the
    # water of the cells this plan covers is finished, as plan_on_grid does)
    mine = edge_water if edge_water is not None else free if swept_m is not None else free & ~cov
    track, _ = finished_track(survey_grid, route, sweep=sweep, free=free, covered=cov, hazards_m=hazards_m,
                              swept_m=swept_m, edge_water=mine if complete else result.covered & ~cov & mine,
                              at_end=False, end_at_route=True)
    if complete:
        back = None
        if options.end == "rtl":
            back = return_route(survey_grid, result.free, tuple(route.cells[-1]), home_latlon)
        missions = build_mission(track, survey_grid, options, launch_latlon=home_latlon,
                                 return_cells=back)
    else:
        missions = _open_ended(build_mission(track, survey_grid, replace(options, end="loiter"),
                                             launch_latlon=home_latlon))
    missions = missions if len(result.path) > 1 else []
    return Replan(result.path, missions, cell, blocked, remaining, unreachable,
                  time.perf_counter() - t0, route, complete, np.asarray(track, float))


def _moves(planner, moves: int):
    """The result after ``moves`` more moves of ``planner`` (fewer if the coverage ends first)."""
    if type(planner).run is CoveragePlanner.run:
        # the base planners' run() raises when it stops at max_steps short of the end (it is
        # meant as a bound there): step them (the numpy engine, on small maps only)
        for _ in range(moves):
            if planner.step() is None:
                break
        return planner.result()
    return planner.run(max_steps=moves)


def _open_ended(parts: list[Mission]) -> list[Mission]:
    """``parts`` built with ``end="loiter"``, the last part's NAV_LOITER_UNLIM end item dropped: a
    horizon's last part holds at its last waypoint, as every part of a split mission but the
    last does (mission/build.py), until the next part is handed over."""
    last = parts[-1]
    return [*parts[:-1], Mission(last.items[:-1], name=last.name, meta={**last.meta, "continues": True})]


def warm_up(shape: tuple[int, int], *, sweep: str = DEFAULT_SWEEP) -> None:
    """Load every compiled kernel a replan uses (the planner's deadlock escape, the landscape
    replay, string pulling, line of sight) with a tiny horizon plan on a map of ``shape``.

    A first plan without a deadlock (an open survey) loads only the sweep; the rest would load
    at the first obstacle, a fifth of a second on a busy machine. The map has the survey's shape
    so that the planner picks the same engine for it as for the survey's replans.
    """
    h, w = shape
    free = np.ones((h, w), dtype=bool)
    covered = free.copy()
    covered[:, min(6, w - 1)] = False  # uncovered cells a few cells away: the start deadlocks
    planner = make_planner(GridMap(free, name="warm-up"), start=(0, 0), mode="fast", covered=covered,
                           heading=(0, 1), sweep=sweep)
    result = _moves(planner, 12)
    build_route(result.path, result.move_kind_codes, result.free, overlaps=result.move_overlaps)
