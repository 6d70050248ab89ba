"""Benchmark: a fleet (issue 14): N = 2, 3, 4 vehicles beside one, from the same dock, for each
way of dividing the survey, in one run.

    python bench/fleet.py [--methods strips,tour,darp] [--vehicles 2,3,4] [--json FILE] [--png DIR]

Surveys: ../shared/scenarios/geo/lake-bay (``--clearance 2``; skipped with a note when ../shared
is absent) and the bundled harbour (``--clearance 1``), 4 m cells, depth 3 m, each launched from
a dock 25 m outside the survey on the shore nearest docs/survey.md's launch point (the same dock for
every vehicle and for the single vehicle).

One vehicle: ``gbnn_mission.fleet.divide`` with one start (= ``plan_on_grid`` from the dock);
its estimated duration is the SITL-fitted model's (``mission/duration.py``). A fleet:
``divide(..., method=M)`` with N starts at the dock. Makespan: the last vehicle's finish, its
launch delay included (vehicles launch one after another from the dock; the delays are what
keeps them ``separation`` apart, default 2 cell sizes).

Checked here, apart from the planner's own figures:
- swept twice: cells in more than one vehicle's swept mask, and cells there were to sweep
  that no vehicle sweeps;
- coverage on the exported files: the fraction of the cells to sweep whose centre is within half
  a cell of some vehicle's exported waypoint track (bench/_common.py ``swept_cells``);
- separation: every pair of timed tracks sampled every 0.5 s of the plan while both are in the
  water (independent of the module's exact closest approach), the least distance reported.

Targets: makespan <= 1.15 x (one vehicle's estimated duration / N); 0 cells swept twice;
separation never violated. Planning times are wall time on a shared 2-core machine (one run
each: noisy).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

MAKESPAN_TARGET = 1.15

#: (name, survey, obstacles, clearance, dock lat/lon): the dock is 25 m outside the survey on the
#: shore nearest docs/survey.md's launch point (lake-bay 47.3030,8.5530; harbour -42.87953,147.33073)
CASES = [
    ("lake-bay", C.SHARED / "geo" / "lake-bay.survey.geojson", [C.SHARED / "geo" / "lake-bay.obstacles.geojson"],
     2.0, (47.30396, 8.55305)),
    ("harbour", C.EXAMPLES / "harbour.survey.geojson", [C.EXAMPLES / "harbour.obstacles.geojson"],
     1.0, (-42.87949, 147.33032)),
]


def pieces(mask: np.ndarray) -> int:
    """4-connected pieces of a part."""
    from scipy import ndimage
    return int(ndimage.label(mask)[1])


def sampled_min_separation(fp, dt: float = 0.5) -> float:
    """The least distance between two vehicles, every ``dt`` s while both are in the water."""
    best = np.inf
    vs = fp.vehicles
    for i, a in enumerate(vs):
        for b in vs[i + 1:]:
            hi_a = np.inf if a.track.stays else a.finish_s
            hi_b = np.inf if b.track.stays else b.finish_s
            lo = max(0.0 if a.track.waits else a.delay_s, 0.0 if b.track.waits else b.delay_s)
            hi = min(hi_a, hi_b, max(a.finish_s, b.finish_s))
            t = np.arange(lo, hi, dt)
            if len(t):
                d = np.hypot(*(a.track.at(t, a.delay_s) - b.track.at(t, b.delay_s)).T)
                best = min(best, float(d.min()))
    return best


def exported_coverage(fp) -> float:
    """Fraction of the cells to sweep within half a cell of some vehicle's exported track."""
    from gbnn_mission.pipeline import track_metres
    hit = np.zeros_like(fp.todo)
    for v in fp.vehicles:
        hit |= C.swept_cells(track_metres(fp.grid, v.plan.missions, v.launch_latlon), fp.grid)
    n = int(np.count_nonzero(fp.todo))
    return float(np.count_nonzero(hit & fp.todo) / n) if n else 1.0


