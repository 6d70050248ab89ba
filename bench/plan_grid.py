"""Benchmark: GBNN on every shared grid map (steps, overlap, turns, deadlocks, planning time).

    python bench/plan_grid.py [--repeat N] [--maps DIR] [--mode MODE]

Planning time is the median of N runs (planner only, no I/O). The paper's figures (Table 4, its
own 30x30 map) are printed for reference: 565 steps, 11.33% overlap, 136.19 s in MATLAB.
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import time
from pathlib import Path

from gbnn_mission.grid.gridmap import GridMap

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MAPS = REPO.parent / "shared" / "scenarios" / "grid"


def planner_for(mode: str):
    """The plan function for a mode ("faithful" always; "fast" when the package has it)."""
    if mode == "faithful":
        from gbnn_mission.planner.gbnn import plan_grid
        return plan_grid
    import gbnn_mission.planner as planner_pkg
    plan = getattr(planner_pkg, "plan", None)
    if plan is None:
        raise SystemExit(f"mode {mode!r}: this version has no gbnn_mission.planner.plan")
    if "mode" in inspect.signature(plan).parameters:
        return lambda g: plan(g, mode=mode)
    return plan


def rows(maps_dir: Path, repeat: int, mode: str):
    plan = planner_for(mode)
    for path in sorted(maps_dir.glob("*.map")):
        grid = GridMap.from_file(path)
        times, result = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            result = plan(grid)
            times.append(time.perf_counter() - t0)
        m = result.metrics()
        yield {
            "map": path.name, "cells": grid.width * grid.height, "coverage": m["coverage_rate"],
            "steps": m["total_steps"], "overlap": m["overlap_steps"], "overlap_rate": m["overlap_rate"],
            "turns": m["turns"], "deadlocks": m["deadlocks"], "seconds": statistics.median(times),
        }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--maps", type=Path, default=DEFAULT_MAPS)
    ap.add_argument("--mode", default="faithful", help="faithful (default) or fast")
    args = ap.parse_args(argv)
    if not args.maps.is_dir():
        args.maps = REPO / "gbnn_mission" / "examples"
    print(f"GBNN ({args.mode}) on {args.maps}")
    print(f"{'map':22} {'cells':>6} {'cover':>7} {'steps':>6} {'overlap':>8} {'rate':>7} {'turns':>6} "
          f"{'deadl.':>6} {'time ms':>8}")
    for r in rows(args.maps, args.repeat, args.mode):
        print(f"{r['map']:22} {r['cells']:6d} {100 * r['coverage']:6.2f}% {r['steps']:6d} {r['overlap']:8d} "
              f"{100 * r['overlap_rate']:6.2f}% {r['turns']:6d} {r['deadlocks']:6d} {1000 * r['seconds']:8.1f}")
    print("paper (Table 4, its own 30x30 map): 565 steps, 64 overlapping, 11.33%, 136.19 s (MATLAB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
