"""Benchmark: planning time of the two sweeps on a million cells, in one process, interleaved.

The 2 km square at 2 m of bench/scale.py (974,677 navigable cells, 40 obstacles), planned with
the fast mode in the paper's sweep and in the lanes sweep, alternately (so a busy machine slows
both alike), ``--repeat`` times each; prints the medians of the planner alone and of the route
(transits pulled taut), and the ratio lanes / paper (issue 10's target: <= 1.5).
Run: ``.venv/bin/python bench/sweep_time.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._common import survey_files  # noqa: E402
from gbnn_mission.geo.gridding import grid_survey  # noqa: E402
from gbnn_mission.geo.survey import Survey  # noqa: E402
from gbnn_mission.grid.gridmap import GridMap  # noqa: E402
from gbnn_mission.pipeline import make_route  # noqa: E402
from gbnn_mission.planner import plan  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        s, o = survey_files(Path(tmp), 2000, 40)
        g = grid_survey(Survey.from_file(s, obstacles=[o]), cell_size=2)
    gm = GridMap(g.navigable)
    xs, ys = np.nonzero(g.navigable.T)
    start = (int(xs[0]), int(ys[0]))
    for sweep in ("paper", "lanes"):  # load the compiled kernels before timing
        plan(GridMap(np.ones((6, 6), bool)), start=(0, 0), sweep=sweep)
    times = {"paper": [], "lanes": []}
    route_t = {"paper": [], "lanes": []}
    for _ in range(args.repeat):
        for sweep in ("paper", "lanes"):
            r = plan(gm, start=start, sweep=sweep)
            t0 = time.perf_counter()
            make_route(g, r, sweep)
            route_t[sweep].append(time.perf_counter() - t0)
            times[sweep].append(r.planning_seconds)
    med = {k: statistics.median(v) for k, v in times.items()}
    rmed = {k: statistics.median(v) for k, v in route_t.items()}
    print(f"2 km square at 2 m, {int(g.navigable.sum()):,} navigable cells, median of {args.repeat}:")
    for k in ("paper", "lanes"):
        print(f"  {k:5s}: planner {med[k]:.2f} s (runs {', '.join(f'{t:.2f}' for t in times[k])}), "
              f"route {rmed[k]:.2f} s")
    print(f"  planner lanes / paper = {med['lanes'] / med['paper']:.2f} (target <= 1.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
