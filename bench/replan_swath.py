"""Benchmark: a replan's remainder judged by its cells or by the water not yet swept (issue 23).

    python bench/replan_swath.py [--repeat N] [--cell M]

The bundled harbour (gbnn_mission/examples) gridded as ``serve`` grids it, a 15 x 10 m obstacle
with a 2 m clearance posted in its middle (through the service's own obstacle map, as the API
does), and the rest of the survey replanned from its south-west corner with nothing covered yet,
two ways:

- cells: ``replan`` without ``swept_m`` (what ``serve`` did before): the covered cells' water
  counts as swept, and the edge stage finishes the water of the free cells only;
- water: as ``serve`` replans now (service/handover.py ``_plan_rest``): ``swept_m`` the water the
  tracks swept (none here) and ``edge_water`` every cell not another vehicle's nor a sonar
  contact's, the cells the obstacle blocks included (the stage keeps its legs ArduSub's sideways
  error, ``CROSS_TRACK_M``, off the grown obstacles).

For each: the planning time (median of N after a warm-up, alternating), the track's points and
length, the mission items, and the swept share of the navigable water (the track grown by half the
spacing against the survey minus every grown obstacle), beside a replan with no obstacle at all.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import shapely  # noqa: E402

from gbnn_mission.mission.duration import CROSS_TRACK_M  # noqa: E402
from gbnn_mission.path.swath import swept_share, water_m  # noqa: E402
from gbnn_mission.replan.remainder import replan  # noqa: E402
from gbnn_mission.service.config import ServiceConfig  # noqa: E402
from gbnn_mission.service.runner import Service  # noqa: E402

EXAMPLES = REPO / "gbnn_mission" / "examples"


def service(folder: Path, cell: float) -> Service:
    return Service(ServiceConfig.from_dict({
        "survey": {"file": str(EXAMPLES / "harbour.survey.geojson"),
                   "obstacles": [str(EXAMPLES / "harbour.obstacles.geojson")], "cell_size_m": cell},
        "mission": {"depth_m": 2.0}, "vehicle": {"connect": "tcp://127.0.0.1:1"},
        "service": {"state_dir": str(folder), "port": 0}}))


def obstacle(s: Service) -> str:
    g = s.grid
    h, w = g.navigable.shape
    lon, lat = g.cell_to_lonlat([[w // 2, h // 2]])[0]
    dn, de = 5.0 / 111_320.0, 7.5 / (111_320.0 * np.cos(np.radians(lat)))
    ring = [[lon - de, lat - dn], [lon + de, lat - dn], [lon + de, lat + dn], [lon - de, lat + dn], [lon - de, lat - dn]]
    return json.dumps({"type": "Feature", "properties": {"id": "boat", "buffer_m": 2.0},
                       "geometry": {"type": "Polygon", "coordinates": [ring]}})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cell", type=float, default=4.0)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="replan-swath-"))
    try:
        s = service(folder, args.cell)
        g = s.grid
        lon0, lat0 = g.cell_to_lonlat([[2, 2]])[0]
        none = np.zeros_like(g.navigable)

        def run(free, hazards, **kw):
            return replan(g, free, none, lon0, lat0, options=s.options, home_latlon=(lat0, lon0),
                          hazards_m=hazards, **kw)

        ways = {"cells": {}, "water": {"swept_m": shapely.Polygon(), "edge_water": g.navigable.copy(),
                                       "keep_off_m": CROSS_TRACK_M}}
        clear = run(s.free(), s._hazards())
        s.add_obstacles(obstacle(s), source="api")
        free, hazards = s.free(), s._hazards()
        water = water_m(g, hazards=hazards)
        times = {k: [] for k in ways}
        out = {}
        for k, kw in ways.items():
            out[k] = run(free, hazards, **kw)  # warm-up
        for _ in range(args.repeat):
            for k, kw in ways.items():
                t = time.perf_counter()
                out[k] = run(free, hazards, **kw)
                times[k].append(time.perf_counter() - t)

        def row(name, r, secs):
            pts = g.cell_to_metres(np.asarray(r.track, float))
            length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
            items = sum(len(m.items) for m in r.missions)
            share = swept_share(pts, water if name != "no obstacle" else water_m(g), g.cell_size)
            t = "-" if secs is None else f"{secs:.3f} s"
            print(f"{name:14s} {t:>9s} {len(pts):7d} {length:10.0f} {items:6d} {share:8.4f}")

        print(f"harbour at {args.cell:g} m cells, a 15 x 10 m obstacle (2 m clearance) in its middle, replanned "
              f"from the south-west corner (planning: median of {args.repeat}, warmed, alternating)")
        print(f"{'remainder by':14s} {'planning':>9s} {'points':>7s} {'length m':>10s} {'items':>6s} {'swept':>8s}")
        for k in ways:
            row(k, out[k], statistics.median(times[k]))
        row("no obstacle", clear, None)
        s._pool.shutdown()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
