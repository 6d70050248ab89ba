"""Benchmark: a fleet's re-division after a dropout, from the detection to every remaining
vehicle's new mission verified (issue 14's target: <= 2 s, mock at speed-up 10).

    python bench/fleet_serve.py [--speedup K] [--repeat N] [--vehicles N] [--quick]

For each survey, ``--vehicles`` mock ArduSubs (speed-up 10 by default, each on its own
127.0.0.1 port) are launched from the same dock; the fleet service divides the survey and
starts them. Once a fifth of the survey is covered one mock is stopped (its link goes silent);
the service notices (``fleet.silent_s`` without a HEARTBEAT), holds the others, divides every
cell left among them and hands each its new mission. The figures are the service's own record of
that division (``Service.divisions``), seconds from the detection:

- held: every remaining vehicle stopped in POSHOLD (simulated braking: ~0.2 s at speed-up 10);
- planned: the division planned (``fleet.divide``: parts, GBNN in each, balance, separation);
- verified: the last remaining vehicle's full upload matched on read-back: the target's figure.

Also: the cells left to divide, those no new plan sweeps (must be 0: coverage stays 100% of the
reachable cells), cells two plans sweep (must be 0), and the time from the kill to the detection
(``silent_s`` plus up to one heartbeat period). Medians of N runs (the machine is shared: noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from gbnn_mission.geo.gridding import grid_survey  # noqa: E402
from gbnn_mission.geo.survey import Survey  # noqa: E402
from gbnn_mission.service.config import ServiceConfig  # noqa: E402
from gbnn_mission.service.runner import Service  # noqa: E402
from sitl.mock_vehicle import MockVehicle  # noqa: E402

EXAMPLES = REPO / "gbnn_mission" / "examples"
TARGET_S = 2.0
SILENT_S = 1.0


def box_survey(folder: Path, lat0: float, lon0: float, east_m: float, north_m: float) -> Path:
    dlat = north_m / 111_320.0
    dlon = east_m / (111_320.0 * math.cos(math.radians(lat0)))
    ring = [[lon0, lat0], [lon0 + dlon, lat0], [lon0 + dlon, lat0 + dlat], [lon0, lat0 + dlat], [lon0, lat0]]
    f = folder / "box.geojson"
    f.write_text(json.dumps({"type": "Feature", "properties": {"name": "box"},
                             "geometry": {"type": "Polygon", "coordinates": [ring]}}))
    return f


def run_once(survey: Path, obstacles: list[Path], cell: float, n: int, speedup: float, folder: Path) -> dict:
    grid = grid_survey(Survey.from_file(survey, obstacles=obstacles, clearance=2.0), cell_size=cell)
    xs, ys = grid.navigable.T.nonzero()
    lon, lat = grid.cell_to_lonlat([(xs[0], ys[0])])[0]  # the dock: the first navigable cell
    mocks = [MockVehicle(home=(float(lat), float(lon), 0.0), speedup=speedup).start() for _ in range(n)]
    svc = None
    try:
        cfg = ServiceConfig.from_dict({
            "survey": {"file": str(survey), "obstacles": [str(o) for o in obstacles], "cell_size_m": cell,
                       "clearance_m": 2.0},
            # a vehicle done surfaces, out of the others' way (one that loiters at depth at its
            # last waypoint for ever may leave no launch order keeping the default separation)
            "mission": {"depth_m": 2.0, "speed_m_s": 1.0, "end": "surface"},
            "vehicle": [{"connect": m.url, "heartbeat_hz": max(2.0, speedup / 2)} for m in mocks],
            "fleet": {"silent_s": SILENT_S},
            "service": {"state_dir": str(folder / "state"), "port": 0, "sonar": False}})
        svc = Service(cfg)
        t0 = time.monotonic()
        svc.start()
        first = time.monotonic() - t0
        end = time.monotonic() + 600
        while svc.status()["coverage_rate"] < 0.2:
            if time.monotonic() > end:
                raise SystemExit(f"{survey.name}: a fifth not covered within 600 s ({svc.last_error})")
            time.sleep(0.1)
        victim = max(range(n), key=lambda k: svc.shares()[svc.vehicles[k].name])  # the most left to do
        killed = time.monotonic()
        mocks[victim].stop()
        end = time.monotonic() + 60
        while not [d for d in svc.divisions if "dropped out" in d["reason"] and "all_verified_s" in d]:
            if time.monotonic() > end:
                raise SystemExit(f"{survey.name}: no re-division within 60 s ({svc.last_error})")
            time.sleep(0.02)
        d = next(d for d in svc.divisions if "dropped out" in d["reason"])
        detected = next(e for e in svc.store.events(1000) if e["kind"] == "dropout")
        return {"cells": int(grid.navigable.sum()), "first_s": first, "held": d["held_s"],
                "planned": d["planned_s"], "verified": d["all_verified_s"], "left": d["cells"],
                "unswept": d["unswept"], "twice": d["swept_twice"],
                "detect": detected["t"] - (time.time() - (time.monotonic() - killed))}
    finally:
        if svc is not None:
            svc.stop()
        for m in mocks:
            m.stop()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--vehicles", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="the box only")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp())
    cases = [("box 200 m x 120 m, 5 m cells", box_survey(tmp, -42.8781, 147.3322, 200.0, 120.0), [], 5.0)]
    if not args.quick:
        cases.append(("bundled harbour, 10 m cells", EXAMPLES / "harbour.survey.geojson",
                      [EXAMPLES / "harbour.obstacles.geojson"], 10.0))
    print(f"fleet re-division after a dropout: {args.vehicles} mocks at speed-up {args.speedup:g} from one dock, "
          f"one stopped at 20% coverage; median of {args.repeat}; seconds from the detection "
          f"(target: verified <= {TARGET_S:g} s)")
    print(f"{'survey':30} {'cells':>6} {'start':>6} {'detect':>7} {'held':>6} {'planned':>8} {'verified':>9} "
          f"{'target':>7} {'left':>6} {'unswept':>8} {'twice':>6}")
    worst = 0.0
    for name, survey, obstacles, cell in cases:
        rows = []
        for k in range(args.repeat):
            with tempfile.TemporaryDirectory() as folder:
                rows.append(run_once(survey, obstacles, cell, args.vehicles, args.speedup, Path(folder)))
        med = {key: statistics.median(r[key] for r in rows) for key in rows[0]}
        worst = max(worst, med["verified"])
        ok = "met" if med["verified"] <= TARGET_S else "MISSED"
        print(f"{name:30} {int(med['cells']):6d} {med['first_s']:5.1f}s {med['detect']:6.2f}s {med['held']:5.2f}s "
              f"{med['planned']:7.2f}s {med['verified']:8.2f}s {ok:>7} {int(med['left']):6d} "
              f"{max(r['unswept'] for r in rows):8d} {max(r['twice'] for r in rows):6d}", flush=True)
        print(f"{'':30} runs: verified " + ", ".join(f"{r['verified']:.2f}" for r in rows) + " s", flush=True)
    print(f"re-division verified on every remaining vehicle: {worst:.2f} s (median) vs target {TARGET_S:g} s")
    return 0 if worst <= TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
