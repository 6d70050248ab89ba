"""``gbnn-mission plan-grid MAP``: plan complete coverage of a grid map with GBNN (or BNN)."""

from __future__ import annotations

import argparse
import sys

from gbnn_mission.cli.common import cell_arg, write_json
from gbnn_mission.cli.progress import plan_progress
from gbnn_mission.errors import ParameterError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.path.metrics import path_metrics
from gbnn_mission.path.route import build_route
from gbnn_mission.planner import ENGINES, MODES, NUMPY_CELLS, make_planner
from gbnn_mission.planner.base import SWEEPS
from gbnn_mission.planner.params import GBNNParams


def register(sub) -> None:
    p = sub.add_parser("plan-grid", help="plan coverage of a grid map (.map text format)",
                       description="Plan complete coverage of a grid map with the GBNN planner "
                                   "(or the BNN baseline, --algorithm bnn).")
    p.add_argument("map", help="grid map file ('.' free, '#' obstacle, 'S' start; first row on top)")
    p.add_argument("--start", type=cell_arg, help="start cell X,Y (default: the map's S)")
    p.add_argument("--report", metavar="FILE.json", help="write the JSON report here")
    p.add_argument("--png", metavar="FILE.png", help="draw the map and the path")
    p.add_argument("--activity-png", metavar="FILE.png", help="draw the activity landscape")
    p.add_argument("--activity-step", type=int, metavar="N",
                   help="draw the landscape after N moves instead of at the end")
    p.add_argument("--no-templates", action="store_true", help="do not use the Fig. 3 templates")
    p.add_argument("--algorithm", choices=("gbnn", "bnn"), default="gbnn",
                   help="gbnn (the paper's planner, default) or bnn (Yang & Luo's 2004 shunting "
                        "network, the paper's Sec. 3.3 baseline: it waits at deadlocks)")
    d = GBNNParams()
    p.add_argument("--beta", type=float, default=d.beta, help=f"gain of g, Eq. 2 (default {d.beta})")
    p.add_argument("--alpha", type=float, default=d.alpha, help=f"weight decay, Eq. 3 (default {d.alpha})")
    p.add_argument("--E", dest="E", type=float, default=d.E, help=f"external input, Eq. 4 (default {d.E})")
    p.add_argument("--c", dest="c", type=float, default=d.c, help=f"turn weight, Eq. 5 (default {d.c})")
    p.add_argument("--sweep", choices=SWEEPS, default="paper",
                   help="paper (default here): the paper's 8-neighbour rule; lanes: survey-grade "
                        "lanes, transits pulled taut (the default of plan and serve)")
    p.add_argument("--mode", choices=MODES, default="fast",
                   help="GBNN mode: fast (default; the same moves, see docs/fast-mode.md) or faithful "
                        "(one full network update per move, as in the paper)")
    p.add_argument("--engine", choices=ENGINES, default="auto",
                   help=f"how the fast mode runs: c (compiled kernels, built at install), numba (the "
                        f"same kernels compiled by numba), numpy, or auto (default: c when built; else "
                        f"numpy up to {NUMPY_CELLS} cells, where loading numba costs more than the plan)")
    p.add_argument("--json", action="store_true", help="print the report (without the path) as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = GBNNParams(beta=args.beta, alpha=args.alpha, E=args.E, c=args.c)
    grid = GridMap.from_file(args.map)
    if args.start is not None:
        grid = grid.with_start(args.start)
    if args.activity_step is not None and args.activity_step < 0:
        raise ParameterError(f"--activity-step {args.activity_step} must be >= 0")
    if args.algorithm == "bnn":  # --beta/--alpha are GBNN's; E and c are shared
        from gbnn_mission.planner.bnn import BNNParams, BNNPlanner
        if args.engine == "numba":
            raise ParameterError("--engine numba is GBNN's only; BNN runs on c or numpy (or auto)")
        planner = BNNPlanner(grid, params=BNNParams(E=args.E, c=args.c),
                             use_templates=not args.no_templates, sweep=args.sweep, engine=args.engine)
    else:
        planner = make_planner(grid, mode=args.mode, params=params, use_templates=not args.no_templates,
                               sweep=args.sweep, engine=args.engine)
    with plan_progress(grid.width * grid.height, quiet=args.quiet or args.json) as progress:
        result = planner.run(snapshot_step=args.activity_step, progress=progress)
    if args.activity_png and result.activity is None and hasattr(planner, "landscape_at"):
        # the fast mode keeps no landscape: it replays it on demand
        result = planner.result(snapshot=(result.total_steps, planner.landscape_at()))
    route = build_route(result.path, result.move_kind_codes, result.free if args.sweep == "lanes" else None,
                        overlaps=result.move_overlaps)
    metrics = path_metrics(result, route)
    report = None
    if args.report or args.json:
        report = {"map": grid.name, "width": grid.width, "height": grid.height,
                  "start": list(result.path[0].tolist()), "sweep": args.sweep, **result.to_report(),
                  **metrics, "route": route.cells.tolist()}
    if args.report:
        write_json(args.report, report)
    if args.png or args.activity_png:
        from gbnn_mission.report import (
            gridplot,  # matplotlib only when a picture is asked for
        )
        if args.png:
            gridplot.plot_path(result, args.png, title=grid.name)
        if args.activity_png:
            gridplot.plot_activity(result, args.activity_png, title=grid.name)
    m = result.metrics()
    if args.json:
        import json
        brief = {k: v for k, v in report.items() if k not in ("path", "move_kinds", "unreachable", "route")}
        json.dump(brief, sys.stdout, indent=1)
        print()
    else:
        print(f"{grid.name}: {m['covered_cells']}/{m['reachable_cells']} cells covered "
              f"({100 * m['coverage_rate']:.2f}%), {m['total_steps']} steps, "
              f"{m['overlap_steps']} overlapping ({100 * m['overlap_rate']:.2f}%), "
              f"path {metrics['path_length']:.1f} cells ({metrics['length_per_cell']:.3f} per cell), "
              f"{metrics['route_turns']} turns, "
              f"{m['deadlocks']} deadlocks, {m['stays']} stays, {m['unreachable_cells']} unreachable, "
              f"{1000 * m['planning_seconds']:.1f} ms"
              + (f" (+ {1000 * m['kernel_load_seconds']:.0f} ms loading the kernels)"
                 if m["kernel_load_seconds"] >= 0.0005 else ""))
    return 0
