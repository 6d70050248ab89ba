"""Benchmark: the survey-grade sweep designs considered for issue 10, side by side.

Each design is the GBNN planner of the seed paper (landscape, Eq. 5, templates, deadlock escapes
over the 8 neighbours) with one more change than the row above it; the last is the "lanes"
sweep the package uses. All run in the faithful mode (the fast mode makes the same moves for
the two that ship, tests/planner/test_fast.py), and every lanes design's route has its transits
pulled taut (gbnn_mission/path/route.py), so the rows differ only by the sweep.

    paper          the paper's rule over the 8 neighbours (the ``paper`` sweep)
    4-neighbour    sweeping moves to the 4 lane-aligned neighbours only
    + lane ends    templates a and b also end a lane at covered water (not only at obstacles)
    + lanes first  Eq. 5 ranks moves along the lanes before moves across them
    + extension    a next lane reaching <= 5 cells beyond a lane end is sailed first and back
                   (the ``lanes`` sweep)

Figures: length per covered cell (the route), overlap, route vertices (waypoints), deadlocks,
for the grid maps, and length / floor and waypoints for the geo surveys at 4 m.
Run: ``.venv/bin/python bench/sweep_designs.py`` (about 3 minutes).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._common import EXAMPLES, SHARED  # noqa: E402
from gbnn_mission.geo.gridding import grid_survey  # noqa: E402
from gbnn_mission.geo.survey import Survey  # noqa: E402
from gbnn_mission.grid.gridmap import GridMap  # noqa: E402
from gbnn_mission.path.route import build_route  # noqa: E402
from gbnn_mission.pipeline import leg_check  # noqa: E402
from gbnn_mission.planner import rule  # noqa: E402
from gbnn_mission.planner.gbnn import GBNNPlanner  # noqa: E402
from gbnn_mission.grid.moves import NEIGHBOURS  # noqa: E402

DESIGNS = ("paper", "4-neighbour", "+ lane ends", "+ lanes first", "+ extension")


class Design(GBNNPlanner):
    """The faithful planner with the lanes sweep's changes switched on one by one."""

    def __init__(self, grid, *, level: int, **kw):
        self.level = level
        super().__init__(grid, sweep="paper" if level == 0 else "lanes", **kw)

    def _lane_end(self, c):
        return super()._lane_end(c) if self.level >= 2 else self.is_blocked(c)

    def _rule_move(self, pos, cands):
        if self.level >= 3:
            return super()._rule_move(pos, cands)
        best = rule.choose(((k, NEIGHBOURS[k], self.activity_at(c)) for k, c in cands),
                           self.heading, self.c, (self.advance, 0))
        return (pos[0] + NEIGHBOURS[best[0]][0], pos[1] + NEIGHBOURS[best[0]][1])

    def _extension_move(self, pos, passable, *, start):
        return super()._extension_move(pos, passable, start=start) if self.level >= 4 else None


def grid_cases():
    maps = sorted((SHARED / "grid").glob("*.map")) if (SHARED / "grid").is_dir() else []
    maps += [p for p in sorted(EXAMPLES.glob("*.map")) if p.name not in {m.name for m in maps}]
    return [(p.stem, GridMap.from_file(p), None) for p in maps]


def geo_cases():
    out = []
    geo = SHARED / "geo"
    files = []
    if geo.is_dir():
        files.append(("lake-bay", geo / "lake-bay.survey.geojson", [geo / "lake-bay.obstacles.geojson"], 2.0))
    files.append(("harbour", EXAMPLES / "harbour.survey.geojson", [EXAMPLES / "harbour.obstacles.geojson"], 1.0))
    files.append(("harbour.kml", EXAMPLES / "harbour.kml", [], 1.0))
    for name, s, obs, cl in files:
        g = grid_survey(Survey.from_file(s, obstacles=obs, clearance=cl), cell_size=4, lane_angle="auto")
        xs, ys = np.nonzero(g.navigable.T)
        out.append((name, GridMap(g.navigable, start=(int(xs[0]), int(ys[0]))), g))
    return out


def measure(gm: GridMap, level: int, sgrid):
    r = Design(gm, level=level).run()
    lanes = level > 0
    route = build_route(r.path, r.kinds, r.free if lanes else None, overlaps=r.overlaps,
                        leg_ok=leg_check(sgrid) if (lanes and sgrid is not None) else None,
                        see_through=~sgrid.navigable if (lanes and sgrid is not None) else None)
    return {"lpc": route.length / r.covered_cells, "overlap": r.metrics()["overlap_rate"],
            "vertices": len(route.cells), "deadlocks": len(r.deadlocks),
            "coverage": r.metrics()["coverage_rate"]}


def main() -> int:
    rows = []
    for name, gm, sgrid in grid_cases() + geo_cases():
        for level, design in enumerate(DESIGNS):
            m = measure(gm, level, sgrid)
            rows.append((name, design, m))
            print(f"{name:14s} {design:14s} length/cell {m['lpc']:.3f}  overlap {100 * m['overlap']:5.2f}%  "
                  f"waypoints {m['vertices']:5d}  deadlocks {m['deadlocks']:4d}  coverage {100 * m['coverage']:.1f}%",
                  flush=True)
    print()
    names = list(dict.fromkeys(n for n, _, _ in rows))
    print("| design | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for design in DESIGNS:
        cells = []
        for n in names:
            m = next(m for nn, d, m in rows if nn == n and d == design)
            cells.append(f"{m['lpc']:.3f} / {100 * m['overlap']:.1f}% / {m['vertices']}")
        print(f"| {design} | " + " | ".join(cells) + " |")
    print("\ncells: length per covered cell (route, in cell sizes; the floor is 1) / overlap / waypoints")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
