"""What a fleet plan gives the operator: the fleet and per-vehicle report, each vehicle's map
layer in its own colour, and the output files, ``NAME.v1.EXT``, ``NAME.v2.EXT``, ...

The picture and page renderers draw :class:`VehicleLayer` values (duck-typed: ``number``,
``colour``, ``area`` in lon/lat, ``layers`` a :class:`MapLayers` of that vehicle's track and
missions); they need not import this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from gbnn_mission.export import render_outputs
from gbnn_mission.export.layers import MapLayers
from gbnn_mission.fleet.assign import FleetPlan, VehiclePlan
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.path.route import turn_angles
from gbnn_mission.pipeline import (
    DEFAULT_SPEED_M_S,
    map_layers,
    plan_fence,
    sailed_cells,
    track_metres,
)

#: One colour per vehicle (matplotlib's tab10 without its grey and the obstacles' red), reused
#: in turn beyond eight vehicles.
VEHICLE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")


def vehicle_colour(index: int) -> str:
    """Vehicle ``index``'s colour (from 0): :data:`VEHICLE_COLOURS` in turn."""
    return VEHICLE_COLOURS[index % len(VEHICLE_COLOURS)]


@dataclass(frozen=True)
class VehicleLayer:
    """One vehicle on the map: its number (from 1), colour, the area it sweeps (lon/lat, the
    union of its cells' squares clipped to the survey), its track and missions, its launch delay
    and its mission's estimated duration (s, launch delay not included; None when not timed)."""

    number: int
    colour: str
    area: BaseGeometry
    layers: MapLayers
    launch_delay_s: float = 0.0
    duration_s: float | None = None


def vehicle_path(path: str | Path, number: int) -> Path:
    """``survey.waypoints`` -> ``survey.v2.waypoints`` for vehicle 2 (a split mission's parts
    then become ``survey.v2.part1.waypoints``, ...)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.v{number}{p.suffix}")


def part_area_lonlat(grid, mask: np.ndarray) -> BaseGeometry:
    """The squares of the cells of ``mask`` [y, x], merged and clipped to the survey, in lon/lat."""
    ys, xs = np.nonzero(mask)
    s = grid.cell_size
    boxes = shapely.box(xs * s, ys * s, (xs + 1) * s, (ys + 1) * s)
    area_g = shapely.union_all(boxes) if len(boxes) else shapely.Polygon()
    area_m = grid.frame.geometry_from_grid(area_g).intersection(grid.area_m)
    return grid.geometry_to_lonlat(area_m)


def vehicle_layers(fp: FleetPlan) -> tuple[VehicleLayer, ...]:
    """Every vehicle's :class:`VehicleLayer`, vehicle 1 first."""
    return tuple(VehicleLayer(v.index + 1, vehicle_colour(v.index),
                              part_area_lonlat(fp.grid, v.swept),
                              map_layers(fp.grid, v.plan.missions, v.launch_latlon), v.delay_s,
                              v.duration_s)
                 for v in fp.vehicles)


def base_layers(fp: FleetPlan) -> MapLayers:
    """The survey and its grown obstacles, with no track: what the vehicles' layers are drawn on."""
    return map_layers(fp.grid, (), fp.vehicles[0].launch_latlon)