def fleet_row(fp, single_s: float, wall: float) -> dict:
    from gbnn_mission.fleet.report import fleet_report
    from gbnn_mission.mission.build import MissionOptions
    rep = fleet_report(fp, MissionOptions(depth=3))
    n = len(fp.vehicles)
    f = rep["fleet"]
    sep = sampled_min_separation(fp)
    row = {
        "vehicles": n, "method": fp.method, "makespan_s": fp.makespan_s, "ideal_s": single_s / n,
        "ratio": fp.makespan_s / (single_s / n), "balance": f["balance"],
        "swept_twice": f["cells_swept_twice"], "unswept": f["unswept_cells"],
        "exported_coverage": exported_coverage(fp),
        "min_separation_m": sep if np.isfinite(sep) else None, "separation_m": fp.separation_m,
        "exact_min_separation_m": f["min_separation_m"],
        "delays_s": [v.delay_s for v in fp.vehicles],
        "waypoints": sum(v["waypoint_count"] for v in rep["vehicles"]),
        "turns": sum(v["turns"] for v in rep["vehicles"]),
        "transit_over_others": sum(v["transit_cells_over_others"] for v in rep["vehicles"]),
        "pieces": [pieces(v.part) for v in fp.vehicles],
        "rounds": fp.rounds, "seconds": wall,
    }
    fails = []
    if n > 1 and row["ratio"] > MAKESPAN_TARGET:
        fails.append(f"makespan {row['ratio']:.3f}>{MAKESPAN_TARGET}")
    if row["swept_twice"] or row["unswept"]:
        fails.append(f"swept twice {row['swept_twice']}, unswept {row['unswept']}")
    if row["min_separation_m"] is not None and row["min_separation_m"] < fp.separation_m - 1e-6:
        fails.append(f"separation {row['min_separation_m']:.1f}<{fp.separation_m:g} m")
    row["targets"] = "PASS" if not fails else "FAIL: " + "; ".join(fails)
    return row


def run(methods, ns, png_dir: Path | None) -> dict:
    from gbnn_mission.fleet import divide
    from gbnn_mission.geo.gridding import grid_survey
    from gbnn_mission.geo.launch import entry_cell
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.mission.build import MissionOptions
    options = MissionOptions(depth=3)
    out = {"rows": [], "notes": [], "redivision": []}
    for name, survey, obstacles, clearance, dock in CASES:
        if not survey.exists():
            out["notes"].append(f"{name} skipped: {survey} is absent")
            continue
        grid = grid_survey(Survey.from_file(survey, obstacles=obstacles, clearance=clearance), cell_size=4.0)
        start = entry_cell(grid, *dock)
        e, n_ = grid.lonlat_to_metres(dock[1], dock[0])
        outside = float(grid.area_m.distance(shapely.Point(float(e), float(n_))))
        t0 = time.perf_counter()
        one = divide(grid, [start], launch_latlons=[dock], options=options)
        single = {"survey": name, "vehicles": 1, "method": "-", "makespan_s": one.makespan_s,
                  "seconds": time.perf_counter() - t0, "dock_outside_m": outside,
                  "cells": int(np.count_nonzero(one.todo))}
        out["rows"].append(single)
        out["redivision"].append(redivision_rows(grid, name))
        for method in methods:
            for n in ns:
                t0 = time.perf_counter()
                fp = divide(grid, [start] * n, launch_latlons=[dock] * n, options=options, method=method)
                row = {"survey": name, **fleet_row(fp, one.makespan_s, time.perf_counter() - t0)}
                out["rows"].append(row)
                print(f"  {name} {method} N={n}: {row['ratio']:.3f} {row['targets']}", file=sys.stderr)
                if png_dir is not None:
                    from gbnn_mission.fleet.report import base_layers, vehicle_layers
                    from gbnn_mission.report.mapplot import render_png
                    (png_dir / f"{name}-{method}-{n}.png").write_bytes(
                        render_png(base_layers(fp), vehicles=vehicle_layers(fp)))
    return out


