"""Benchmark: survey-grade paths (issue 10): every shared and bundled geo survey, our plan beside the
peer's boustrophedon and beside the floor.

    python bench/survey_paths.py [--quick] [--json FILE] [--png DIR]

Surveys: ../shared/scenarios/geo/lake-bay (skipped with a note when ../shared is absent), the
bundled harbour as GeoJSON, as KML and as a QGC geoFence (three different surveys: the KML has
no ship and no cable, the fence no island; a file that grids exactly like an earlier one is
skipped with a note), all at 4 m cells, and a generated 2 km square at 2 m (1M cells, 40
obstacles; ``--quick`` skips it). Each without and with a launch point (``start``).

Ours: ``gbnn_mission.pipeline.plan_survey(..., options=MissionOptions(depth=3), sweep=S)`` for
each sweep S the pipeline offers ("lanes", the survey-grade default, and "paper", the paper's
8-neighbour rule); a pipeline without the ``sweep`` keyword is run once, labelled "current".
Path length, waypoints and turns are computed here from the exported missions (the NAV_WAYPOINT
items, lat/lon to the grid's projected metres, launch point included, parts joined); a turn is a
heading change of more than 1 degree between consecutive legs.

The peer: coverage-path-planner (``pip install .[bench]``), pattern "lines", spacing = the cell
size, lanes half a spacing from every border, no border laps, on the same water (the survey minus
the grid's grown keepouts), from the same launch point; the best of its lane directions (east,
north, along and across our lanes) and of three coordinate units (its result moves by ~1% with
the unit). Its sweep is checked: the fraction of navigable cell centres within half a spacing of
its path ("swept"), and of the cells at least half a spacing inside the water ("inner").

The floor: navigable cells x cell size (one cell size of path per cell, lanes along the grid).
Targets (issue 10, for the survey-grade sweep): length <= 1.05x the peer's, <= 1.08x the floor,
waypoints <= 1.5x the peer's; and coverage unchanged: every cell the planner covered lies within
half a spacing of the exported track, and no exported leg leaves the survey or touches a grown
keepout (checked with shapely, in metres; the peer's path gets the same two checks).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import inspect
import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

TARGETS = {"len_peer": 1.05, "len_floor": 1.08, "wps_peer": 1.5}
#: Keys a report might carry for the seconds a turn costs (the first one present is used).
TURN_COST_KEYS = ("turn_cost_s", "seconds_per_turn", "per_turn_s", "turn_seconds", "turn_penalty_s")


@dataclass
class Case:
    name: str
    survey: Path | None          # None: generated (the 2 km square)
    obstacles: list[Path] = field(default_factory=list)
    clearance: float = 0.0
    cell: float = 4.0
    start: tuple[float, float] | None = None   # (lat, lon); None: picked by auto_start
    note: str = ""


def cases(quick: bool) -> tuple[list[Case], list[str]]:
    out, notes = [], []
    geo = C.SHARED / "geo"
    if (geo / "lake-bay.survey.geojson").exists():
        out.append(Case("lake-bay", geo / "lake-bay.survey.geojson", [geo / "lake-bay.obstacles.geojson"],
                        clearance=2.0, start=(47.3030, 8.5530), note="--clearance 2 (docs/survey.md, Verified)"))
    else:
        notes.append(f"lake-bay skipped: {geo} is absent")
    ex = C.EXAMPLES
    start = (-42.87953, 147.33073)   # docs/survey.md's harbour launch point: lane 41 of 45, far from the first
    out.append(Case("harbour", ex / "harbour.survey.geojson", [ex / "harbour.obstacles.geojson"],
                    clearance=1.0, start=start, note="--clearance 1 (docs/survey.md example)"))
    out.append(Case("harbour.kml", ex / "harbour.kml", [], clearance=1.0, start=start,
                    note="KML: island and buoy only"))
    out.append(Case("harbour-fence.plan", ex / "harbour-fence.plan", [], clearance=1.0, start=start,
                    note="geoFence: ship and buoy, no island"))
    if quick:
        notes.append("2 km square skipped (--quick)")
    else:
        out.append(Case("square-2km", None, cell=2.0, note="generated: 2 km square, 40 obstacles (bench/scale.py's)"))
    return out, notes


def load_survey(case: Case, tmp: Path):
    from gbnn_mission.geo.survey import Survey
    if case.survey is None:
        s, o = C.survey_files(tmp, 2000.0, 40)
        return Survey.from_file(s, obstacles=[o])
    return Survey.from_file(case.survey, obstacles=case.obstacles, clearance=case.clearance)


def grid_key(grid) -> str:
    h = hashlib.sha1(np.ascontiguousarray(grid.navigable).tobytes())
    h.update(repr((grid.width, grid.height, grid.cell_size, grid.lane_angle_deg)).encode())
    return h.hexdigest()


def auto_start(grid) -> tuple[float, float]:
    """A launch point away from the first lane: the centre of the navigable cell nearest to 70%
    across the lanes and half-way along them."""
    ys, xs = np.nonzero(grid.navigable)
    i = int(np.argmin(np.hypot(xs - 0.7 * grid.width, ys - 0.5 * grid.height)))
    lon, lat = grid.cell_to_lonlat([(xs[i], ys[i])])[0]
    return float(lat), float(lon)


def sweeps_available() -> list[str | None]:
    from gbnn_mission.pipeline import plan_survey
    return ["lanes", "paper"] if "sweep" in inspect.signature(plan_survey).parameters else [None]


def turn_cost(report: dict) -> tuple[float, str]:
    """Seconds per turn of the report's duration model, and where it came from: a key of
    TURN_COST_KEYS, else (estimated_duration_s - length / speed) / the report's turns, else 0."""
    for k in TURN_COST_KEYS:
        if isinstance(report.get(k), (int, float)):
            return float(report[k]), f"report[{k!r}]"
    extra = report["estimated_duration_s"] - report["path_length_m"] / report["speed_m_s"]
    turns = report.get("turns")
    if isinstance(turns, (int, float)) and turns > 0 and extra > 1e-6:
        return extra / turns, "derived: (estimated_duration_s - length/speed) / report turns"
    return 0.0, "none: length / speed"


