"""Benchmark: the whole ``gbnn-mission plan`` command on 2 km and 4 km squares at 2 m cells.

    python bench/plan_survey.py [--repeat N] [--sides 2000 4000] [--obstacles K] [--profile] [--json]
                                [--bathymetry]

Each run is a fresh process, as a user starts it (interpreter start, imports, loading the compiled
kernels included): the generated square near Hobart (bench/_common.py ``survey_files``, seeded)
with ``K`` rectangular obstacles (default 40, the survey of bench/scale.py), planned at 2 m into
all four output formats (.waypoints, .plan, .geojson, .kml; split into parts) and the JSON report.
Wall time, peak RSS and CPU time (user + system; ``os.wait4``: the child's own) are the medians
of ``N`` runs (default 3), printed against the targets of issue 13. On a machine shared with other
work the wall time is what the load leaves; the CPU time is the steadier figure.

``--profile`` adds one more run per side, in a child process that wraps the pipeline's stages
(gridding, planner, route, mission parts, map layers, fence, report, rendering, writing) with
timers and prints the wall and CPU seconds of each and the peak RSS once it is done; the first row
is the time from the child's start to the command's first stage. The child runs the same
``gbnn_mission.cli.main`` the console script runs. CPU seconds are the process's, every thread's:
the planner's row includes the covered-area thread that runs beside it (pipeline.plan_survey).

``--bathymetry`` (issue 25) measures each side twice in the same run, interleaved after one
warm-up run of each: the command as above, and the same with ``--bathymetry`` a depth raster of a
million cells over the square (GeoTIFF in UTM 55S, 20 m deep with ``--shoals`` seeded 2 m shoals,
default 10, which become no-go water at the default 2 m depth plus 1 m under the keel); it prints
both and their ratios against the target of at most 1.5x the time and the memory. A third
command plans the same no-go water given as a GeoJSON obstacle layer instead of the raster: what
the raster itself costs (reading it, rasterio's import, its no-go outlines), apart from the harder
survey its shoals make (more obstacles, lanes broken into more waypoints).

The package is byte-compiled first, as an install is (bench/startup.py says why).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the profile child's start (numpy, imported next, counts as start-up)
T_PROCESS, C_PROCESS = time.perf_counter(), time.process_time()

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import PY, REPO, survey_files  # noqa: E402

CELL_M = 2.0
#: (wall seconds, peak MB) targets by side (m): issue 13
TARGETS = {2000.0: (2.5, 500.0), 4000.0: (12.0, 2048.0)}
#: Figures measured before this benchmark's work (2 km: issue 13; 4 km: measured the same way)
BEFORE = {2000.0: "5.8 s / 720 MB"}
OUTPUTS = ("m.waypoints", "m.plan", "m.geojson", "m.kml")
#: The stages the profile child times: (module, attribute, label), in pipeline order.
STAGES = (
    ("gbnn_mission.pipeline", "grid_survey", "gridding"),
    ("gbnn_mission.pipeline", "run_planner", "planner"),
    ("gbnn_mission.pipeline", "make_route", "route"),
    ("gbnn_mission.pipeline", "build_mission", "mission parts"),
    ("gbnn_mission.pipeline", "map_layers", "map layers"),
    ("gbnn_mission.pipeline", "plan_fence", "fence"),
    ("gbnn_mission.pipeline", "survey_report", "report"),
    ("gbnn_mission.cli.plan", "render_outputs", "render files"),
    ("gbnn_mission.cli.plan", "write_all", "write files"),
)


def plan_args(d: Path, side_m: float, obstacles: int) -> list[str]:
    s, o = survey_files(d, side_m, obstacles)
    return ["plan", str(s), "--obstacles", str(o), "--cell-size", f"{CELL_M:g}",
            "--out", *(str(d / f) for f in OUTPUTS), "--report", str(d / "r.json"), "--quiet"]


#: issue 25: a plan with a million-cell raster within this many times the plan without it
RASTER_TARGET = 1.5
RASTER_CELLS = 1000  # a side: 1000 x 1000 cells


def bathymetry_raster(d: Path, side_m: float, seed: int = 5, shoals: int = 10) -> Path:
    """A RASTER_CELLS x RASTER_CELLS GeoTIFF of depths (m, positive down) over the square of
    :func:`survey_files` (20 m margin), 20 m deep with ``shoals`` discs at 2 m (seeded)."""
    import numpy as np
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_origin

    surv = json.loads((d / "square.survey.geojson").read_text())["features"][0]["geometry"]["coordinates"][0]
    t = Transformer.from_crs(4326, 32755, always_xy=True)
    xs, ys = t.transform([c[0] for c in surv], [c[1] for c in surv])
    x0, y0, x1, y1 = min(xs) - 20, min(ys) - 20, max(xs) + 20, max(ys) + 20
    cell = max(x1 - x0, y1 - y0) / RASTER_CELLS
    rng = np.random.default_rng(seed)
    cx, cy = np.meshgrid(x0 + (np.arange(RASTER_CELLS) + 0.5) * cell, y1 - (np.arange(RASTER_CELLS) + 0.5) * cell)
    depth = np.full((RASTER_CELLS, RASTER_CELLS), 20.0, np.float32)
    for _ in range(shoals):
        px, py = rng.uniform(x0 + 100, x0 + side_m - 100), rng.uniform(y0 + 100, y0 + side_m - 100)
        depth[(cx - px) ** 2 + (cy - py) ** 2 < rng.uniform(15, 60) ** 2] = 2.0
    f = d / "depths.tif"
    with rasterio.open(f, "w", driver="GTiff", width=RASTER_CELLS, height=RASTER_CELLS, count=1, dtype="float32",
                       crs="EPSG:32755", transform=from_origin(x0, y1, cell, cell)) as ds:
        ds.write(depth, 1)
    return f


def no_go_layer(d: Path, tif: Path) -> Path:
    """The raster's no-go water (at the default 2 m depth + 1 m under the keel) as GeoJSON."""
    from shapely.geometry import mapping

    from gbnn_mission.geo.bathymetry import Bathymetry
    from gbnn_mission.geo.survey import Survey
    area = Survey.from_file(d / "square.survey.geojson").area
    areas = Bathymetry.from_file(tif, area_lonlat=area).no_go(min_depth=3.0, max_depth=None)
    f = d / "no-go.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": a.cause}, "geometry": mapping(a.geometry.intersection(area))}
        for a in areas]}))
    return f