def _vehicle_report(fp: FleetPlan, v: VehiclePlan, options: MissionOptions) -> dict:
    grid = fp.grid
    pts = track_metres(grid, v.plan.missions, v.launch_latlon)
    legs = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    cells = sailed_cells(v.plan.result.path)
    others = fp.todo & ~v.part
    on_path = np.zeros_like(others)
    on_path[cells[:, 1], cells[:, 0]] = True
    missions = v.plan.missions
    swept = int(np.count_nonzero(v.swept))
    total = int(np.count_nonzero(fp.todo))
    return {
        "vehicle": v.index + 1,
        "launch": {"lat": v.launch_latlon[0], "lon": v.launch_latlon[1]},
        "launch_delay_s": v.delay_s,
        "start_cell": [int(v.start[0]), int(v.start[1])],
        "swept_cells": swept,
        "share_of_cells": swept / total if total else 0.0,
        # transits over water another vehicle sweeps: allowed, counted
        "transit_cells_over_others": int(np.count_nonzero(on_path & others)),
        "path_length_m": float(legs.sum()),
        "transit_length_m": v.plan.route.transit_length * grid.cell_size,
        "turns": int(np.count_nonzero(turn_angles(pts) > np.radians(1.0))),
        "waypoint_count": int(sum(sum(1 for it in m.items[1:] if it.command == mavcodes.MAV_CMD_NAV_WAYPOINT)
                                  for m in missions) - max(len(missions) - 1, 0)),
        "mission_parts": len(missions), "mission_items": [len(m) for m in missions],
        "estimated_duration_s": v.duration_s,
        "finish_s": v.finish_s,
        "share_of_makespan": v.finish_s / fp.makespan_s if fp.makespan_s else 0.0,
    }


def fleet_report(fp: FleetPlan, options: MissionOptions) -> dict:
    """The JSON report of ``plan --vehicles N``: the grid, ``fleet`` (makespan, balance, cells
    swept twice, separation) and ``vehicles`` (one entry per vehicle; see docs/fleet.md, Planning a
    fleet, for every field)."""
    grid = fp.grid
    durations = [v.duration_s for v in fp.vehicles]
    c = fp.closest
    nav = int(np.count_nonzero(grid.navigable))
    return {
        "survey": grid.survey.name, "crs": f"EPSG:{grid.epsg}", "epsg": grid.epsg,
        "cell_size_m": grid.cell_size, "lane_angle_deg": grid.lane_angle_deg,
        "grid_width": grid.width, "grid_height": grid.height, "navigable_cells": nav,
        "speed_m_s": options.speed or DEFAULT_SPEED_M_S, "end": options.end,
        "fleet": {
            "vehicles": len(fp.vehicles), "method": fp.method,
            "makespan_s": fp.makespan_s,
            "sum_duration_s": float(sum(durations)),
            "balance": max(durations) / (sum(durations) / len(durations)) if sum(durations) else 1.0,
            "cells_to_sweep": int(np.count_nonzero(fp.todo)),
            "unreachable_cells": int(np.count_nonzero(grid.navigable & ~fp.todo)),
            "cells_swept_twice": fp.swept_twice,
            "unswept_cells": fp.unswept,
            "separation_m": fp.separation_m,
            "min_separation_m": None if c is None or not np.isfinite(c.distance_m) else c.distance_m,
            "closest": None if c is None or not np.isfinite(c.distance_m) else
            {"vehicles": [c.pair[0] + 1, c.pair[1] + 1], "time_s": c.time_s},
            "balancing_rounds": fp.rounds,
        },
        "vehicles": [_vehicle_report(fp, v, options) for v in fp.vehicles],
    }


def fleet_outputs(fp: FleetPlan, paths, *, cruise_speed: float = DEFAULT_SPEED_M_S) -> dict[Path, str]:
    """Every vehicle's output files' text by path: each of ``paths`` as ``NAME.vK.EXT`` per
    vehicle K (mission files one per part, as for one vehicle)."""
    out: dict[Path, str] = {}
    for v, layer in zip(fp.vehicles, vehicle_layers(fp)):
        mine = [vehicle_path(p, v.index + 1) for p in paths]
        fence = plan_fence(fp.grid, v.launch_latlon, first_cell=v.start)
        out.update(render_outputs(mine, layer.layers, fence,
                                  cruise_speed=cruise_speed))
    return out


__all__ = ["VehicleLayer", "VEHICLE_COLOURS", "vehicle_path", "vehicle_layers", "base_layers",
           "fleet_report", "fleet_outputs", "part_area_lonlat"]
