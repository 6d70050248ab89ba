"""Benchmark: the fast GBNN mode at scale (the README, section Scale). Every big input is generated, seeded.

    python bench/scale.py [--quick] [--json]

Figures: planning time on paper-like-30 (fast and faithful); a 1000x1000 map with 300 obstacles
and a 2000x2000 map with 1200 (time, peak memory, coverage); ``gbnn-mission plan`` end to end on
a 2 km x 2 km survey at 2 m cells; and the same survey by the `coverage-path-planner` package
(C++ boustrophedon, pattern "lines", install with ``pip install .[bench]``): path length and
planning time as ratios. Big runs go to child processes so each peak memory is its own (RSS,
interpreter and numba included). ``--quick`` shrinks the maps for a smoke run.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
#: Metres per coordinate unit fed to the peer (see child_survey).
PEER_UNIT = 10.0
PY = sys.executable


def random_grid(n: int, obstacles: int, seed: int = 1):
    """An n x n map with ``obstacles`` random rectangles of 2..24 cells a side, start (0, 0)."""
    from gbnn_mission.grid.gridmap import GridMap
    rng = np.random.default_rng(seed)
    free = np.ones((n, n), dtype=bool)
    for _ in range(obstacles):
        x, y = rng.integers(0, n, 2)
        a, b = rng.integers(2, 25, 2)
        free[y:y + b, x:x + a] = False
    free[0, 0] = True
    return GridMap(free, start=(0, 0), name=f"random-{n}")


def child_grid(n: int, obstacles: int) -> dict:
    from gbnn_mission.planner import plan
    plan(random_grid(8, 2))  # load the compiled kernels before the clock starts
    grid = random_grid(n, obstacles)
    t0 = time.perf_counter()
    m = plan(grid).metrics()
    return {"seconds": time.perf_counter() - t0, "coverage": m["coverage_rate"],
            "steps": m["total_steps"], "overlap_rate": m["overlap_rate"], "deadlocks": m["deadlocks"]}


def in_child(*args) -> dict:
    """Run ``child_*`` in a fresh interpreter; its result carries its peak RSS in MB."""
    out = subprocess.run([PY, __file__, "--child", *map(str, args)], capture_output=True, text=True,
                         check=True, cwd=REPO)
    return json.loads(out.stdout.strip().splitlines()[-1])


def paper30(repeat: int) -> dict:
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    g = GridMap.from_file(REPO / "gbnn_mission" / "examples" / "paper-like-30.map")
    out = {}
    for mode in ("fast", "faithful"):
        plan(g, mode=mode)
        times = []
        for _ in range(repeat if mode == "fast" else 3):
            t0 = time.perf_counter()
            plan(g, mode=mode)
            times.append(time.perf_counter() - t0)
        out[mode] = statistics.median(times)
    return out


def survey_files(tmp: Path, side_m: float, obstacles: int, seed: int = 2):
    """A side_m square survey near Hobart with ``obstacles`` rectangles (10..80 m), as GeoJSON."""
    rng = np.random.default_rng(seed)
    lat0, lon0 = -42.95, 147.40
    dlat = 1 / 111_320.0
    dlon = 1 / (111_320.0 * math.cos(math.radians(lat0)))

    def ring(x0, y0, x1, y1):
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        return [[lon0 + x * dlon, lat0 + y * dlat] for x, y in pts]

    def fc(polys, role=None):
        feats = [{"type": "Feature", "properties": {"name": f"o{i}", **({"role": role} if role else {})},
                  "geometry": {"type": "Polygon", "coordinates": [p]}} for i, p in enumerate(polys)]
        return {"type": "FeatureCollection", "features": feats}

    rects = []
    for _ in range(obstacles):
        x, y = rng.uniform(50, side_m - 150, 2)
        a, b = rng.uniform(10, 80, 2)
        rects.append((x, y, x + a, y + b))
    s, o = tmp / "square.survey.geojson", tmp / "square.obstacles.geojson"
    s.write_text(json.dumps(fc([ring(0, 0, side_m, side_m)], role="survey")))
    o.write_text(json.dumps(fc([ring(*r) for r in rects])))
    return s, o


def child_survey(side_m: float, obstacles: int, cell: float) -> dict:
    """GBNN through the pipeline (in-process: its path) and the peer on the same survey."""
    from pyproj import Transformer

    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.pipeline import plan_survey
    with tempfile.TemporaryDirectory() as d:
        s, o = survey_files(Path(d), side_m, obstacles)
        survey = Survey.from_file(s, obstacles=[o])
        t0 = time.perf_counter()
        sp = plan_survey(survey, cell_size=cell)
        ours_s = time.perf_counter() - t0
        rep = sp.report
        res = {"pipeline_seconds": ours_s, "planner_seconds": rep["planner"]["planning_seconds"],
               "cells": rep["grid_width"] * rep["grid_height"], "path_m": rep["path_length_m"],
               "coverage": rep["planner"]["coverage_rate"], "lane_angle_deg": rep["lane_angle_deg"]}
        try:
            import coverage_path_planner as cpp
        except ImportError:
            return {**res, "peer": None}
        to_m = Transformer.from_crs("EPSG:4326", f"EPSG:{rep['epsg']}", always_xy=True)
        area = json.loads(s.read_text())["features"][0]["geometry"]["coordinates"][0]
        ox, oy = (min(v) for v in to_m.transform(*zip(*area)))
        # the peer wants small local coordinates: past ~1000 units it returns an empty or clipped
        # path (measured), so it gets units of PEER_UNIT metres (its result is scale-free)

        def poly(coords):
            xs, ys = to_m.transform(*zip(*coords[:-1]))
            return cpp.Polygon([cpp.Point((x - ox) / PEER_UNIT, (y - oy) / PEER_UNIT)
                                for x, y in zip(xs, ys)])
        env = cpp.Environment(poly(area))
        for f in json.loads(o.read_text())["features"]:
            env.addObstacle(poly(f["geometry"]["coordinates"][0]))
        sx, sy = to_m.transform(rep["launch"]["lon"], rep["launch"]["lat"])
        sx, sy = (sx - ox) / PEER_UNIT, (sy - oy) / PEER_UNIT
        best = None
        for angle in (0.0, math.pi / 2):  # the peer gets its better lane direction
            st = cpp.PathSettings()
            st.pattern, st.offset, st.angle = "lines", cell / PEER_UNIT, angle
            st.distanceToBorder, st.mowArea = cell / 2 / PEER_UNIT, True
            st.mowBorder, st.mowExclusionsBorder = False, False
            t0 = time.perf_counter()
            r = cpp.PathService().computeFullTask(env, st, cpp.Point(float(sx), float(sy)))
            dt = time.perf_counter() - t0
            p = PEER_UNIT * np.array([(q.x, q.y) for q in r.path.getPoints()])
            length = float(np.hypot(*np.diff(p, axis=0).T).sum())
            if best is None or length < best["path_m"]:
                best = {"path_m": length, "seconds": dt, "angle_rad": angle}
        return {**res, "peer": best}


def cli_plan(side_m: float, obstacles: int, cell: float) -> dict:
    """``gbnn-mission plan`` end to end, in a fresh process (interpreter start included)."""
    with tempfile.TemporaryDirectory() as d:
        s, o = survey_files(Path(d), side_m, obstacles)
        cmd = [str(Path(PY).parent / "gbnn-mission"), "plan", str(s), "--obstacles", str(o),
               "--cell-size", str(cell), "--out", str(Path(d) / "m.waypoints")]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        return {"seconds": time.perf_counter() - t0}


def figures(quick: bool) -> list[tuple[str, str, str]]:
    """(figure, value, target) rows."""
    n1, n2, side = (200, 400, 400.0) if quick else (1000, 2000, 2000.0)
    rows = []
    p = paper30(5 if quick else 20)
    rows.append(("paper-like-30: fast planning", f"{1000 * p['fast']:.1f} ms", "<= 10 ms"))
    rows.append(("paper-like-30: faithful planning", f"{1000 * p['faithful']:.1f} ms",
                 f"fast is {p['faithful'] / p['fast']:.0f}x faster"))
    for n, obs, target in ((n1, 300 * n1 * n1 // 10**6 or 12, "<= 5 s, <= 1 GB"),
                           (n2, 1200 * n2 * n2 // (4 * 10**6) or 40, "completes")):
        g = in_child("grid", n, obs)
        rows.append((f"{n}x{n}, {obs} obstacles: time / peak RSS",
                     f"{g['seconds']:.2f} s / {g['peak_mb']:.0f} MB", target))
        rows.append((f"{n}x{n}: coverage / steps / overlap", f"{100 * g['coverage']:.2f}% / {g['steps']} / "
                     f"{100 * g['overlap_rate']:.2f}%", "100%"))
    sv = in_child("survey", side, 40, 2.0)
    c = cli_plan(side, 40, 2.0)
    km = f"{side / 1000:g} km"
    rows.append((f"gbnn-mission plan, {km} square at 2 m ({sv['cells']} cells)", f"{c['seconds']:.1f} s",
                 "<= 15 s end to end"))
    rows.append(("  plan_survey / planner alone", f"{sv['pipeline_seconds']:.1f} s / "
                 f"{sv['planner_seconds']:.1f} s", ""))
    peer = sv["peer"]
    if peer is None:
        rows.append(("coverage-path-planner peer", "not installed", "pip install .[bench]"))
    else:
        rows.append(("path: GBNN / peer", f"{sv['path_m'] / 1000:.1f} km / {peer['path_m'] / 1000:.1f} km"
                     f" = {sv['path_m'] / peer['path_m']:.3f}", "<= 1.10"))
        rows.append(("planning: GBNN planner / peer", f"{sv['planner_seconds']:.2f} s / "
                     f"{peer['seconds']:.2f} s = {sv['planner_seconds'] / peer['seconds']:.2f}", ""))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small maps, for a smoke run")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, *nums = args.child
        fn = {"grid": lambda: child_grid(int(nums[0]), int(nums[1])),
              "survey": lambda: child_survey(float(nums[0]), int(nums[1]), float(nums[2]))}[kind]
        res = fn()
        res["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps(res))
        return 0
    rows = figures(args.quick)
    if args.json:
        print(json.dumps(rows))
    else:
        for name, value, target in rows:
            print(f"{name:52} {value:34} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
