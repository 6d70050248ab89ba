"""Benchmark: GBNN against the BNN baseline on every grid map (the seed paper's Sec. 3.3).

    python bench/compare_bnn.py [--maps DIR] [--out DIR] [--repeat N]

Prints one table with Table 4's rows for both planners (coverage, total steps, overlapping steps,
overlapping rate, turns on escape paths, planning time) plus stays and deadlocks, and writes into
``--out`` (default bench/out/): per map a PNG with the two paths side by side (like the paper's
Figs. 6 and 8; BNN's stays drawn as dots sized by their count) and a bar chart like Fig. 9, and
``compare_bnn.json`` with the metrics and each deadlock's cell, stays and overlapping steps
(Table 3). Planning time is the median of N runs of the planner alone (no I/O, no drawing).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gbnn_mission.grid.gridmap import GridMap  # noqa: E402
from gbnn_mission.planner import bnn, gbnn  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MAPS = REPO.parent / "shared" / "scenarios" / "grid"
PLANNERS = {"gbnn": gbnn.plan_grid, "bnn": bnn.plan_grid}
PAPER = {"gbnn": (565, 64, 0.1133, 26, 136.19), "bnn": (665, 164, 0.2466, 35, 2894.92)}
STYLE = {"rule": ("tab:blue", "-"), "template": ("tab:green", "-"),
         "landscape": ("tab:red", "--"), "geodesic": ("tab:purple", ":")}


def run(grid: GridMap, algorithm: str, repeat: int):
    """Plan ``repeat`` times; returns the last result and the median planning time (s)."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = PLANNERS[algorithm](grid)
        times.append(time.perf_counter() - t0)
    return result, statistics.median(times)


def draw_path(ax, result, title: str) -> None:
    free = result.free
    h, w = free.shape
    ax.imshow(np.where(free, 1.0, 0.0), origin="lower", cmap="gray", vmin=0, vmax=1,
              extent=(-0.5, w - 0.5, -0.5, h - 0.5))
    p = result.path
    for i, kind in enumerate(result.kinds):
        colour, ls = STYLE[kind]
        ax.plot(p[i:i + 2, 0], p[i:i + 2, 1], color=colour, ls=ls, lw=1.2)
    stays = [d for d in result.deadlocks if d.stays]
    if stays:
        ax.scatter([d.cell[0] for d in stays], [d.cell[1] for d in stays], s=[8 + 2 * d.stays for d in stays],
                   color="tab:red", alpha=0.6, zorder=3, label="stays (dot area ~ count)")
        ax.legend(loc="lower left", fontsize=7)
    ax.plot(*p[0], "o", color="gold", mec="k", ms=7)
    ax.plot(*p[-1], "s", color="tab:orange", mec="k", ms=7)
    m = result.metrics()
    ax.set_title(f"{title}: {m['total_steps']} steps, {100 * m['overlap_rate']:.2f}% overlap, "
                 f"{m['stays']} stays", fontsize=9)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(-0.5, h - 0.5)
    ax.set_aspect("equal")


def draw_bars(ax, rows: dict) -> None:
    """Fig. 9: the indicators side by side (time in ms on its own axis)."""
    labels = ["total steps", "overlapping steps", "escape turns", "stays"]
    keys = ["total_steps", "overlap_steps", "escape_turns", "stays"]
    x = np.arange(len(labels) + 1)
    for j, (alg, colour) in enumerate((("bnn", "tab:red"), ("gbnn", "tab:blue"))):
        vals = [rows[alg][k] for k in keys]
        ax.bar(x[:-1] + (j - 0.5) * 0.38, vals, 0.38, color=colour, label=alg.upper())
    ax2 = ax.twinx()
    for j, (alg, colour) in enumerate((("bnn", "tab:red"), ("gbnn", "tab:blue"))):
        ax2.bar(x[-1] + (j - 0.5) * 0.38, 1000 * rows[alg]["seconds"], 0.38, color=colour, hatch="//")
    ax2.set_ylabel("planning time (ms, hatched)", fontsize=8)
    ax.set_xticks(x, labels + ["time"], rotation=20, fontsize=8)
    ax.legend(fontsize=8)
    ax.set_title("comparison (like Fig. 9)", fontsize=9)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=Path, default=DEFAULT_MAPS)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    ap.add_argument("--repeat", type=int, default=1, help="runs per planner and map (median time)")
    args = ap.parse_args(argv)
    if not args.maps.is_dir():
        args.maps = REPO / "gbnn_mission" / "examples"
    args.out.mkdir(parents=True, exist_ok=True)
    head = (f"{'map':20} {'alg':5} {'cover':>7} {'steps':>6} {'overlap':>7} {'rate':>7} {'esc.turns':>9} "
            f"{'stays':>6} {'deadl.':>6} {'geod.':>5} {'time ms':>9}")
    print(f"GBNN vs BNN on {args.maps}\n{head}")
    report = {}
    for path in sorted(args.maps.glob("*.map")):
        grid = GridMap.from_file(path)
        rows, results = {}, {}
        for alg in ("gbnn", "bnn"):
            results[alg], secs = run(grid, alg, args.repeat)
            m = results[alg].metrics()
            rows[alg] = {k: m[k] for k in ("coverage_rate", "total_steps", "overlap_steps", "overlap_rate",
                                           "escape_turns", "turns", "stays", "deadlocks", "escapes")}
            rows[alg]["seconds"] = secs
            rows[alg]["deadlock_table"] = [
                {"cell": list(d.cell), "stays": d.stays, "overlap_steps": d.overlap_steps,
                 "steps": d.steps, "turns": d.turns, "escape": d.kind} for d in results[alg].deadlocks]
            r = rows[alg]
            print(f"{path.name:20} {alg:5} {100 * r['coverage_rate']:6.2f}% {r['total_steps']:6d} "
                  f"{r['overlap_steps']:7d} {100 * r['overlap_rate']:6.2f}% {r['escape_turns']:9d} "
                  f"{r['stays']:6d} {r['deadlocks']:6d} {r['escapes']['geodesic']:5d} {1000 * secs:9.1f}")
        report[path.name] = rows
        fig, axes = plt.subplots(1, 3, figsize=(17, 5.5), gridspec_kw={"width_ratios": [1, 1, 0.9]})
        draw_path(axes[0], results["gbnn"], "GBNN")
        draw_path(axes[1], results["bnn"], "BNN")
        draw_bars(axes[2], rows)
        fig.suptitle(path.name, fontsize=10)
        fig.savefig(args.out / f"compare_bnn_{path.stem}.png", dpi=100, bbox_inches="tight")
        plt.close(fig)
    for alg, (steps, ov, rate, turns, secs) in PAPER.items():
        print(f"{'paper Table 4':20} {alg:5} {100.0:6.2f}% {steps:6d} {ov:7d} {100 * rate:6.2f}% {turns:9d} "
              f"{'':>6} {'':>6} {'':>5} {1000 * secs:9.0f}  (its own map, MATLAB)")
    (args.out / "compare_bnn.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"pictures and compare_bnn.json in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