def waypoint_count(plan) -> int:
    """NAV_WAYPOINT items after each part's home, the repeated first waypoint of parts 2.. not counted."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    n = sum(sum(it.command == mavlink.MAV_CMD_NAV_WAYPOINT for it in m.items[1:]) for m in plan.missions)
    return int(n - (len(plan.missions) - 1))


def our_row(survey, case: Case, sweep, start, png_dir: Path | None, tag: str) -> tuple[dict, object]:
    from gbnn_mission.mission.build import MissionOptions
    from gbnn_mission.pipeline import plan_survey
    kw = {} if sweep is None else {"sweep": sweep}
    t0 = time.perf_counter()
    plan = plan_survey(survey, cell_size=case.cell, start_latlon=start, options=MissionOptions(depth=3), **kw)
    wall = time.perf_counter() - t0
    rep = plan.report
    track = C.mission_track_m(plan)
    st = C.polyline_stats(track)
    cost, cost_src = turn_cost(rep)
    row = {
        "length_m": st["length_m"], "report_path_length_m": rep["path_length_m"],
        "waypoints": waypoint_count(plan), "report_waypoint_count": rep["waypoint_count"],
        "parts": rep["mission_parts"], "turns": st["turns"], "turn_sum_deg": st["turn_sum_deg"],
        "estimated_duration_s": rep["estimated_duration_s"], "speed_m_s": rep["speed_m_s"],
        "turn_cost_s": cost, "turn_cost_source": cost_src,
        "plan_survey_s": wall, "planner_s": rep["planner"]["planning_seconds"],
        "navigable_cells": rep["navigable_cells"], "covered_cells": rep["covered_cells"],
        "unreachable_cells": rep["unreachable_cells"], "cell_size_m": rep["cell_size_m"],
        "lane_angle_deg": rep["lane_angle_deg"], "grid": f"{rep['grid_width']}x{rep['grid_height']}",
        "launch": [plan.launch_latlon[0], plan.launch_latlon[1]],
        "report_planner": {k: v for k, v in rep["planner"].items() if isinstance(v, (int, float, str))},
    }
    for k in ("path_length", "length_per_cell", "diagonal_moves", "turns"):
        if k in rep:
            row[f"report_{k}"] = rep[k]
    if png_dir is not None:
        from gbnn_mission.report import mapplot
        (png_dir / f"{tag}.png").write_bytes(mapplot.render_png(plan.layers))
    return row, plan


def peer_row(plan, png_dir: Path | None, tag: str, inner) -> dict:
    track = C.mission_track_m(plan)
    res = C.peer_plan(plan.grid, track[0])
    if "error" in res:
        return res
    cov = C.coverage_figures(res["path_m"], plan.grid, inner)
    cov.update(C.leg_checks(res["path_m"], plan.grid))
    if png_dir is not None:
        from gbnn_mission.report import mapplot
        lon, lat = plan.grid.metres_to_lonlat(res["path_m"][:, 0], res["path_m"][:, 1])
        layers = dataclasses.replace(plan.layers, name=f"{plan.layers.name}: peer (coverage-path-planner)",
                                     track=tuple(zip(map(float, lon), map(float, lat))), missions=())
        (png_dir / f"{tag}.png").write_bytes(mapplot.render_png(layers))
    out = {k: v for k, v in res.items() if k != "path_m"}
    out["waypoints"] = res["points"] - 1   # its path after its start point (= our launch)
    # its track flown by ArduSub: the same SITL-measured model as our report's estimate
    from gbnn_mission.mission.duration import estimate_duration_s
    o = plan.report
    out["model_duration_s"] = estimate_duration_s(
        res["path_m"], speed_m_s=o["speed_m_s"], depth_m=-o["z_m"] if o["z_m"] < 0 else None)
    out.update(cov)
    return out


def warm_up(sweeps) -> None:
    """Load (or, after an edit of the planner, compile) every kernel before any clock starts: the
    bundled harbour once per sweep, from its corner and from a launch point."""
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.pipeline import plan_survey
    s = Survey.from_file(C.EXAMPLES / "harbour.survey.geojson", obstacles=[C.EXAMPLES / "harbour.obstacles.geojson"])
    for sweep in sweeps:
        for start in (None, (-42.87953, 147.33073)):
            plan_survey(s, cell_size=4, start_latlon=start, **({} if sweep is None else {"sweep": sweep}))


def run(quick: bool, png_dir: Path | None) -> dict:
    sweeps = sweeps_available()
    todo, notes = cases(quick)
    warm_up(sweeps)
    if not C.peer_available():
        notes.append("coverage-path-planner is not installed (pip install .[bench]): no peer figures")
    rows, seen = [], {}
    with tempfile.TemporaryDirectory() as d:
        for case in todo:
            from gbnn_mission.geo.gridding import grid_survey
            survey = load_survey(case, Path(d))
            g = grid_survey(survey, cell_size=case.cell)
            key = grid_key(g) + repr(sorted(k.geometry.wkb_hex for k in g.keepouts))
            if key in seen:
                notes.append(f"{case.name} skipped: it grids exactly like {seen[key]}")
                continue
            seen[key] = case.name
            inner = C.inner_cells(g)
            floor = float(np.count_nonzero(g.navigable)) * case.cell
            for start in (None, case.start or auto_start(g)):
                peer = None
                for sweep in sweeps:
                    label = sweep or "current"
                    stag = "nostart" if start is None else "start"
                    tag = f"{case.name}-{label}-{stag}".replace(".", "_")
                    print(f"  {case.name} / {label} / {stag} ...", file=sys.stderr, flush=True)
                    ours, plan = our_row(survey, case, sweep, start, png_dir, tag)
                    track = C.mission_track_m(plan)
                    ours.update(C.coverage_figures(track, plan.grid, inner))
                    ours.update(C.leg_checks(track, plan.grid))
                    cov = plan.result.covered
                    ours["unswept_covered_cells"] = int(np.count_nonzero(cov & ~C.swept_cells(track, plan.grid)))
                    if peer is None and C.peer_available():
                        peer = peer_row(plan, png_dir, f"{case.name}-peer-{stag}".replace(".", "_"), inner)
                    rows.append(figures(case, label, start, ours, peer, floor))
    return {"rows": rows, "notes": notes, "sweeps": [s or "current" for s in sweeps],
            "targets": TARGETS, "turn_deg": C.TURN_DEG}


def figures(case: Case, sweep: str, start, ours: dict, peer: dict | None, floor: float) -> dict:
    ok_peer = peer is not None and "error" not in peer
    r = {"survey": case.name, "note": case.note, "sweep": sweep, "cell_m": case.cell,
         "clearance_m": case.clearance,
         "start": None if start is None else [round(start[0], 6), round(start[1], 6)],
         "ours": ours, "peer": peer, "floor_m": floor,
         "len_floor": ours["length_m"] / floor}
    cost = ours["turn_cost_s"]
    if ok_peer:
        r["len_peer"] = ours["length_m"] / peer["length_m"]
        r["wps_peer"] = ours["waypoints"] / peer["waypoints"]
        peer["estimated_duration_s"] = peer.get("model_duration_s",
                                               peer["length_m"] / ours["speed_m_s"] + cost * peer["turns"])
    checks = {"len_floor": r["len_floor"] <= TARGETS["len_floor"],
              "swept": ours["unswept_covered_cells"] == 0,
              "legs": ours["legs_outside"] == 0 and ours["legs_in_keepout"] == 0}
    if ok_peer:
        checks["len_peer"] = r["len_peer"] <= TARGETS["len_peer"]
        checks["wps_peer"] = r["wps_peer"] <= TARGETS["wps_peer"]
    r["checks"] = checks
    r["pass"] = all(checks.values())
    return r


def fmt_table(res: dict) -> str:
    head = ("| survey | sweep | start | ours km | peer km | /peer | /floor | ours wps | peer wps | /peer "
            "| parts | turns ours/peer | swept % ours/peer | est. min ours/peer | plan s: survey/planner/peer | targets |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in res["rows"]:
        o, p = r["ours"], r["peer"]
        ok = p is not None and "error" not in p
        start = "-" if r["start"] is None else f"{r['start'][0]:.5f},{r['start'][1]:.5f}"
        fails = [f"{k} {r[k]:.3f}>{TARGETS[k]}" if k in TARGETS else
                 (f"{o['unswept_covered_cells']} covered cells off the track" if k == "swept" else
                  f"{o['legs_outside']} legs outside, {o['legs_in_keepout']} into keepouts")
                 for k, v in r["checks"].items() if not v]
        verdict = "PASS" if r["pass"] else "FAIL: " + ", ".join(fails)
        lines.append(
            f"| {r['survey']} | {r['sweep']} | {start} | {o['length_m'] / 1000:.2f} | "
            f"{p['length_m'] / 1000:.2f} | {r['len_peer']:.3f} | {r['len_floor']:.3f} | {o['waypoints']} | "
            f"{p['waypoints']} | {r['wps_peer']:.2f} | {o['parts']} | {o['turns']}/{p['turns']} | "
            f"{100 * o['swept_navigable']:.2f}/{100 * p['swept_navigable']:.2f} | "
            f"{o['estimated_duration_s'] / 60:.0f}/{p['estimated_duration_s'] / 60:.0f} | "
            f"{o['plan_survey_s']:.2f}/{o['planner_s']:.2f}/{p['seconds']:.2f} | {verdict} |"
            if ok else
            f"| {r['survey']} | {r['sweep']} | {start} | {o['length_m'] / 1000:.2f} | - | - | "
            f"{r['len_floor']:.3f} | {o['waypoints']} | - | - | {o['parts']} | {o['turns']}/- | "
            f"{100 * o['swept_navigable']:.2f}/- | "
            f"{o['estimated_duration_s'] / 60:.0f}/- | {o['plan_survey_s']:.2f}/{o['planner_s']:.2f}/- | "
            f"{verdict} |")
    return "\n".join(lines)


def fmt_details(res: dict) -> str:
    out = []
    rows = res["rows"]
    seen = set()
    out.append("\nGrids and peers (per survey and start):")
    for r in rows:
        o, p = r["ours"], r["peer"]
        k = (r["survey"], tuple(r["start"] or ()))
        if k in seen:
            continue
        seen.add(k)
        start = "no start" if r["start"] is None else f"start {r['start'][0]:.5f},{r['start'][1]:.5f}"
        out.append(f"- {r['survey']} ({r['note']}), {start}: grid {o['grid']} of {r['cell_m']:g} m, lanes at "
                   f"{o['lane_angle_deg']:g} deg, {o['navigable_cells']} navigable cells "
                   f"({o['inner_cells']} at least half a cell inside the water), floor {r['floor_m'] / 1000:.2f} km")
        if p is None:
            out.append("    peer: not run")
        elif "error" in p:
            out.append(f"    peer: {p['error']}")
        else:
            lens = [t["length_m"] for t in p["tried"] if t["points"] >= 2]
            out.append(f"    peer: best lanes at {p['angle_deg']:g} deg (ccw from east), unit {p['unit_m']:.2f} m; "
                       f"{len(p['tried'])} runs, lengths {min(lens) / 1000:.2f}..{max(lens) / 1000:.2f} km; "
                       f"{p['points']} points; sweeps {100 * p['swept_navigable']:.2f}% of the navigable cells, "
                       f"{100 * p['swept_inner']:.2f}% of the inner ones (farthest unswept centre "
                       f"{p['max_gap_m']:.2f} m from its path, half a spacing = {r['cell_m'] / 2:g} m); "
                       f"legs leaving the survey / touching a keepout: {p['legs_outside']} / {p['legs_in_keepout']} "
                       f"of {p['legs']} ({p['outside_m']:.1f} m outside, {p['in_keepout_m']:.1f} m inside keepouts); water in {p['water_parts']} part(s); "
                       f"{p['seconds']:.2f} s (all runs {p['seconds_all_angles']:.2f} s)")
    out.append("\nOurs, per row: swept (same check as the peer's), report vs exported, turn model:")
    for r in rows:
        o = r["ours"]
        start = "-" if r["start"] is None else "start"
        extra = "".join(f", report {k[7:]} {o[k]:.4g}" if isinstance(o[k], float) else f", report {k[7:]} {o[k]}"
                        for k in ("report_path_length", "report_length_per_cell", "report_diagonal_moves",
                                  "report_turns") if k in o)
        off = ("" if not o["unswept_covered_cells"] else
               f", {o['unswept_covered_cells']} of the planner's covered cells are off the exported track "
               f"(farthest centre {o['max_gap_m']:.2f} m from it)")
        bad = ("" if not (o["legs_outside"] or o["legs_in_keepout"]) else
               f" ({o['outside_m']:.1f} m outside, {o['in_keepout_m']:.1f} m inside keepouts)")
        out.append(f"- {r['survey']} / {r['sweep']} / {start}: swept {100 * o['swept_navigable']:.2f}% "
                   f"({100 * o['swept_inner']:.2f}% inner){off}; legs leaving the survey / touching a keepout: "
                   f"{o['legs_outside']} / {o['legs_in_keepout']} of {o['legs']}{bad}; "
                   f"covered {o['covered_cells']}/{o['navigable_cells']}, "
                   f"{o['unreachable_cells']} unreachable; exported {o['length_m']:.1f} m vs report "
                   f"{o['report_path_length_m']:.1f} m; {o['waypoints']} wps vs report {o['report_waypoint_count']}; "
                   f"turn sum {o['turn_sum_deg']:.0f} deg; per-turn cost {o['turn_cost_s']:.2f} s "
                   f"({o['turn_cost_source']}){extra}")
    big = [r for r in rows if r["survey"] == "square-2km"]
    by = {(r["sweep"], r["start"] is None): r["ours"]["planner_s"] for r in big}
    for nostart in (True, False):
        if ("lanes", nostart) in by and ("paper", nostart) in by:
            out.append(f"\n2 km at 2 m{' (no start)' if nostart else ' (start)'}: planner lanes / paper = "
                       f"{by[('lanes', nostart)]:.2f} s / {by[('paper', nostart)]:.2f} s = "
                       f"{by[('lanes', nostart)] / by[('paper', nostart)]:.2f} (target <= 1.5)")
    graded = [r for r in rows if r["sweep"] in ("lanes", "current")]
    npass = sum(r["pass"] for r in graded)
    which = ", ".join(sorted({r["sweep"] for r in graded}))
    out.append(f"\nTargets (length <= {TARGETS['len_peer']}x peer, <= {TARGETS['len_floor']}x floor, waypoints "
               f"<= {TARGETS['wps_peer']}x peer; every covered cell within half a spacing of the exported track; "
               f"no leg leaving the survey or touching a keepout), graded on the default sweep ({which}): "
               f"{npass}/{len(graded)} rows PASS" + ("" if npass == len(graded) else " -> FAIL"))
    for n in res["notes"]:
        out.append(f"note: {n}")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 2 km square")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write every figure as JSON")
    ap.add_argument("--png", type=Path, metavar="DIR", help="write each plan's PNG (and the peer's) there")
    args = ap.parse_args(argv)
    if args.png is not None:
        args.png.mkdir(parents=True, exist_ok=True)
    res = run(args.quick, args.png)
    print(f"Survey paths: ours (sweeps: {', '.join(res['sweeps'])}) vs coverage-path-planner vs the floor\n")
    print(fmt_table(res))
    print(fmt_details(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
