"""Benchmark: the planner's own time on the 2 km square at 2 m (issue 23's planning time).

    python bench/planner_time.py [--base REV] [--repeat N] [--runs K]

The survey of bench/swath.py's planning time (bench/_common.py ``survey_files(2000, 40)``, 2 m
cells: 1,002 x 998 cells, 974,677 navigable) is gridded once per child process, and
``gbnn_mission.pipeline.run_planner`` (the pipeline's one planner call, from plan_survey's start
cell) is timed on it: once to warm up, then ``--runs`` times. Children of this tree and of
``--base`` (checked out in a git worktree, its C kernels built there from its own sources)
alternate, ``--repeat`` each; the figure is the median of every timed run of a side, in wall time
and in the planning thread's CPU time (``time.thread_time``: less moved by a busy machine, whose
other processes take the cores in turn, though not by their share of the caches). Both sides
must make the same path (digest of path, move kinds and overlaps; tests/planner/test_path_digests.py
pins it).

Then, in one more child of this tree, where the planner's time goes: the same plans, with the
seconds the C loop (native/driver.c) spent in each kind of kernel call
(``FastGBNNPlanner.c_loop_seconds``), the rest being the planner's set-up, its result and Python,
and how its escapes past the work budget went (the moves bounds of their windows decided, and the
windows replayed after they did not).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

#: The planner before the speed-ups of docs/fast-mode.md "The 2 km survey's planner time".
BASE = "4f0da07"

CHILD = r"""
import hashlib, json, sys, time, tempfile
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import numpy as np
import _common as C
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Survey
from gbnn_mission.grid.gridmap import GridMap
import gbnn_mission.pipeline as P
runs, parts = int(sys.argv[2]), len(sys.argv) > 3
with tempfile.TemporaryDirectory() as d:
    s, o = C.survey_files(Path(d), 2000.0, 40)
    grid = grid_survey(Survey.from_file(s, obstacles=[o]), cell_size=2.0)
xs, ys = np.nonzero(grid.navigable.T)
start = (int(xs[0]), int(ys[0]))
gm = GridMap(grid.navigable, name=grid.survey.name)
r = P.run_planner(gm, start)   # warm: kernels loaded, first-touch pages
times = []
split, counts = {}, {}
if parts:   # the C loop's own clock per kernel (FastGBNNPlanner.c_loop_seconds)
    from gbnn_mission.planner.fast import FastGBNNPlanner
    real = FastGBNNPlanner.run
    labels = ("sweep", "DAG search", "escapes on bounds", "landscape replays", "escapes on the landscape")
    def counted(planner, *a, **k):
        out = real(planner, *a, **k)
        for label, v in zip(labels, planner.c_loop_seconds.tolist()):
            split[label] = split.get(label, 0.0) + v
        for name, v in zip(("capped moves on bounds", "capped windows replayed"),
                           planner.c_loop_seconds[5:7].tolist()):
            counts[name] = counts.get(name, 0.0) + v
        return out
    FastGBNNPlanner.run = counted
cpu = []
for _ in range(runs):
    t0, c0 = time.perf_counter(), time.thread_time()
    r = P.run_planner(gm, start)
    times.append(time.perf_counter() - t0)
    cpu.append(time.thread_time() - c0)
h = hashlib.sha256(np.ascontiguousarray(r.path, dtype=np.int64).tobytes())
h.update(np.ascontiguousarray(r.move_kind_codes, dtype=np.uint8).tobytes())
h.update(np.ascontiguousarray(r.move_overlaps, dtype=np.uint8).tobytes())
print(json.dumps({"times": times, "cpu": cpu, "digest": h.hexdigest()[:16], "steps": int(r.total_steps),
                  "deadlocks": len(r.deadlocks), "engine": r.params.get("engine"),
                  "split": {k: v / runs for k, v in split.items()},
                  "counts": {k: v / runs for k, v in counts.items()}}))
"""


def child(root: Path, runs: int, parts: bool = False) -> dict:
    out = subprocess.run([C.PY, "-c", CHILD, str(C.REPO / "bench"), str(runs), *(["parts"] if parts else [])],
                         cwd=root, capture_output=True, text=True, timeout=900,
                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    if out.returncode:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def timing(base: str, repeat: int, runs: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        wt = Path(d) / "base"
        subprocess.run(["git", "-C", str(C.REPO), "worktree", "add", "--detach", str(wt), base],
                       check=True, capture_output=True)
        try:
            C.build_kernels(wt)
            sides = {"before": wt, "now": C.REPO}
            got = {k: [] for k in sides}
            for _ in range(repeat):
                for k, root in sides.items():
                    got[k].append(child(root, runs))
        finally:
            subprocess.run(["git", "-C", str(C.REPO), "worktree", "remove", "--force", str(wt)],
                           capture_output=True)
    split = child(C.REPO, runs, parts=True)
    med = {k: float(np.median([t for g in v for t in g["times"]])) for k, v in got.items()}
    cpu = {k: float(np.median([t for g in v for t in g["cpu"]])) for k, v in got.items()}
    digests = {k: {g["digest"] for g in v} for k, v in got.items()}
    return {"base": base, "repeat": repeat, "runs": runs, "before_s": med["before"], "now_s": med["now"],
            "before_cpu_s": cpu["before"], "now_cpu_s": cpu["now"],
            "same_path": digests["before"] == digests["now"] and len(digests["now"]) == 1,
            "engines": sorted({g["engine"] for v in got.values() for g in v}),
            "steps": got["now"][0]["steps"], "deadlocks": got["now"][0]["deadlocks"], "split": split,
            "runs_s": {k: [t for g in v for t in g["times"]] for k, v in got.items()}}


def fmt(t: dict) -> str:
    sp = t["split"]
    total = float(np.mean(sp["times"]))
    parts = sorted(sp["split"].items(), key=lambda kv: -kv[1])
    rest = total - sum(v for _, v in parts)
    lines = [f"Planner time, 2 km square at 2 m (run_planner, {t['steps']:,} moves, {t['deadlocks']} deadlocks; "
             f"warmed, median of {t['repeat']} x {t['runs']} runs, alternate processes, engine "
             f"{'/'.join(t['engines'])}): before ({t['base']}) {t['before_s']:.3f} s, now {t['now_s']:.3f} s, "
             f"ratio {t['now_s'] / t['before_s']:.2f} (the planner thread's CPU time {t['before_cpu_s']:.3f} s -> "
             f"{t['now_cpu_s']:.3f} s, ratio {t['now_cpu_s'] / t['before_cpu_s']:.2f}); "
             + ("the same path" if t["same_path"] else "THE PATH DIFFERS"),
             f"Where it goes (this tree, the C loop's clock, mean of {t['runs']} runs, {total:.3f} s in all): "
             + ", ".join(f"{k} {v:.3f} s" for k, v in parts) + f", the rest (Python, set-up, result) {rest:.3f} s"]
    counts = sp.get("counts") or {}
    if counts:  # (the C loop of native/driver.c since capped windows go on bounds)
        lines.append("Escapes past the work budget (capped windows): "
                     f"{counts.get('capped moves on bounds', 0):.0f} moves decided by bounds of their windows, "
                     f"{counts.get('capped windows replayed', 0):.0f} windows replayed after the bounds did not decide")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=BASE, help=f"the revision to compare with (default {BASE})")
    ap.add_argument("--repeat", type=int, default=5, help="child processes per side")
    ap.add_argument("--runs", type=int, default=3, help="timed plans per child")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    t = timing(args.base, args.repeat, args.runs)
    print(fmt(t))
    if args.json:
        print(json.dumps(t))
    return 0 if t["same_path"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
