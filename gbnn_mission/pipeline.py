"""Survey -> grid -> plan -> mission parts -> layers and report: the one pipeline the ``plan``
command (and the demo, and the replanning service) call.

The planner is called in one place, :func:`run_planner`, so the planning mode can be switched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.export.layers import MapLayers
from gbnn_mission.export.qgc_plan import PlanFence
from gbnn_mission.geo.gridding import MAX_CELLS, Keepout, SurveyGrid, grid_survey
from gbnn_mission.geo.launch import entry_cell
from gbnn_mission.geo.survey import Survey
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.mission.build import MissionOptions, build_mission, turning_points
from gbnn_mission.mission.items import Mission
from gbnn_mission.planner import bnn, plan
from gbnn_mission.planner.result import PlanResult

#: ArduSub's WPNAV_SPEED default (100 cm/s), for the duration estimate when no --speed is given.
DEFAULT_SPEED_M_S = 1.0


def run_planner(grid_map: GridMap, start: tuple[int, int], *, algorithm: str = "gbnn",
                progress=None) -> PlanResult:
    """The single planner call of the pipeline (GBNN in its fast mode; ``algorithm="bnn"``: the
    BNN baseline, for comparison). ``progress(covered, reachable)`` is called now and then."""
    if algorithm == "bnn":
        return bnn.plan_grid(grid_map, start=start)
    return plan(grid_map, start=start, mode="fast", progress=progress)


def sailed_cells(path: np.ndarray) -> np.ndarray:
    """The path without BNN's stays (a wait in a cell is no waypoint); GBNN paths are unchanged."""
    return path[np.r_[True, np.any(path[1:] != path[:-1], axis=1)]] if len(path) else path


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


def plan_survey(survey: Survey, *, cell_size: float, lane_angle: float | str = "auto",
                crs: str | int | None = None, start_latlon: tuple[float, float] | None = None,
                options: MissionOptions = MissionOptions(), max_cells: int = MAX_CELLS,
                algorithm: str = "gbnn", progress=None) -> SurveyPlan:
    """Grid ``survey``, plan coverage from the launch point, and build the mission parts.

    ``start_latlon`` (lat, lon) is the launch point; by default the centre of the first navigable
    cell in lane order. Raises the package's errors (see :func:`grid_survey`,
    :func:`entry_cell`, :func:`build_mission`).
    """
    grid = grid_survey(survey, cell_size=cell_size, lane_angle=lane_angle, crs=crs, max_cells=max_cells)
    if start_latlon is None:
        xs, ys = np.nonzero(grid.navigable.T)  # x-major: first lane, lowest cell
        start = (int(xs[0]), int(ys[0]))
        lon, lat = grid.cell_to_lonlat([start])[0]
        start_latlon = (float(lat), float(lon))
    else:
        start = entry_cell(grid, *start_latlon)
    result = run_planner(grid.grid_map(), start, algorithm=algorithm, progress=progress)
    missions = tuple(build_mission(sailed_cells(result.path), grid, options, launch_latlon=start_latlon))
    layers = map_layers(grid, missions, start_latlon)
    return SurveyPlan(grid, result, start_latlon, missions, layers, plan_fence(grid, start_latlon),
                      survey_report(grid, result, missions, start_latlon, options))


def map_layers(grid: SurveyGrid, missions, launch_latlon) -> MapLayers:
    track = [(launch_latlon[1], launch_latlon[0])]
    for m in missions:
        for it in m.items[1:]:
            if it.has_position and (it.lon, it.lat) != track[-1]:
                track.append((it.lon, it.lat))
    keep = tuple(Keepout(grid.geometry_to_lonlat(k.geometry), k.label, k.clearance_m)
                 for k in grid.keepouts)
    return MapLayers(grid.survey.name, grid.survey.area, keep, tuple(track), tuple(missions), grid.epsg)


def _ring(ring) -> tuple:
    return tuple((float(lat), float(lon)) for lon, lat in list(ring.coords)[:-1])


def plan_fence(grid: SurveyGrid, launch_latlon) -> PlanFence:
    """Survey as inclusion polygon(s); islands and grown obstacles as exclusions (an obstacle
    given as a point becomes a circle of its clearance); the launch point as rally point."""
    inc = tuple(_ring(p.exterior) for p in shapely.get_parts(grid.survey.area))
    exc, circles = [], []
    for k in grid.keepouts:
        if k.source is not None and k.source.geom_type == "Point" and k.clearance_m > 0:
            circles.append((k.source.y, k.source.x, k.clearance_m))
            continue
        for part in shapely.get_parts(grid.geometry_to_lonlat(k.geometry.buffer(0) if
                                                              k.geometry.area else k.geometry.buffer(0.1))):
            exc.append(_ring(part.exterior))
    return PlanFence(inc, tuple(exc), tuple(circles), ((launch_latlon[0], launch_latlon[1], 0.0),))


def covered_area_m2(grid: SurveyGrid, covered: np.ndarray) -> float:
    """Area of the survey (projected metres) inside the squares of the covered cells."""
    ys, xs = np.nonzero(covered)
    s = grid.cell_size
    area_g = grid.frame.geometry_to_grid(grid.area_m)
    shapely.prepare(area_g)
    boxes = shapely.box(xs * s, ys * s, (xs + 1) * s, (ys + 1) * s)
    inside = shapely.contains_properly(area_g, boxes)
    edge = shapely.area(shapely.intersection(boxes[~inside], area_g)).sum() if (~inside).any() else 0.0
    return float(np.count_nonzero(inside) * s * s + edge)


def survey_report(grid: SurveyGrid, result: PlanResult, missions, launch_latlon, options) -> dict:
    """The JSON report of ``plan`` (see the README, section From a geo-referenced survey for every field)."""
    cells = sailed_cells(result.path)
    pts = grid.cell_to_metres(cells[turning_points(cells)])
    le, ln = grid.lonlat_to_metres(launch_latlon[1], launch_latlon[0])
    pts = np.vstack([[float(le), float(ln)], pts])
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    speed = options.speed or DEFAULT_SPEED_M_S
    m = result.metrics()
    survey_area = float(grid.area_m.area)
    covered = covered_area_m2(grid, result.covered)
    nav = int(np.count_nonzero(grid.navigable))
    return {
        "survey": grid.survey.name, "crs": f"EPSG:{grid.epsg}", "epsg": grid.epsg,
        "cell_size_m": grid.cell_size, "lane_angle_deg": grid.lane_angle_deg,
        "grid_width": grid.width, "grid_height": grid.height,
        "navigable_cells": nav, "unreachable_cells": m["unreachable_cells"],
        "covered_cells": m["covered_cells"],
        "survey_area_m2": survey_area, "covered_area_m2": covered,
        "coverage_rate": covered / survey_area if survey_area else 0.0,
        "navigable_coverage_rate": m["covered_cells"] / nav if nav else 0.0,
        "path_length_m": length, "estimated_duration_s": length / speed,
        "speed_m_s": speed, "launch": {"lat": launch_latlon[0], "lon": launch_latlon[1]},
        "start_cell": [int(cells[0, 0]), int(cells[0, 1])],
        "waypoint_count": int(len(pts) - 1),
        "mission_parts": len(missions), "mission_items": [len(x) for x in missions],
        "frame": mavlink.enums["MAV_FRAME"][options.frame].name, "z_m": options.z,
        "end": options.end,
        "planner": {k: v for k, v in m.items() if k != "unreachable"},
        "unreachable": m["unreachable"],
    }
