"""``plan SURVEY --vehicles N`` (or one ``--start`` per vehicle): the fleet branch of the ``plan``
command (gbnn_mission/cli/plan.py adds these options and hands a fleet to :func:`run_fleet`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gbnn_mission.errors import ParameterError
from gbnn_mission.export.files import write_all
from gbnn_mission.fleet.assign import DEFAULT_SEPARATION_CELLS, divide
from gbnn_mission.fleet.partition import METHODS
from gbnn_mission.fleet.report import base_layers, fleet_outputs, fleet_report, vehicle_layers, vehicle_path
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.launch import launch_entry, parse_latlon
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The fleet options of ``plan``."""
    p.add_argument("--vehicles", type=int, default=None, metavar="N",
                   help="share the survey among N vehicles: files NAME.v1.EXT ... NAME.vN.EXT "
                        "(default: one per --start, else 1)")
    p.add_argument("--separation", type=float, default=None, metavar="M",
                   help=f"least distance between two vehicles at the same estimated time (default "
                        f"{DEFAULT_SEPARATION_CELLS:g} cell sizes)")
    p.add_argument("--fleet-method", choices=METHODS, default="strips",
                   help="how the survey is divided: strips (default; bands of lanes), tour (one "
                        "vehicle's tour cut in N) or darp (weighted Voronoi); docs/fleet.md "
                        "compares them")


def is_fleet(args: argparse.Namespace) -> bool:
    """True when ``plan`` was asked for more than one vehicle. Raises :class:`ParameterError`
    for fewer than one, or a negative --separation, before any work."""
    if args.vehicles is not None and args.vehicles < 1:
        raise ParameterError(f"--vehicles {args.vehicles} must be at least 1")
    if args.separation is not None and not args.separation >= 0:
        raise ParameterError(f"--separation {args.separation:g} must be a distance >= 0 metres")
    return (args.vehicles or 1) > 1 or len(args.start or []) > 1


def _launches(args, grid) -> list[tuple[float, float]]:
    starts = [parse_latlon(s) for s in (args.start or [])]
    n = args.vehicles or len(starts)
    if len(starts) > 1 and len(starts) != n:
        raise ParameterError(f"--vehicles {n} with {len(starts)} --start points: give one --start for "
                             "every vehicle, or one shared by all")
    if not starts:  # plan_survey's default launch point: the first navigable cell of the first lane
        xs, ys = np.nonzero(grid.navigable.T)
        lon, lat = grid.cell_to_lonlat([(int(xs[0]), int(ys[0]))])[0]
        starts = [(float(lat), float(lon))]
    return starts * n if len(starts) == 1 else starts


def run_fleet(args: argparse.Namespace, options: MissionOptions) -> int:
    """Plan the fleet, write every vehicle's files, the report and the pictures; print a summary."""
    if getattr(args, "algorithm", "gbnn") != "gbnn":
        raise ParameterError(f"--algorithm {args.algorithm} is the one-vehicle baseline; a fleet is "
                             "planned with gbnn: drop --algorithm, or plan one vehicle")
    from gbnn_mission.geo.bathymetry import keel_safe_depth
    keel = keel_safe_depth(depth=-options.z, altitude=options.altitude, under_keel=getattr(args, "under_keel", 0.0))
    survey = Survey.from_file(args.survey, obstacles=args.obstacles, clearance=args.clearance,
                              keel_safe_depth=keel)  # a chart's depth areas shallower than this are obstacles
    bathy, no_go = None, []
    if getattr(args, "bathymetry", None) is not None:  # its no-go water is every vehicle's obstacle
        from gbnn_mission import seabed  # rasterio (GDAL): only with a raster
        from gbnn_mission.geo.bathymetry import Bathymetry
        bathy = Bathymetry.from_file(args.bathymetry, area_lonlat=survey.area,
                                     positive_down=args.bathymetry_positive_down)
        survey, no_go = seabed.no_go_obstacles(survey, bathy, options, under_keel=args.under_keel,
                                               max_depth=args.max_depth)
    grid = grid_survey(survey, cell_size=args.cell_size, lane_angle=args.lane_angle, crs=args.crs,
                       max_cells=args.max_cells)
    launches = _launches(args, grid)
    starts = [launch_entry(grid, lat, lon, max_transit_m=args.max_transit,
                           what=f"--start (vehicle {k + 1})").cell
              for k, (lat, lon) in enumerate(launches)]
    fp = divide(grid, starts, launch_latlons=launches, options=options, method=args.fleet_method,
                separation_m=args.separation, sweep=args.sweep)
    report = fleet_report(fp, options)
    if bathy is not None:
        from types import SimpleNamespace

        from gbnn_mission import seabed
        every = SimpleNamespace(grid=grid, missions=[m for vp in fp.vehicles for m in vp.plan.missions])
        report["seabed"] = seabed.seabed_report(every, bathy, no_go, options, under_keel=args.under_keel,
                                                max_depth=args.max_depth)
    files: dict[Path, str | bytes] = dict(fleet_outputs(fp, args.out, cruise_speed=report["speed_m_s"]))
    if args.report:
        files[Path(args.report)] = json.dumps(report, indent=1, allow_nan=False) + "\n"
    if args.png or args.html:
        from gbnn_mission.report import mapplot  # matplotlib only when a picture is asked for
        layers, vehicles = base_layers(fp), vehicle_layers(fp)
        if args.png:
            files[Path(args.png)] = mapplot.render_png(layers, vehicles=vehicles)
        if args.html:
            files[Path(args.html)] = mapplot.render_html(layers, vehicles=vehicles,
                                                         basemap=getattr(args, "html_basemap", None))
    written = write_all(files)
    f = report["fleet"]
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    sep = "no two vehicles in the water at once" if f["min_separation_m"] is None else \
        f"closest {f['min_separation_m']:.1f} m (at least {f['separation_m']:g} m)"
    print(f"{report['survey']}: {report['crs']}, {f['vehicles']} vehicles ({f['method']}), "
          f"{f['cells_to_sweep']} cells, makespan about {f['makespan_s'] / 60:.0f} min, "
          f"{f['cells_swept_twice']} cells swept twice, {f['unswept_cells']} unswept; {sep}")
    for v in report["vehicles"]:
        print(f"  vehicle {v['vehicle']}: {v['swept_cells']} cells ({100 * v['share_of_cells']:.1f}%), "
              f"launch +{v['launch_delay_s']:.0f} s, {v['waypoint_count']} waypoints in "
              f"{v['mission_parts']} part(s), about {v['estimated_duration_s'] / 60:.0f} min")
    if "seabed" in report:
        sb = report["seabed"]
        gone = ", ".join(f"{c} {a:.0f} m2" for c, a in sb["no_go_m2"].items()) or "none"
        print(f"  bathymetry {sb['bathymetry']}: {sb['sign']}; {sb['depth_range_m'][0]:.1f}-"
              f"{sb['depth_range_m'][1]:.1f} m under the survey; no-go for every vehicle: {gone}")
    for p in written:
        print(f"  wrote {p}")
    return 0


__all__ = ["add_arguments", "is_fleet", "run_fleet", "vehicle_path"]
