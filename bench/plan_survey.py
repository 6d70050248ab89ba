"""Benchmark: the whole ``gbnn-mission plan`` command on 2 km and 4 km squares at 2 m cells.

    python bench/plan_survey.py [--repeat N] [--sides 2000 4000] [--obstacles K] [--profile] [--json]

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
    ap.add_argument("--child-profile", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child_profile:
        print(json.dumps(child_profile(json.loads(a.child_profile))))
        return 0
    if a.quick:
        a.sides, a.repeat = [2000.0], 1
    r = rows(a.sides, a.obstacles, a.repeat, a.profile)
    if a.json:
        print(json.dumps(r))
    else:
        for name, value, target in r:
            print(f"{name:60} {value:34} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
