"""N vehicles, one survey: divide the cells left to sweep, plan each vehicle's part with the
pipeline's GBNN planning path, balance the parts by estimated duration, separate the tracks.

:func:`divide` is the one entry point, for a new survey (``plan --vehicles N``) and for the rest
of one (a fleet service re-dividing a dropped vehicle's cells): it takes the grid, the covered
mask and where the vehicles are, and returns one plan per vehicle. Each vehicle's part is
planned by :func:`~gbnn_mission.pipeline.plan_on_grid` with every cell outside its part passed
as covered: GBNN then sweeps its part only and transits over the others' water as over water it
has swept itself (transits are allowed over another's cells, and counted). So no cell is swept
by two vehicles, by construction, and the union of the parts is every reachable cell left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gbnn_mission.errors import ParameterError
from gbnn_mission.fleet import partition
from gbnn_mission.fleet.separation import Closest, TimedTrack, separate
from gbnn_mission.geo.gridding import SurveyGrid
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.mission.build import MissionOptions, build_mission
from gbnn_mission.path.swath import EdgeOptions
from gbnn_mission.pipeline import (
    DEFAULT_SPEED_M_S,
    DEFAULT_SWEEP,
    GridPlan,
    plan_on_grid,
    return_route,
    run_planner,
    track_metres,
)

Cell = tuple[int, int]

#: The separation between vehicles when none is given, in cell sizes (issue 14).
DEFAULT_SEPARATION_CELLS = 2.0
#: Balancing rounds at most (each plans every vehicle's part once).
BALANCE_ROUNDS = 8
#: Balancing stops when the longest part is within this factor of the shortest.
BALANCE_TOLERANCE = 1.02
#: With the edges finished, a division whose longest part is within this factor of the shortest
#: (issue 14's balance) is preferred to a quicker one that is not.
BALANCED = 1.15


@dataclass(frozen=True)
class VehiclePlan:
    """One vehicle's share: its part (cells it alone sweeps), its plan, its timed track and its
    launch delay (s after the first launch)."""

    index: int                       # from 0; files and reports number vehicles from 1
    start: Cell
    launch_latlon: tuple[float, float]
    part: np.ndarray                 # [y, x] cells assigned
    plan: GridPlan
    swept: np.ndarray                # [y, x] cells its plan sweeps (newly covered)
    track: TimedTrack
    delay_s: float = 0.0

    @property
    def duration_s(self) -> float:
        return self.track.duration_s

    @property
    def finish_s(self) -> float:
        return self.delay_s + self.track.duration_s


@dataclass(frozen=True)
class FleetPlan:
    """The fleet's plan: one :class:`VehiclePlan` per vehicle, and what holds across them."""

    grid: SurveyGrid
    vehicles: tuple[VehiclePlan, ...]
    method: str
    separation_m: float
    closest: Closest | None          # the closest approach with the chosen launch delays
    todo: np.ndarray                 # [y, x] the cells there were to sweep
    rounds: int                      # balancing rounds run

    @property
    def makespan_s(self) -> float:
        return max((v.finish_s for v in self.vehicles), default=0.0)

    @property
    def swept_twice(self) -> int:
        """Cells swept by more than one vehicle."""
        count = np.sum([v.swept for v in self.vehicles], axis=0)
        return int(np.count_nonzero(count > 1))

    @property
    def unswept(self) -> int:
        """Cells there were to sweep that no vehicle sweeps."""
        any_swept = np.any([v.swept for v in self.vehicles], axis=0)
        return int(np.count_nonzero(self.todo & ~any_swept))


def _assign_runs(parts, starts) -> list[int]:
    """Which run each vehicle takes: the assignment with the least total distance from each
    vehicle's start cell to the nearest cell of its run (Hungarian method)."""
    # only here: plan's start-up stays light
    from scipy.optimize import linear_sum_assignment
    cost = np.zeros((len(starts), len(parts)))
    for r, m in enumerate(parts):
        ys, xs = np.nonzero(m)
        for k, (sx, sy) in enumerate(starts):
            cost[k, r] = np.min(np.hypot(xs - sx, ys - sy)) if len(xs) else 0.0
    rows, cols = linear_sum_assignment(cost)
    out = [0] * len(starts)
    for k, r in zip(rows, cols):
        out[k] = int(r)
    return out