def raster_rows(sides, obstacles: int, repeat: int, shoals: int) -> list[tuple[str, str, str]]:
    """Each side without and with the raster (and with its no-go water as a vector layer),
    interleaved in one run after a warm-up of each."""
    out = []
    for side in sides:
        km = f"{side / 1000:g} km"
        with tempfile.TemporaryDirectory() as d:
            plain = plan_args(Path(d), side, obstacles)
            tif = bathymetry_raster(Path(d), side, shoals=shoals)
            with_raster = [*plain, "--bathymetry", str(tif)]
            with_layer = [*plain[:4], str(no_go_layer(Path(d), tif)), *plain[4:]]
            run_once(plain), run_once(with_raster), run_once(with_layer)   # warm: page cache, kernels
            a, b, c = [], [], []
            for _ in range(repeat):
                a.append(run_once(plain))
                b.append(run_once(with_raster))
                c.append(run_once(with_layer))
            wa, ma = statistics.median(r[0] for r in a), statistics.median(r[1] for r in a)
            wb, mb = statistics.median(r[0] for r in b), statistics.median(r[1] for r in b)
            ok = wb <= RASTER_TARGET * wa and mb <= RASTER_TARGET * ma
            out.append((f"plan {km} at 2 m, {obstacles} obstacles, without / with a {RASTER_CELLS ** 2:,}-cell raster "
                        f"({shoals} shoals)",
                        f"{wa:.2f} s / {ma:.0f} MB; {wb:.2f} s / {mb:.0f} MB",
                        f"ratio {wb / wa:.2f}x time, {mb / ma:.2f}x memory (target <= {RASTER_TARGET:g}x: "
                        f"{'meets' if ok else 'MISSES'}); medians of {repeat} interleaved runs"))
            wc, mc = statistics.median(r[0] for r in c), statistics.median(r[1] for r in c)
            out.append((f"  the same no-go water as a vector layer instead (its shoals' share of the cost)",
                        f"{wc:.2f} s / {mc:.0f} MB", f"the raster against it: {wb / wc:.2f}x time, {mb / mc:.2f}x memory"))
            out.append(("  CPU (user + system), median: without / with",
                        f"{statistics.median(r[2] for r in a):.2f} s / {statistics.median(r[2] for r in b):.2f} s",
                        "runs' wall times with: " + ", ".join(f"{r[0]:.2f} s" for r in b)))
    return out