def redivision_rows(grid, name: str, repeat: int = 3) -> dict:
    """What the fleet service will call after a dropout: half the survey (lane order) covered,
    two vehicles left at the two ends of the rest, the rest re-divided (strips): the wall time,
    median of ``repeat``."""
    from gbnn_mission.fleet import redivide
    from gbnn_mission.fleet.partition import lane_order
    from gbnn_mission.mission.build import MissionOptions
    order = lane_order(grid.navigable)
    covered = np.zeros_like(grid.navigable)
    half = order[: len(order) // 2]
    covered[half[:, 1], half[:, 0]] = True
    rest = order[len(order) // 2:]
    lonlat = grid.cell_to_lonlat([rest[0], rest[-1]])
    here = [(float(la), float(lo)) for lo, la in lonlat]
    times, fp = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        fp = redivide(grid, here, covered=covered, options=MissionOptions(depth=3))
        times.append(time.perf_counter() - t0)
    return {"survey": name, "cells_left": int(np.count_nonzero(fp.todo)), "vehicles": 2,
            "seconds_median": float(np.median(times)), "swept_twice": fp.swept_twice, "unswept": fp.unswept,
            "rounds": fp.rounds}


def fmt_table(res) -> str:
    lines = ["| survey | method | N | makespan (min) | one vehicle / N (min) | ratio | balance | swept twice / unswept | "
             "exported coverage | min separation (m) | launch delays (s) | waypoints | turns | transit cells over others | pieces per part | rounds | planning s | targets |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        if r["vehicles"] == 1:
            lines.append(f"| {r['survey']} | one vehicle | 1 | {r['makespan_s'] / 60:.1f} | - | - | - | - | - | - | - | - "
                         f"| - | - | - | - | {r['seconds']:.1f} | dock {r['dock_outside_m']:.0f} m outside, {r['cells']} cells |")
            continue
        sep = "-" if r["min_separation_m"] is None else f"{r['min_separation_m']:.1f} (>= {r['separation_m']:g})"
        lines.append(
            f"| {r['survey']} | {r['method']} | {r['vehicles']} | {r['makespan_s'] / 60:.1f} | {r['ideal_s'] / 60:.1f} | "
            f"{r['ratio']:.3f} | {r['balance']:.3f} | {r['swept_twice']} / {r['unswept']} | "
            f"{100 * r['exported_coverage']:.2f}% | {sep} | {', '.join(f'{d:.0f}' for d in r['delays_s'])} | "
            f"{r['waypoints']} | {r['turns']} | {r['transit_over_others']} | {', '.join(map(str, r['pieces']))} | "
            f"{r['rounds']} | {r['seconds']:.1f} | {r['targets']} |")
    if res.get("redivision"):
        lines += ["", "Re-division (half the survey covered, 2 vehicles left at the two ends of the rest, strips; "
                  "wall time, median of 3):", "",
                  "| survey | cells left | vehicles | seconds | swept twice / unswept | rounds |", "|---|---|---|---|---|---|"]
        lines += [f"| {r['survey']} | {r['cells_left']} | {r['vehicles']} | {r['seconds_median']:.2f} | "
                  f"{r['swept_twice']} / {r['unswept']} | {r['rounds']} |" for r in res["redivision"]]
    return "\n".join(lines + [f"\n{n}" for n in res["notes"]])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="strips,tour,darp", help="comma-separated (default all)")
    ap.add_argument("--vehicles", default="2,3,4", help="comma-separated fleet sizes (default 2,3,4)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write every figure as JSON")
    ap.add_argument("--png", type=Path, metavar="DIR", help="write each fleet's PNG there")
    args = ap.parse_args(argv)
    if args.png is not None:
        args.png.mkdir(parents=True, exist_ok=True)
    res = run(args.methods.split(","), [int(v) for v in args.vehicles.split(",")], args.png)
    print("A fleet: N vehicles from one dock beside one vehicle (4 m cells, depth 3 m, SITL-fitted durations)\n")
    print(fmt_table(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=float) + "\n")
    fleet = [r for r in res["rows"] if r["vehicles"] > 1]
    return 0 if fleet and all(r["targets"] == "PASS" for r in fleet if r["method"] == "strips") else 1


if __name__ == "__main__":
    raise SystemExit(main())
