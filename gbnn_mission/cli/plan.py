"""``gbnn-mission plan SURVEY``: a geo-referenced survey to ArduSub mission files."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

from gbnn_mission.cli.progress import plan_progress
from gbnn_mission.errors import ExportError, ParameterError
from gbnn_mission.export import check_extensions, render_outputs
from gbnn_mission.export.files import write_all
from gbnn_mission.fleet import command as fleet
from gbnn_mission.geo.gridding import MAX_CELLS
from gbnn_mission.geo.launch import parse_latlon
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import ARDUSUB_MAX_ITEMS, ENDS, MissionOptions
from gbnn_mission.pipeline import DEFAULT_SWEEP, plan_survey
from gbnn_mission.planner.base import SWEEPS


def register(sub) -> None:
    p = sub.add_parser(
        "plan", help="plan a survey (GeoJSON/KML/.plan) into ArduSub mission files",
        description="Grid a lon/lat survey in UTM, plan GBNN coverage and write mission files "
                    "(format by extension: .waypoints, .plan, .geojson, .kml).")
    p.add_argument("survey", help="survey area: .geojson/.json, .kml, or a QGC .plan geoFence")
    p.add_argument("--obstacles", nargs="+", action="extend", default=[], metavar="FILE",
                   help="obstacle layers: GeoJSON, KML, or any vector file GDAL reads (Shapefile, GeoPackage, "
                        "an S-57 chart .000: its land, rocks, wrecks, obstructions and shallow depth areas; "
                        "docs/charts.md); a feature's buffer_m is its clearance")
    p.add_argument("--clearance", type=float, default=0.0, metavar="M",
                   help="clearance for obstacles without buffer_m, and around islands (default 0)")
    p.add_argument("--cell-size", type=float, required=True, metavar="M",
                   help="cell size = lane spacing (the sensor swath), metres")
    p.add_argument("--lane-angle", default="auto", metavar="DEG|auto",
                   help="lane bearing, degrees clockwise from grid north; auto = fewest turns")
    p.add_argument("--crs", metavar="EPSG:NNNN", help="metric CRS to grid in (default: UTM zone)")
    p.add_argument("--start", metavar="LAT,LON", action="append",
                   help="launch point, inside the survey or outside it (a dock, a pier, a boat; "
                        "one per vehicle, or one for all, with --vehicles); "
                        "negative values as they are: --start -33.8497,151.2503 (default: a survey corner)")
    p.add_argument("--max-transit", type=float, default=1000.0, metavar="M",
                   help="refuse a launch point farther than this from the survey (default 1000 m)")
    p.add_argument("--edge-margin", type=float, default=0.0, metavar="M",
                   help="keep the track this far inside the survey's edge (default 0); the report's "
                        "swept_share says what it costs in swept water (docs/swath.md)")
    z = p.add_mutually_exclusive_group()
    z.add_argument("--depth", type=float, metavar="M", help="depth below the surface (default 2)")
    z.add_argument("--altitude", type=float, metavar="M",
                   help="altitude above the seabed (terrain frame; needs a downward rangefinder "
                        "and --descent-depth: docs/seabed.md)")
    p.add_argument("--descent-depth", type=float, metavar="M",
                   help="with --altitude: first descend to this depth (depth frame, over the first "
                        "waypoint), where the rangefinder reads the seabed; then the survey in the terrain frame")
    p.add_argument("--bathymetry", metavar="FILE",
                   help="a depth raster (GeoTIFF, BAG...): water too shallow for --depth/--altitude plus "
                        "--under-keel, or too deep for --max-depth, becomes no-go; an altitude mission's "
                        "descent depth comes from it (docs/charts.md)")
    p.add_argument("--bathymetry-positive-down", action=argparse.BooleanOptionalAction, default=None,
                   help="the raster's values are depths, positive down (--no-...: elevations, negative up); "
                        "default: told from the values under the survey")
    p.add_argument("--under-keel", type=float, default=1.0, metavar="M",
                   help="water kept under the vehicle: below its depth, or below its altitude above the seabed "
                        "(default 1); with --bathymetry, and for a chart's depth areas")
    p.add_argument("--max-depth", type=float, metavar="M",
                   help="the vehicle's depth rating: with --bathymetry and --altitude, water where the expected "
                        "depth (seabed - altitude) would pass it is no-go")
    p.add_argument("--speed", type=float, metavar="M/S", help="add a DO_CHANGE_SPEED item")
    # not a plan option: ArduSub does not store a waypoint's acceptance radius (param2 reads back
    # 0), so it is set on the vehicle at upload (WPNAV_RADIUS); kept hidden only to say so
    p.add_argument("--acceptance-radius", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--end", choices=ENDS, default="surface", help="what to do at the end")
    p.add_argument("--max-items", type=int, default=ARDUSUB_MAX_ITEMS, metavar="N",
                   help=f"items per mission part, home included (default {ARDUSUB_MAX_ITEMS})")
    p.add_argument("--no-split", action="store_true", help="refuse a mission longer than --max-items")
    p.add_argument("--max-cells", type=int, default=MAX_CELLS, metavar="N",
                   help=f"refuse grids with more cells (default {MAX_CELLS:,})")
    p.add_argument("--out", nargs="+", action="extend", required=True, metavar="FILE",
                   help="outputs; parts of a split mission get .partK before the extension")
    p.add_argument("--report", metavar="FILE.json", help="write the JSON report")
    p.add_argument("--algorithm", choices=("gbnn", "bnn"), default="gbnn",
                   help="planner: gbnn (default) or bnn, the paper's Sec. 3.3 baseline (docs/bnn.md)")
    p.add_argument("--sweep", choices=SWEEPS, default=DEFAULT_SWEEP,
                   help="lanes (default): survey-grade lanes with straight transits; paper: the "
                        "paper's 8-neighbour rule (docs/planner.md, Survey-grade paths)")
    p.add_argument("--png", metavar="FILE.png", help="draw the plan in metres")
    p.add_argument("--html", metavar="FILE.html", help="interactive map, works offline")
    p.add_argument("--html-tiles", metavar="URL_TEMPLATE", default=None,
                   help="the --html basemap's tile URL, http(s) with {z}, {x}, {y} (default "
                        "OpenStreetMap's https://tile.openstreetmap.org/{z}/{x}/{y}.png; e.g. your own tile server)")
    p.add_argument("--html-attribution", metavar="TEXT", default=None,
                   help="the attribution shown with --html-tiles, as text (default: 'Tiles: HOST')")
    p.add_argument("--json", action="store_true", help="print the report (without lists) as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    fleet.add_arguments(p)  # --vehicles, --separation, --fleet-method (gbnn_mission/fleet)
    p.set_defaults(func=run)


def _check_side_outputs(args) -> None:
    for opt, path, ext in (("--report", args.report, ".json"), ("--png", args.png, ".png"),
                           ("--html", args.html, ".html")):
        if path is not None and Path(path).suffix.lower() != ext:
            raise ExportError(f"{opt} {path}: expected a {ext} file name")


def _cells_estimate(survey: Survey, cell_size: float) -> int:
    """Roughly how many cells the survey grids into (for the progress bar's threshold)."""
    minx, miny, maxx, maxy = survey.area.bounds
    lat = math.radians((miny + maxy) / 2)
    w = (maxx - minx) * 111_320.0 * math.cos(lat) / cell_size
    h = (maxy - miny) * 111_320.0 / cell_size
    return int(w * h) if math.isfinite(w * h) else 0


def run(args: argparse.Namespace) -> int:
    if args.acceptance_radius is not None:
        raise ParameterError(
            f"--acceptance-radius {args.acceptance_radius:g} is not a plan option: ArduSub ignores a waypoint's "
            f"own acceptance radius (param2 is not stored) and uses its WPNAV_RADIUS parameter for every "
            f"waypoint; set that when uploading: gbnn-mission upload FILE --connect URL --acceptance-radius "
            f"{args.acceptance_radius:g}")
    check_extensions(args.out)   # before any work: a typo must not cost a planning run
    if args.edge_margin != 0.0 and fleet.is_fleet(args):
        raise ParameterError("--edge-margin plans one vehicle for now; drop --vehicles or the margin")
    _check_side_outputs(args)
    args.html_basemap = None
    if args.html or args.html_tiles is not None or args.html_attribution is not None:
        from gbnn_mission.report.tiles import Basemap  # standard library only
        args.html_basemap = Basemap.from_options(args.html_tiles, args.html_attribution)  # refused before work
    if args.altitude is not None and args.descent_depth is None and args.bathymetry is None:
        raise ParameterError(
            f"--altitude {args.altitude:g} needs the depth to descend to first: ArduSub trips its terrain "
            f"failsafe and disarms when a terrain-frame waypoint starts with the seabed beyond its "
            f"rangefinder (from the surface, in over 30 m of water); give --descent-depth M, a depth where "
            f"the seabed is within the rangefinder's range (e.g. --descent-depth 40 over 50 m of water), "
            f"or --bathymetry FILE to take it from the seabed under the first waypoint")
    descent = args.descent_depth
    if args.altitude is not None and descent is None:
        descent = 1.0  # set from the bathymetry once the first waypoint is known (seabed.with_seabed_descent)
    options = MissionOptions(depth=args.depth, altitude=args.altitude, speed=args.speed,
                             end=args.end, descent_depth=descent,
                             max_items=args.max_items, split=not args.no_split,
                             name=Path(args.survey).stem)
    if args.bathymetry is not None and fleet.is_fleet(args) and args.altitude is not None \
            and args.descent_depth is None:
        raise ParameterError(f"--bathymetry with --vehicles and --altitude {args.altitude:g}: give --descent-depth "
                             "M (the descent is taken from the seabed under one vehicle's first waypoint only)")
    if fleet.is_fleet(args):
        return fleet.run_fleet(args, options)
    args.start = args.start[-1] if args.start else None  # one vehicle: the last --start
    start = parse_latlon(args.start) if args.start else None
    from gbnn_mission.geo.bathymetry import keel_safe_depth
    keel = keel_safe_depth(depth=-options.z, altitude=args.altitude, under_keel=args.under_keel)
    survey = Survey.from_file(args.survey, obstacles=args.obstacles, clearance=args.clearance,
                              keel_safe_depth=keel)
    bathy = None
    if args.bathymetry is not None:
        from gbnn_mission import seabed  # rasterio (GDAL): only with a raster
        from gbnn_mission.geo.bathymetry import Bathymetry
        bathy = Bathymetry.from_file(args.bathymetry, area_lonlat=survey.area,
                                     positive_down=args.bathymetry_positive_down)
        survey, no_go = seabed.no_go_obstacles(survey, bathy, options, under_keel=args.under_keel,
                                               max_depth=args.max_depth)
    with plan_progress(0 if args.cell_size <= 0 else _cells_estimate(survey, args.cell_size),
                       quiet=args.quiet or args.json) as progress:
        plan = plan_survey(survey, cell_size=args.cell_size, lane_angle=args.lane_angle, crs=args.crs,
                           start_latlon=start, options=options, max_cells=args.max_cells,
                           algorithm=args.algorithm, sweep=args.sweep, progress=progress,
                           max_transit_m=args.max_transit, edge_margin=args.edge_margin)
    if bathy is not None:
        if args.altitude is not None and args.descent_depth is None:
            plan = seabed.with_seabed_descent(plan, bathy, options)
        plan = replace(plan, report={**plan.report, "seabed": seabed.seabed_report(
            plan, bathy, no_go, options, under_keel=args.under_keel, max_depth=args.max_depth)})
    if survey.inputs:
        plan = replace(plan, report={**plan.report, "inputs": list(survey.inputs)})
    files: dict[Path, str | bytes] = dict(render_outputs(args.out, plan.layers, plan.fence,
                                                         cruise_speed=plan.report["speed_m_s"]))
    if args.report:
        files[Path(args.report)] = json.dumps(plan.report, indent=1, allow_nan=False) + "\n"
    if args.png or args.html:
        from gbnn_mission.report import (
            mapplot,  # matplotlib only when a picture is asked for
        )
        if args.png:
            files[Path(args.png)] = mapplot.render_png(plan.layers)
        if args.html:
            files[Path(args.html)] = mapplot.render_html(plan.layers, basemap=args.html_basemap)
    written = write_all(files)
    r = plan.report
    if args.json:
        print(json.dumps({k: v for k, v in r.items() if k != "unreachable"}, indent=1))
    else:
        print(f"{r['survey']}: {r['crs']}, {r['grid_width']}x{r['grid_height']} cells of "
              f"{r['cell_size_m']:g} m, lanes at {r['lane_angle_deg']:g} deg; covered "
              f"{r['covered_cells']}/{r['navigable_cells']} navigable cells "
              f"({100 * r['navigable_coverage_rate']:.2f}%), {100 * r['coverage_rate']:.1f}% of "
              f"the survey area; {100 * r['swept_share']:.2f}% of the navigable water swept; "
              f"{r['unreachable_cells']} unreachable; {r['waypoint_count']} "
              f"waypoints in {r['mission_parts']} part(s); {r['path_length_m']:.0f} m, about "
              f"{r['estimated_duration_s'] / 60:.0f} min")
        for line in r.get("inputs", []):
            print(f"  {line}")
        if "seabed" in r:
            sb = r["seabed"]
            no_go = ", ".join(f"{c} {a:.0f} m2" for c, a in sb["no_go_m2"].items()) or "none"
            print(f"  bathymetry {sb['bathymetry']}: {sb['sign']}; {sb['depth_range_m'][0]:.1f}-"
                  f"{sb['depth_range_m'][1]:.1f} m under the survey; no-go: {no_go}")
        for part in r["depth_plan"]:
            print(f"  {part['part']}: {part['describe']}")
        if r["launch"]["outside_survey_m"] > 0:
            print(f"  launch point {r['launch']['outside_survey_m']:.0f} m outside the survey: a "
                  f"{r['transit_m']:.0f} m transit to the first lane")
        for p in written:
            print(f"  wrote {p}")
    return 0
