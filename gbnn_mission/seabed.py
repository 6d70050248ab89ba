"""The seabed in a plan: a bathymetry raster's no-go water and an altitude mission's descent.

Between the geo input and the pipeline (``plan`` calls it around :func:`plan_survey`):

- :func:`no_go_obstacles`: the water the vehicle cannot sail, from the raster (geo/bathymetry.py),
  as obstacles with their cause, grown by the survey's clearance like any other. At a depth D:
  water shallower than D + under-keel. At an altitude A above the seabed (the vehicle's expected
  depth is seabed - A): water shallower than A + under-keel, and water where seabed - A would pass
  the depth rating (``max_depth``).
- :func:`with_seabed_descent`: an altitude mission planned without ``--descent-depth`` descends
  to the expected depth of its first survey waypoint (the seabed there minus A), where the
  rangefinder reads A; the first part's descent item gets that depth (docs/seabed.md).
- :func:`seabed_report`: the report's ``seabed`` entry.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gbnn_mission.errors import ParameterError
from gbnn_mission.geo.bathymetry import Bathymetry, NoGo
from gbnn_mission.geo.survey import Obstacle, Survey
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import SurveyPlan, depth_plan

TERRAIN = (mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


def no_go_limits(options: MissionOptions, *, under_keel: float, max_depth: float | None) -> tuple[float, float | None]:
    """(least, greatest) seabed depth (m) the mission can sail over (None: no greatest).
    Raises :class:`ParameterError` for a depth mission below ``max_depth``."""
    if not math.isfinite(under_keel) or under_keel < 0:
        raise ParameterError(f"--under-keel {under_keel!r} must be >= 0 metres")
    if max_depth is not None and (not math.isfinite(max_depth) or max_depth <= 0):
        raise ParameterError(f"--max-depth {max_depth!r} must be > 0 metres")
    if options.altitude is None:
        depth = -options.z
        if max_depth is not None and depth > max_depth:
            raise ParameterError(f"--depth {depth:g} is below the vehicle's depth rating, --max-depth {max_depth:g}")
        return depth + under_keel, None
    if max_depth is not None and options.descent_depth is not None and options.descent_depth > max_depth:
        raise ParameterError(f"--descent-depth {options.descent_depth:g} is below the vehicle's depth rating, "
                             f"--max-depth {max_depth:g}")
    return options.altitude + under_keel, (None if max_depth is None else max_depth + options.altitude)


def no_go_obstacles(survey: Survey, bathy: Bathymetry, options: MissionOptions, *, under_keel: float,
                    max_depth: float | None) -> tuple[Survey, list[NoGo]]:
    """``survey`` with the raster's no-go water added as obstacles (the survey's clearance), and
    the no-go areas themselves."""
    least, greatest = no_go_limits(options, under_keel=under_keel, max_depth=max_depth)
    areas = bathy.no_go(min_depth=least, max_depth=greatest)
    areas = [replace(a, geometry=a.geometry.intersection(survey.area.buffer(1e-3))) for a in areas]
    areas = [a for a in areas if not a.geometry.is_empty]
    return survey.with_obstacles(Obstacle(a.geometry, survey.clearance_m, a.label, a.cause) for a in areas), areas


def _terrain_waypoints(plan: SurveyPlan):
    return [it for m in plan.missions for it in m.items[1:] if it.has_position and it.frame in TERRAIN]


def with_seabed_descent(plan: SurveyPlan, bathy: Bathymetry, options: MissionOptions) -> SurveyPlan:
    """``plan`` (an altitude mission with a descent) descending to the seabed's depth under its
    first survey waypoint minus the altitude. Raises :class:`ParameterError` when the raster has
    no depth there deeper than the altitude."""
    first = _terrain_waypoints(plan)[0]
    seabed = bathy.depth_at(first.lon, first.lat)
    depth = seabed - options.altitude
    if not math.isfinite(depth) or depth <= 0:
        raise ParameterError(f"the seabed under the first waypoint ({first.lat:.7f}, {first.lon:.7f}) is "
                             f"{seabed:g} m deep in {bathy.name}: no depth to descend to at --altitude "
                             f"{options.altitude:g}; give --descent-depth M")
    depth = math.floor(depth * 100) / 100  # whole centimetres, as ArduSub stores z (truncated)
    m0 = plan.missions[0]
    k = next(i for i, it in enumerate(m0.items) if i and it.has_position)  # the descent item
    items = list(m0.items)
    items[k] = replace(items[k], z=-depth)
    missions = (replace(m0, items=tuple(items)),) + plan.missions[1:]
    report = {**plan.report, "depth_plan": depth_plan(replace(options, descent_depth=depth))}
    return replace(plan, missions=missions, layers=replace(plan.layers, missions=missions), report=report)


def seabed_report(plan: SurveyPlan, bathy: Bathymetry, areas: list[NoGo], options: MissionOptions, *,
                  under_keel: float, max_depth: float | None) -> dict:
    """The report's ``seabed``: the raster, how its sign was read, its depths under the survey,
    the limits, each no-go cause's area (m2, projected), and an altitude mission's expected depths."""
    least, greatest = no_go_limits(options, under_keel=under_keel, max_depth=max_depth)
    lo, hi = bathy.depth_range()
    out = {"bathymetry": bathy.name, "sign": bathy.sign, "depth_range_m": [lo, hi],
           "under_keel_m": under_keel, "max_depth_m": max_depth, "least_depth_m": least,
           "greatest_depth_m": greatest,
           "no_go_m2": {a.cause: float(plan.grid.geometry_to_metres(a.geometry).area) for a in areas}}
    if options.altitude is not None:
        wps = _terrain_waypoints(plan)
        seabed = np.array([bathy.depth_at(it.lon, it.lat) for it in wps], float)
        exp = seabed - options.altitude
        out["expected_depth_m"] = [float(np.nanmin(exp)), float(np.nanmax(exp))] if np.isfinite(exp).any() else None
    return out
