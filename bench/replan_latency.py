"""Benchmark: replan latency, from an obstacle posted to the new mission verified on the mock.

    python bench/replan_latency.py [--speedup K] [--repeat N] [--quick]

Two surveys: the bundled harbour (Hobart) at 4 m cells, and a 2 km square at 4 m cells
(500 x 500 cells). For each, the service plans and starts the survey on the mock ArduSub, then
N times posts a 10 m obstacle 15 m ahead of the vehicle and times the hand-over: hold (POSHOLD
until stopped), replan from there, upload, read-back verification, set-current and AUTO.
The hold is simulated time (stopping from 1 m/s takes about 2 s simulated, /speed-up in wall
time); planning and upload are real wall time.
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

from gbnn_mission.service.config import ServiceConfig  # noqa: E402
from gbnn_mission.service.runner import Service  # noqa: E402
from sitl.mock_vehicle import MockVehicle  # noqa: E402

EXAMPLES = REPO / "gbnn_mission" / "examples"


def square_survey(folder: Path, lat0: float, lon0: float, side_m: float) -> Path:
    dlat = side_m / 111_320.0
    dlon = side_m / (111_320.0 * math.cos(math.radians(lat0)))
    ring = [[lon0, lat0], [lon0 + dlon, lat0], [lon0 + dlon, lat0 + dlat], [lon0, lat0 + dlat], [lon0, lat0]]
    f = folder / "square.geojson"
    f.write_text(json.dumps({"type": "Feature", "properties": {"name": "square"},
                             "geometry": {"type": "Polygon", "coordinates": [ring]}}))
    return f


def obstacle_ahead(lat: float, lon: float, heading_deg: float, ahead_m: float, size_m: float) -> str:
    b = math.radians(heading_deg or 0.0)
    n, e = ahead_m * math.cos(b), ahead_m * math.sin(b)
    clat = lat + n / 111_320.0
    clon = lon + e / (111_320.0 * math.cos(math.radians(lat)))
    h = size_m / 2
    dlat, dlon = h / 111_320.0, h / (111_320.0 * math.cos(math.radians(lat)))
    ring = [[clon - dlon, clat - dlat], [clon + dlon, clat - dlat], [clon + dlon, clat + dlat],
            [clon - dlon, clat + dlat], [clon - dlon, clat - dlat]]
    return json.dumps({"type": "Feature", "properties": {"buffer_m": 1.0},
                       "geometry": {"type": "Polygon", "coordinates": [ring]}})


def run_case(name: str, survey: Path, obstacles: list[Path], cell: float, speedup: float, repeat: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        base = {"survey": {"file": str(survey), "obstacles": [str(o) for o in obstacles], "cell_size_m": cell,
                           "clearance_m": 2.0},
                "mission": {"depth_m": 2.0, "speed_m_s": 1.0},
                "service": {"state_dir": str(Path(tmp) / "state"), "port": 0, "sonar": False}}
        probe = Service(ServiceConfig.from_dict({**base, "vehicle": {"connect": "tcpout://127.0.0.1:9"}}))
        xs, ys = probe.base_free.T.nonzero()
        lon, lat = probe.grid.cell_to_lonlat([(xs[0], ys[0])])[0]
        cells = probe.base_free.size
        with MockVehicle(home=(float(lat), float(lon), 0.0), speedup=speedup) as mock:
            cfg = ServiceConfig.from_dict({**base, "service": {**base["service"], "state_dir": str(Path(tmp) / "s2")},
                                           "vehicle": {"connect": mock.url, "transport": "pymavlink",
                                                       "heartbeat_hz": max(2.0, speedup / 2)}})
            svc = Service(cfg)
            t0 = time.monotonic()
            svc.start()
            first = time.monotonic() - t0
            rows = []
            try:
                for k in range(repeat):
                    time.sleep(20.0 / speedup)  # let it sail a little
                    st = svc.link.status()
                    v = svc.version
                    t = time.monotonic()
                    svc.add_obstacles(obstacle_ahead(st.lat, st.lon, st.heading_deg, 15.0, 10.0), source="bench")
                    end = t + 120
                    while svc.version == v and time.monotonic() < end:
                        time.sleep(0.005)
                    if svc.version == v:
                        raise SystemExit(f"{name}: no new mission within 120 s ({svc.last_error})")
                    rec = svc.store.load_mission(svc.version)
                    rows.append({"latency": time.monotonic() - t, "planning": rec["planning_seconds"],
                                 "handoff": rec["handoff_seconds"], "items": len(rec["items"])})
            finally:
                svc.stop()
    med = {k: statistics.median(r[k] for r in rows) for k in ("latency", "planning", "handoff")}
    return {"case": name, "cells": cells, "first_plan_s": first, "items": rows[-1]["items"], **med}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="the harbour case only")
    args = ap.parse_args(argv)
    cases = [("harbour, 4 m cells", EXAMPLES / "harbour.survey.geojson", [EXAMPLES / "harbour.obstacles.geojson"], 4.0)]
    tmp = Path(tempfile.mkdtemp())
    if not args.quick:
        cases.append(("2 km square, 4 m cells (500x500)", square_survey(tmp, 47.397742, 8.545594, 2000.0), [], 4.0))
    print(f"replan latency on the mock (speed-up {args.speedup:g}), median of {args.repeat}")
    print(f"{'survey':36} {'cells':>8} {'first plan+start':>17} {'latency':>9} {'planning':>9} "
          f"{'hand-over':>10} {'items':>6}")
    for name, survey, obstacles, cell in cases:
        r = run_case(name, survey, obstacles, cell, args.speedup, args.repeat)
        print(f"{r['case']:36} {r['cells']:8d} {r['first_plan_s']:16.2f}s {r['latency']:8.2f}s "
              f"{r['planning']:8.2f}s {r['handoff']:9.2f}s {r['items']:6d}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
