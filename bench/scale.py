"""Benchmark: the fast GBNN mode at scale (docs/fast-mode.md, Figures). Every big input is generated, seeded.

    python bench/scale.py [--quick] [--json] [--baseline REV]

Figures: planning time on paper-like-30 (fast mode on both engines, and faithful); a 1000x1000
map with 300 obstacles, measured in the same run beside the planner of revision ``--baseline``
(default :data:`BASELINE`, the code before issue 13's speed-ups, extracted with ``git archive``
into a temporary directory; ``--baseline none`` skips it), and a 2000x2000 map with 1200 (time,
peak memory, coverage); ``gbnn-mission plan`` end to end on
a 2 km x 2 km survey at 2 m cells; and the same survey by the `coverage-path-planner` package
(C++ boustrophedon, pattern "lines", install with ``pip install .[bench]``): path length and
planning time as ratios. Big runs go to child processes so each peak memory is its own (RSS,
interpreter and numba included). ``--quick`` shrinks the maps for a smoke run.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402
from _common import PY, REPO, survey_files  # noqa: E402


#: The revision measured beside (the 1000x1000 map here; --help and plan-grid in bench/startup.py):
#: the code before issue 13's work (its planner is the one 9a5eb39 still had).
BASELINE = "da538ff"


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


def child_grid(n: int, obstacles: int, engine: str = "") -> dict:
    """Plan the n x n map on ``engine`` (default: the planner's own choice, which on the baseline's
    code is numba: the map is far above the numpy engine's limit). Works on the baseline's code
    too (its own gbnn_mission comes first on the path)."""
    import gbnn_mission
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    from gbnn_mission.planner.fast import FastGBNNPlanner
    # load (or compile: the baseline's kernels are new to numba) every kernel before the clock
    # starts, with escapes in both sweeps; and scipy, which big maps' reachability uses
    for sweep in ("paper", "lanes"):
        FastGBNNPlanner(GridMap.from_text("..#..\nS.#..\n.....\n..#.."), sweep=sweep).run(snapshot_step=1)
    import scipy.ndimage  # noqa: F401
    kw = {"engine": engine} if engine else {}
    plan(GridMap.from_text("..#..\nS.#..\n.....\n..#.."), **kw)  # (the chosen engine's kernels too)
    grid = random_grid(n, obstacles)
    t0, c0 = time.perf_counter(), time.process_time()
    r = plan(grid, **kw)
    m = r.metrics()
    return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
            "planning_seconds": m["planning_seconds"], "engine": r.params.get("engine", "numba"),
            "coverage": m["coverage_rate"], "steps": m["total_steps"], "overlap_rate": m["overlap_rate"],
            "deadlocks": m["deadlocks"], "source": str(Path(gbnn_mission.__file__).parent),
            "path_digest": int(np.bitwise_xor.reduce(r.path.ravel() * np.arange(1, r.path.size + 1)))}


def in_child(*args, source: Path | None = None) -> dict:
    """Run ``child_*`` in a fresh interpreter (on the package under ``source``, default this
    checkout); its result carries its peak RSS in MB."""
    env = None if source is None else {**os.environ, "PYTHONPATH": str(source)}
    out = subprocess.run([PY, __file__, "--child", *map(str, args)], capture_output=True, text=True,
                         check=True, cwd=REPO if source is None else source, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def baseline_source(rev: str, dest: Path) -> Path:
    """The package as it was at ``rev`` (``git archive``), unpacked under ``dest``."""
    tar = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev, "gbnn_mission"],
                         capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(dest, filter="data")
    return dest


def paper30(repeat: int) -> dict:
    """Median planning seconds on paper-like-30, in this (warm) process: the fast mode on numba
    and on numpy (the engine "auto" picks there), and the faithful mode."""
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    g = GridMap.from_file(REPO / "gbnn_mission" / "examples" / "paper-like-30.map")
    out = {}
    from gbnn_mission.native import library
    runs = [("numba", dict(engine="numba"), repeat), ("numpy", dict(engine="numpy"), 3),
            ("faithful", dict(mode="faithful"), 3)]
    if library() is not None:
        runs.insert(0, ("c", dict(engine="c"), repeat))
    for key, kw, n in runs:
        plan(g, **kw)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            plan(g, **kw)
            times.append(time.perf_counter() - t0)
        out[key] = statistics.median(times)
    return out


def child_survey(side_m: float, obstacles: int, cell: float) -> dict:
    """GBNN through the pipeline (in-process: its path) and the peer on the same survey."""
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.pipeline import plan_survey
    # load (or, after an edit of the planner, compile) the kernels before the clock starts
    plan_survey(Survey.from_file(C.EXAMPLES / "harbour.survey.geojson",
                                 obstacles=[C.EXAMPLES / "harbour.obstacles.geojson"]), cell_size=4)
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
        if not C.peer_available():
            return {**res, "peer": None}
        e, n = sp.grid.lonlat_to_metres(rep["launch"]["lon"], rep["launch"]["lat"])
        # the same water (survey minus the grid's grown keepouts), the better of its lane directions
        peer = C.peer_plan(sp.grid, (float(e), float(n)))
        if "error" in peer:
            return {**res, "peer": None, "peer_error": peer["error"]}
        return {**res, "peer": {"path_m": peer["length_m"], "seconds": peer["seconds"],
                                "angle_deg": peer["angle_deg"], "unit_m": peer["unit_m"]}}


def cli_plan(side_m: float, obstacles: int, cell: float) -> dict:
    """``gbnn-mission plan`` end to end, in a fresh process (interpreter start included)."""
    with tempfile.TemporaryDirectory() as d:
        s, o = survey_files(Path(d), side_m, obstacles)
        cmd = [str(Path(PY).parent / "gbnn-mission"), "plan", str(s), "--obstacles", str(o),
               "--cell-size", str(cell), "--out", str(Path(d) / "m.waypoints")]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        return {"seconds": time.perf_counter() - t0}


def figures(quick: bool, baseline: str | None = BASELINE) -> list[tuple[str, str, str]]:
    """(figure, value, target) rows."""
    n1, n2, side = (200, 400, 400.0) if quick else (1000, 2000, 2000.0)
    rows = []
    p = paper30(5 if quick else 20)
    if "c" in p:
        rows.append(("paper-like-30: fast planning, C (auto's; warm)", f"{1000 * p['c']:.1f} ms", "<= 10 ms"))
    rows.append(("paper-like-30: fast planning, numba (warm)", f"{1000 * p['numba']:.1f} ms", "<= 10 ms"))
    rows.append(("paper-like-30: fast planning, numpy (auto's without C)", f"{1000 * p['numpy']:.1f} ms",
                 "no kernels to load (docs/cli.md, Start-up)"))
    rows.append(("paper-like-30: faithful planning", f"{1000 * p['faithful']:.1f} ms",
                 f"numba is {p['faithful'] / p['numba']:.0f}x faster"))
    for n, obs, target in ((n1, 300 * n1 * n1 // 10**6 or 12, "<= 2 s (issue 13), <= 1 GB"),
                           (n2, 1200 * n2 * n2 // (4 * 10**6) or 40, "completes")):
        g = in_child("grid", n, obs)
        rows.append((f"{n}x{n}, {obs} obstacles: time / peak RSS ({g['engine']})",
                     f"{g['seconds']:.2f} s (cpu {g['cpu_seconds']:.2f} s) / {g['peak_mb']:.0f} MB", target))
        if n == n1 and g["engine"] == "c":
            nb = in_child("grid", n, obs, "numba")
            same = "same path" if nb["path_digest"] == g["path_digest"] else "PATH DIFFERS"
            rows.append(("  the same map on numba, same run",
                         f"{nb['seconds']:.2f} s (cpu {nb['cpu_seconds']:.2f} s) / {nb['peak_mb']:.0f} MB",
                         f"C {nb['cpu_seconds'] / g['cpu_seconds']:.2f}x less cpu; {same}"))
        if n == n1 and baseline:
            with tempfile.TemporaryDirectory() as d:
                b = in_child("grid", n, obs, source=baseline_source(baseline, Path(d)))
            same = "same path" if b["path_digest"] == g["path_digest"] else "PATH DIFFERS"
            rows.append((f"  the same map at {baseline} (before), same run",
                         f"{b['seconds']:.2f} s (cpu {b['cpu_seconds']:.2f} s) / {b['peak_mb']:.0f} MB",
                         f"now {b['cpu_seconds'] / g['cpu_seconds']:.2f}x less cpu; {same}"))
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
    ap.add_argument("--baseline", default=BASELINE, metavar="REV",
                    help=f"revision to time the 1000x1000 map beside (default {BASELINE}; none: skip)")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, *nums = args.child
        fn = {"grid": lambda: child_grid(int(nums[0]), int(nums[1]), *nums[2:]),
              "survey": lambda: child_survey(float(nums[0]), int(nums[1]), float(nums[2]))}[kind]
        res = fn()
        res["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps(res))
        return 0
    rows = figures(args.quick, None if args.baseline == "none" else args.baseline)
    if args.json:
        print(json.dumps(rows))
    else:
        for name, value, target in rows:
            print(f"{name:52} {value:34} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
