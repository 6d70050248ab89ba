"""Benchmark: path quality on the grid maps (issue 10): steps, overlap, path length, diagonals, turns.

    python bench/grid_paths.py [--json FILE] [--repeat N]

Maps: ../shared/scenarios/grid/*.map (skipped with a note when absent) and
gbnn_mission/examples/*.map; a map whose text equals an earlier one's is listed once. Each is
planned with ``gbnn_mission.planner.plan(grid, start=<its S cell>, sweep=S)`` for each sweep the
planner offers ("lanes" and "paper"; a planner without the ``sweep`` keyword is run once,
labelled "current"), in the fast mode (the default).

Figures computed here from the cell path: path length in cells (an orthogonal move 1, a diagonal
sqrt 2), length per covered cell, diagonal moves and turns (heading changes; stays skipped); from
the result: steps, overlap rate, deadlocks, coverage; planning time = median of N runs.
Targets (issue 10, lanes sweep): length per cell <= 1.12 on paper-like-30 and blobs-100; overlap
no worse than the paper sweep's on each shared map.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

LPC_TARGET = 1.12
LPC_MAPS = ("paper-like-30.map", "blobs-100.map")


def maps() -> tuple[list[tuple[str, Path, bool]], list[str]]:
    """(name, path, shared?) of every map, duplicates by content dropped; and notes."""
    out, notes, seen = [], [], {}
    shared = C.SHARED / "grid"
    if not shared.is_dir():
        notes.append(f"{shared} is absent: shared grid maps skipped")
    for d, is_shared in ((shared, True), (C.EXAMPLES, False)):
        for p in sorted(d.glob("*.map")) if d.is_dir() else ():
            text = p.read_text()
            if text in seen:
                notes.append(f"{p.relative_to(p.parent.parent)} is the same map as {seen[text]}: listed once")
                continue
            seen[text] = str(p.relative_to(p.parent.parent))
            out.append((p.name, p, is_shared))
    return out, notes


def sweeps_available() -> list[str | None]:
    from gbnn_mission.planner import plan
    return ["lanes", "paper"] if "sweep" in inspect.signature(plan).parameters else [None]


def path_figures(path: np.ndarray) -> dict:
    p = np.asarray(path).reshape(-1, 2)
    d = np.diff(p, axis=0)
    d = d[np.any(d != 0, axis=1)]   # stays (BNN waits) have no length and no heading
    diag = np.all(d != 0, axis=1)
    length = float(np.count_nonzero(~diag) + math.sqrt(2) * np.count_nonzero(diag))
    turns = int(np.count_nonzero(np.any(d[1:] != d[:-1], axis=1))) if len(d) > 1 else 0
    return {"path_length_cells": length, "diagonal_moves": int(np.count_nonzero(diag)),
            "moves": int(len(d)), "turns": turns}


def row(name: str, path: Path, sweep, repeat: int) -> dict:
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    grid = GridMap.from_file(path)
    kw = {} if sweep is None else {"sweep": sweep}
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = plan(grid, start=grid.start, **kw)
        times.append(time.perf_counter() - t0)
    m = res.metrics()
    f = path_figures(res.path)
    # what the vehicle sails: the route (lanes: transits pulled taut), as plan-grid reports it
    from gbnn_mission.path.route import build_route
    route = build_route(res.path, res.kinds, res.free if sweep == "lanes" else None, overlaps=res.overlaps)
    f["cell_path_length"] = f["path_length_cells"]
    f["path_length_cells"] = route.length
    f["route_vertices"] = len(route.cells)
    out = {"map": name, "sweep": sweep or "current", "cells": grid.width * grid.height,
           "start": None if grid.start is None else list(grid.start),
           "coverage": m["coverage_rate"], "covered_cells": m["covered_cells"],
           "steps": m["total_steps"], "overlap_steps": m["overlap_steps"], "overlap_rate": m["overlap_rate"],
           "deadlocks": m["deadlocks"], **f,
           "length_per_cell": f["path_length_cells"] / m["covered_cells"] if m["covered_cells"] else 0.0,
           "seconds": statistics.median(times)}
    for k in ("path_length", "length_per_cell", "diagonal_moves", "turns"):
        if k in m:
            out[f"report_{k}"] = m[k]
    return out


def run(repeat: int) -> dict:
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    todo, notes = maps()
    sweeps = sweeps_available()
    for s in sweeps:   # load (or compile) the kernels before any clock starts
        plan(GridMap.from_file(C.EXAMPLES / "paper-like-30.map"), **({} if s is None else {"sweep": s}))
    rows = [dict(row(name, p, s, repeat), shared=shared) for name, p, shared in todo for s in sweeps]
    checks = []
    by = {(r["map"], r["sweep"]): r for r in rows}
    graded = "lanes" if "lanes" in sweeps else "current"
    for name in LPC_MAPS:
        r = by.get((name, graded))
        if r:
            checks.append({"what": f"{name}: length per cell ({graded})", "value": r["length_per_cell"],
                           "shown": f"{r['length_per_cell']:.3f} (target <= {LPC_TARGET})",
                           "pass": r["length_per_cell"] <= LPC_TARGET})
    if "lanes" in sweeps and "paper" in sweeps:
        for name, _, shared in todo:
            if shared:
                a, b = by[(name, "lanes")], by[(name, "paper")]
                checks.append({"what": f"{name}: overlap, lanes vs paper", "value": a["overlap_rate"],
                               "shown": f"{100 * a['overlap_rate']:.2f}% vs {100 * b['overlap_rate']:.2f}% "
                                        "(target: no worse)",
                               "pass": a["overlap_rate"] <= b["overlap_rate"] + 1e-12})
    return {"rows": rows, "checks": checks, "notes": notes, "sweeps": [s or "current" for s in sweeps]}


def fmt(res: dict) -> str:
    head = ("| map | sweep | cells | coverage | steps | overlap | sailed length (cells) | cell path "
            "| length / covered cell | vertices | diagonal moves | turns | deadlocks | time ms |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in res["rows"]:
        lines.append(f"| {r['map']} | {r['sweep']} | {r['cells']} | {100 * r['coverage']:.2f}% | {r['steps']} | "
                     f"{100 * r['overlap_rate']:.2f}% | {r['path_length_cells']:.1f} | "
                     f"{r['cell_path_length']:.1f} | {r['length_per_cell']:.3f} | {r['route_vertices']} | "
                     f"{r['diagonal_moves']} ({100 * r['diagonal_moves'] / max(r['moves'], 1):.0f}%) | "
                     f"{r['turns']} | {r['deadlocks']} | {1000 * r['seconds']:.1f} |")
    lines.append("")
    for c in res["checks"]:
        lines.append(f"{'PASS' if c['pass'] else 'FAIL'}  {c['what']}: {c['shown']}")
    mism = [f"{r['map']}/{r['sweep']}: {k[7:]} report {r[k]} vs {r[k[7:]]}" for r in res["rows"]
            for k in r if k.startswith("report_") and isinstance(r[k], (int, float))
            and abs(r[k] - r[k[7:]]) > 1e-6 * max(1.0, abs(r[k]))]
    if mism:
        lines.append("note: the planner's own figures differ from the ones computed here: " + "; ".join(mism))
    for n in res["notes"]:
        lines.append(f"note: {n}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per map and sweep (median time)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write every figure as JSON")
    args = ap.parse_args(argv)
    res = run(args.repeat)
    print(f"Grid paths (sweeps: {', '.join(res['sweeps'])}; fast mode)\n")
    print(fmt(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
