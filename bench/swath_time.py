"""Benchmark: the edge stage's three swaths of the 2 km survey, each way of making them, paired.

    python bench/swath_time.py [--repeat N]

The 2 km square at 2 m with 40 obstacles (bench/_common.py ``survey_files``) is planned once;
the three tracks whose water left unswept the plan computes are kept: the route through the cell
centres (path/swath.py ``complete_edges`` step 1: how far each lane end runs on), the track after
the lane ends (the water the passes are for) and the exported track (the report's swept share,
``pipeline.measure_swept``). Each is then timed, ``--repeat`` times (median, all in one process,
the ways alternating so that the machine's load falls on each alike), by each way
``path/swath_long.py`` has of making it:

- ``strips``: the water cut in strips across the lanes, each strip's water less the union of the
  buffers of the lines within reach of it, on two threads (``unswept(..., in_strips=True)``);
- ``union``: the union of the pieces' buffers (in two halves on two threads) off the water, the
  route's way before the strips;
- ``take-off``: each piece's buffer off the water its predecessors left (two halves on two
  threads: ``unswept`` by default).

Every way's water left is checked against the others' (the same area to 1e-5 m2). The strips are
for a track whose lanes run along the grid's v axis: not the exported track, in projected metres.
The ways kept are the quickest of each row: strips for the route, take-off for the others.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402


def tracks() -> list[tuple[str, np.ndarray, object, float]]:
    """(name, track, water, spacing) of the three swaths of one 2 km plan, as the plan made them."""
    import gbnn_mission.path.swath as S
    import gbnn_mission.pipeline as P
    from gbnn_mission.geo.survey import Survey
    got = []
    orig = S.unswept

    def keep(track, water, spacing, *, swept=None, in_strips=False):
        got.append((np.array(track, float), water if swept is None else shapely.difference(water, swept), spacing))
        return orig(track, water, spacing, swept=swept, in_strips=in_strips)
    S.unswept = P.unswept = keep
    try:
        with tempfile.TemporaryDirectory() as d:
            s, o = C.survey_files(Path(d), 2000.0, 40)
            P.plan_survey(Survey.from_file(s, obstacles=[o]), cell_size=2.0)
    finally:
        S.unswept = P.unswept = orig
    names = ("the route (grid metres)", "after the lane ends (grid metres)", "the exported track (projected metres)")
    return [(n, *g) for n, g in zip(names, got)]


def union_way(track, water, spacing):
    """The route's way before the strips: the union of the runs' buffers, in two halves on two
    threads, off the water."""
    from gbnn_mission.geo.gridding import Beside
    from gbnn_mission.path.swath import ROUNDING_M, SWATH_CHUNK
    from gbnn_mission.path.swath_long import distinct_runs
    lines = distinct_runs(track, SWATH_CHUNK)
    r = spacing / 2 + ROUNDING_M
    nv = np.cumsum(shapely.get_num_coordinates(lines))
    half = int(np.searchsorted(nv, nv[-1] / 2))

    def union(ps):
        return shapely.union_all(shapely.buffer(ps, r, quad_segs=8))
    other = Beside(union, lines[half:])
    return shapely.difference(shapely.difference(water, union(lines[:half])), other.result())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args(argv)
    from gbnn_mission.path.swath import unswept
    ways = {"strips": lambda t, w, s: unswept(t, w, s, in_strips=True),
            "union": union_way,
            "take-off": lambda t, w, s: unswept(t, w, s)}
    print("| track | vertices | " + " | ".join(f"{k} (ms)" for k in ways) + " | water left (m2) |")
    print("|---|---|" + "---|" * len(ways) + "---|")
    for name, track, water, spacing in tracks():
        use = {k: f for k, f in ways.items() if k != "strips" or "grid" in name}   # lanes along v
        times = {k: [] for k in use}
        areas = {}
        for _ in range(args.repeat):
            for k, f in use.items():
                t0 = time.perf_counter()
                left = f(track, water, spacing)
                times[k].append(time.perf_counter() - t0)
                areas[k] = left.area
        if max(areas.values()) - min(areas.values()) > 1e-5:
            raise SystemExit(f"{name}: the ways leave different water: {areas}")
        med = {k: 1000 * float(np.median(v)) for k, v in times.items()}
        print(f"| {name} | {len(track)} | " + " | ".join(f"{med[k]:.1f}" if k in med else "-" for k in ways)
              + f" | {areas['take-off']:.4f} |")
    print(f"\n(medians of {args.repeat}, the ways alternating in one process)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