def divide(grid: SurveyGrid, starts, *, launch_latlons, options: MissionOptions = MissionOptions(),
           free: np.ndarray | None = None, covered: np.ndarray | None = None, headings=None,
           method: str = "strips", separation_m: float | None = None, at_surface: bool = True,
           sweep: str = DEFAULT_SWEEP, rounds: int = BALANCE_ROUNDS,
           edges: EdgeOptions | None = EdgeOptions()) -> FleetPlan:
    """Divide the reachable cells not yet ``covered`` among ``len(starts)`` vehicles and plan each.

    Args:
        grid: the survey grid.
        starts: one start cell (x, y) per vehicle (where each vehicle enters the grid or is now).
        launch_latlons: one (lat, lon) per vehicle: its launch point (a new survey) or its
            position (a re-division); the first leg of its mission goes from there.
        options: the mission options, shared by every vehicle.
        free, covered: [y, x] masks: the map now (default the navigable cells) and the cells
            swept already (default none).
        headings: one heading (dx, dy) per vehicle, or None.
        method: "strips" (default), "tour" or "darp" (:mod:`gbnn_mission.fleet.partition`).
        separation_m: the least distance between two vehicles at the same estimated time
            (default 2 cell sizes).
        at_surface: the vehicles start at the surface, from a dock (their first leg includes the
            descent, and a vehicle waiting for its launch is out of the water); False: they are
            in the water at depth and one given a launch delay holds where it is until then.
        rounds: balancing rounds at most.
        edges: how each part is finished to the water's edges (path/swath.py); None: the parts'
            routes through the cell centres (what the live fleet service sails: its separation
            checks were made for those routes; with the edges a launch was held for ever).

    Returns:
        A :class:`FleetPlan`; its vehicles are in the order of ``starts``.

    Raises:
        ParameterError: no vehicles, an unknown method, a bad separation, or more vehicles
            than cells to sweep. :class:`PlanningError` (from
            :func:`~gbnn_mission.fleet.separation.separate`) when the tracks cannot be kept
            apart.
    """
    starts = [tuple(int(v) for v in s) for s in starts]
    n = len(starts)
    if n < 1:
        raise ParameterError("--vehicles must be at least 1")
    if len(launch_latlons) != n:
        raise ParameterError(f"{len(launch_latlons)} launch points for {n} vehicles: give one per vehicle")
    if method not in partition.METHODS:
        raise ParameterError(f"fleet method {method!r} is not one of {', '.join(partition.METHODS)}")
    if separation_m is None:
        separation_m = DEFAULT_SEPARATION_CELLS * grid.cell_size
    if not np.isfinite(separation_m) or separation_m < 0:
        raise ParameterError(f"--separation {separation_m!r} must be a distance >= 0 metres")
    free = grid.navigable if free is None else free
    covered = np.zeros_like(free) if covered is None else covered.astype(bool)
    reach = np.zeros_like(free)
    for s in starts:
        reach |= reachable_mask(free, s)
    todo = reach & free & ~covered
    total = int(np.count_nonzero(todo))
    if total < n:
        raise ParameterError(f"{n} vehicles for {total} cells left to sweep: use at most {max(total, 1)} "
                             "--vehicles")
    headings = list(headings) if headings is not None else [None] * n

    if method == "darp":
        seeds = partition.spread_seeds(free, todo, n, starts[0])
        dists = [partition.geodesic_distance(free, c) for c in seeds]
        state = [1.0] * n

        def make(weights):
            return partition.weighted_voronoi(dists, weights, todo)
        update = partition.reweight
    else:
        if method == "tour":
            first = run_planner(GridMap(free, name=grid.survey.name), starts[0], sweep=sweep,
                                covered=covered, heading=headings[0])
            order = partition.tour_order(first.path, todo)
        else:
            order = partition.lane_order(todo)
        state = partition.even_counts(total, n)

        def make(counts):
            return partition.split_order(order, counts, todo.shape)
        update = partition.rebalance
    runs = _assign_runs(make(state), starts)
    depth = -options.z if (at_surface and options.altitude is None) else None
    speed = options.speed or DEFAULT_SPEED_M_S
    stays = options.end == "loiter"  # surfaced (surface) or recovered (rtl): out of the way

    def plan_all(state, edges=None):
        parts = make(state)
        out = []
        for k in range(n):
            part = parts[runs[k]]
            given = covered | (todo & ~part)
            # the edge stage (path/swath.py) sails and sweeps only this vehicle's own water: the
            # other parts are kept out of it by a cell, as obstacles are
            gp = plan_on_grid(grid, starts[k], launch_latlon=launch_latlons[k], options=options,
                              free=free, covered=given, heading=headings[k], sweep=sweep,
                              edges=edges, edge_water=free & ~(todo & ~part))
            pts = track_metres(grid, gp.missions, launch_latlons[k])
            track = TimedTrack.from_points(pts, speed_m_s=options.speed, depth_m=depth, stays=stays,
                                           waits=not at_surface)
            out.append(VehiclePlan(k, starts[k], tuple(launch_latlons[k]), part, gp,
                                   gp.result.covered & ~given, track))
        return out

    # the parts are balanced on the routes through the cell centres (the edge stage's passes
    # come and go as a cut moves along an edge, which the balancing does not converge on), then
    # each part is finished to its edges once
    best, done, best_state = None, 0, state
    for done in range(1, max(rounds, 1) + 1):
        vehicles = plan_all(state)
        durations = [v.duration_s for v in vehicles]
        if best is None or max(durations) < max(x.duration_s for x in best):
            best, best_state = vehicles, state
        if n == 1 or max(durations) <= BALANCE_TOLERANCE * min(durations):
            break
        by_run = [0.0] * n
        for k, v in enumerate(vehicles):
            by_run[runs[k]] = v.duration_s
        new = update(state, by_run)
        if new == state:
            break
        state = new
    # then balanced again with the edges finished, from there, in smaller steps (a part's passes
    # make its duration jump as a cut moves; the best of those rounds is kept)
    if edges is not None:  # None: the parts as balanced on the centres' routes
        gentle = {partition.rebalance: dict(damping=0.3), partition.reweight: dict(power=0.25)}.get(update, {})
        state, best = best_state, None

        def rank(vs):   # balanced within BALANCED first (issue 14), then the earliest finish
            d = [v.duration_s for v in vs]
            return (max(d) > BALANCED * min(d), max(d))
        for more in range(max(rounds, 1)):
            vehicles = plan_all(state, edges)
            durations = [v.duration_s for v in vehicles]
            if best is None or rank(vehicles) < rank(best):
                best = vehicles
            if n == 1 or max(durations) <= BALANCE_TOLERANCE * min(durations):
                break
            by_run = [0.0] * n
            for k, v in enumerate(vehicles):
                by_run[runs[k]] = v.duration_s
            new = update(state, by_run, **gentle)
            if new == state:
                break
            state = new
        done += more + 1
    delays, closest = separate([v.track for v in best], separation_m, speed_m_s=speed)
    vehicles = tuple(VehiclePlan(v.index, v.start, v.launch_latlon, v.part, v.plan, v.swept, v.track, d)
                     for v, d in zip(best, delays))
    return FleetPlan(grid, vehicles, method, float(separation_m), closest, todo, done)