def run_once(args: list[str]) -> tuple[float, float, float]:
    """(wall seconds, peak RSS MB, CPU seconds: user + system) of one ``gbnn-mission`` process."""
    exe = str(Path(PY).parent / "gbnn-mission")
    t0 = time.perf_counter()
    proc = subprocess.Popen([exe, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode:
        raise SystemExit(f"gbnn-mission {' '.join(args)} failed ({proc.returncode}):\n{err}")
    return wall, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime


def child_profile(args: list[str]) -> dict:
    """Run the command in this process with every stage timed; the stages' seconds and peak RSS."""
    import importlib
    import resource
    t_start = time.perf_counter()
    times: dict[str, float] = {}
    cpu: dict[str, float] = {}
    peak: dict[str, float] = {}
    first: list[float] = []

    def timed(fn, label):
        def wrapper(*a, **k):
            t0, c0 = time.perf_counter(), time.process_time()
            if not first:
                first.append(t0)
                first.append(c0)
            try:
                return fn(*a, **k)
            finally:
                times[label] = times.get(label, 0.0) + time.perf_counter() - t0
                cpu[label] = cpu.get(label, 0.0) + time.process_time() - c0
                peak[label] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        return wrapper

    from gbnn_mission.cli import main
    for mod, attr, label in STAGES:
        m = importlib.import_module(mod)
        setattr(m, attr, timed(getattr(m, attr), label))
    with open(os.devnull, "w") as null:
        stdout, sys.stdout = sys.stdout, null
        try:
            rc = main(args)
        finally:
            sys.stdout = stdout
    end = time.perf_counter()
    if rc:
        raise SystemExit(f"gbnn-mission {' '.join(args)} exited {rc}")
    end_cpu = time.process_time()
    stages = [("start-up, imports, reading the survey", first[0] - T_PROCESS, first[1] - C_PROCESS, None)]
    stages += [(label, times[label], cpu[label], peak[label]) for _, _, label in STAGES if label in times]
    stages.append(("other (between the stages)", end - T_PROCESS - sum(s[1] for s in stages),
                   end_cpu - C_PROCESS - sum(s[2] for s in stages), None))
    return {"stages": stages, "total": end - T_PROCESS, "cpu": end_cpu - C_PROCESS, "in_main": end - t_start,
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def profile(args: list[str]) -> dict:
    out = subprocess.run([PY, __file__, "--child-profile", json.dumps(args)], capture_output=True,
                         text=True, cwd=REPO, timeout=600)
    if out.returncode:
        raise SystemExit(f"profile child failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def rows(sides, obstacles: int, repeat: int, with_profile: bool) -> list[tuple[str, str, str]]:
    import compileall
    compileall.compile_dir(str(Path(REPO) / "gbnn_mission"), quiet=1)
    out = []
    for side in sides:
        km = f"{side / 1000:g} km"
        with tempfile.TemporaryDirectory() as d:
            args = plan_args(Path(d), side, obstacles)
            runs = [run_once(args) for _ in range(repeat)]
            wall = statistics.median(r[0] for r in runs)
            mb = statistics.median(r[1] for r in runs)
            cpu = statistics.median(r[2] for r in runs)
            t_wall, t_mb = TARGETS.get(side, (None, None))
            target = f"<= {t_wall:g} s, <= {t_mb:g} MB" if t_wall else ""
            ok = "" if not t_wall else ("  (meets)" if wall <= t_wall and mb <= t_mb else "  (MISSES)")
            before = f"; before: {BEFORE[side]}" if side in BEFORE else ""
            out.append((f"plan {km} square at 2 m, {obstacles} obstacles, 4 formats + report",
                        f"{wall:.2f} s / {mb:.0f} MB{ok}", f"{target}{before}"))
            out.append((f"  CPU (user + system), median; the runs' wall times", f"{cpu:.2f} s",
                        ", ".join(f"{w:.2f} s" for w, _, _ in runs)))
            if with_profile:
                p = profile(args)
                out.append((f"  profile ({km}, one more run): wall / CPU", f"{p['total']:.2f} s / {p['cpu']:.2f} s",
                            f"peak {p['peak_mb']:.0f} MB"))
                for label, secs, cpu_s, mb_after in p["stages"]:
                    out.append((f"    {label}", f"{secs:.3f} s / {cpu_s:.3f} s",
                                "" if mb_after is None else f"peak so far {mb_after:.0f} MB"))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per side (median; default 3)")
    ap.add_argument("--sides", type=float, nargs="+", default=[2000.0, 4000.0], metavar="M",
                    help="square sides in metres (default 2000 4000)")
    ap.add_argument("--obstacles", type=int, default=40, help="rectangular obstacles (default 40)")
    ap.add_argument("--profile", action="store_true", help="per-stage breakdown (one more run per side)")
    ap.add_argument("--quick", action="store_true", help="the 2 km square only, one run")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--bathymetry", action="store_true",
                    help="each side without and with a million-cell depth raster, paired (issue 25)")
    ap.add_argument("--shoals", type=int, default=10, help="with --bathymetry: shoals in the raster (default 10)")
    ap.add_argument("--child-profile", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child_profile:
        print(json.dumps(child_profile(json.loads(a.child_profile))))
        return 0
    if a.quick:
        a.sides, a.repeat = [2000.0], 1
    if a.bathymetry:
        import compileall
        compileall.compile_dir(str(Path(REPO) / "gbnn_mission"), quiet=1)
        r = raster_rows(a.sides, a.obstacles, a.repeat, a.shoals)
    else:
        r = rows(a.sides, a.obstacles, a.repeat, a.profile)
    if a.json:
        print(json.dumps(r))
    else:
        for name, value, target in r:
            print(f"{name:60} {value:34} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