def missions_home(grid: SurveyGrid, vp: VehiclePlan, options: MissionOptions, home) -> tuple:
    """``vp``'s missions, with ``end = "rtl"`` rebuilt to return to (lat, lon) ``home``, its dock
    (:func:`divide` plans from each vehicle's position and takes that as its launch point)."""
    missions = vp.plan.missions
    if options.end != "rtl" or home is None or tuple(home) == tuple(vp.launch_latlon):
        return missions
    cells = vp.plan.route.cells
    back = return_route(grid, vp.plan.result.free, tuple(int(c) for c in cells[-1]), home)
    # the track the plan sails (its route finished to the water's edges, ending at the route's
    # last cell with an rtl end), not the route's cells alone
    track = vp.plan.track if vp.plan.track is not None else cells
    return tuple(build_mission(track, grid, options, launch_latlon=home, return_cells=back))


def nearest_free_cell(grid: SurveyGrid, free: np.ndarray, lat: float, lon: float) -> Cell:
    """The free cell whose centre is nearest (lat, lon)."""
    e, n = (float(v) for v in grid.lonlat_to_metres(lon, lat))
    ys, xs = np.nonzero(free)
    if not len(xs):
        raise ParameterError(f"no free cell left near {lat:.7f},{lon:.7f}: nothing to re-divide")
    c = grid.cell_to_metres(np.column_stack([xs, ys]))
    i = int(np.argmin(np.hypot(c[:, 0] - e, c[:, 1] - n)))
    return (int(xs[i]), int(ys[i]))


def redivide(grid: SurveyGrid, positions_latlon, *, covered: np.ndarray, free: np.ndarray | None = None,
             options: MissionOptions = MissionOptions(), headings=None, method: str = "strips",
             separation_m: float | None = None, sweep: str = DEFAULT_SWEEP) -> FleetPlan:
    """The rest of a survey for the vehicles still in it (a fleet service after a dropout, or
    when a vehicle comes back): :func:`divide` from each vehicle's position (lat, lon; at depth,
    so no descent), its start the nearest free cell, with the cells ``covered`` so far kept out
    of every part. A service that knows the obstacles in metres can pick the start cells itself
    (replan/remainder.py ``start_cell``) and call :func:`divide` with them."""
    free = grid.navigable if free is None else free
    starts = [nearest_free_cell(grid, free, lat, lon) for lat, lon in positions_latlon]
    return divide(grid, starts, launch_latlons=[tuple(p) for p in positions_latlon], options=options,
                  free=free, covered=covered, headings=headings, method=method,
                  separation_m=separation_m, at_surface=False, sweep=sweep)


__all__ = ["VehiclePlan", "FleetPlan", "divide", "redivide", "nearest_free_cell", "DEFAULT_SEPARATION_CELLS"]
