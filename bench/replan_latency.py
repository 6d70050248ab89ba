"""Benchmark: replan latency, from an obstacle posted to the new mission verified and resumed.

    python bench/replan_latency.py [--speedup K] [--repeat N] [--quick] [--transport T] [--by-cells]
                                   [--json]

Two surveys: the bundled harbour (Hobart) at 4 m cells, and a 2 km square at 4 m cells
(500 x 500 cells, the issue's case). For each, the service plans and starts the survey on the
mock ArduSub (speed-up 10 by default), then N times posts a 10 m obstacle 15 m ahead of the
vehicle and times the hand-over from the service's own record of it (missions/vN.json,
"timing", seconds from the obstacle's acceptance; the time from the post to the acceptance,
measured here as the whole add_obstacles call, is added, so each figure is an upper bound):

- POSHOLD: the vehicle acknowledged POSHOLD (it brakes from here; nothing old runs after it);
- planning: obstacle accepted -> mission items ready (the plan runs while the vehicle brakes);
- stopped: the vehicle's fixes show it stopped (simulated seconds / speed-up in wall time);
- upload + verify: the full upload and the item-by-item read-back;
- resumed: set-current 1 and AUTO acknowledged: the latency, posted -> new mission sailing.

Medians of N, and the planner's own time (planner, route, mission building) beside them. The
braking is simulated time (about 2 s from 1 m/s: 0.2 s at speed-up 10, 2 s on a real vehicle);
planning and upload are real wall time. ``--by-cells``: the service replans by the cells not yet
covered (``service.replan_by_water = false``) instead of the water not yet swept. ``--json``: the table, then the 2 km square's two
figures beside their targets as a JSON list of [figure, value, target] rows (bench/run_all.py).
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
#: issue 13 on the 2 km square at speed-up 10: (figure, label, the value before, target)
TARGETS = (("resumed", "replan: obstacle posted -> new mission resumed", 1.80, 1.0),
           ("planning", "replan: obstacle accepted -> mission items ready", 0.25, 0.1))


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


#: the hand-over's steps as the service records them ("timing" of missions/vN.json)
STEPS = (("hold_s", "POSHOLD"), ("items_s", "planning"), ("stopped_s", "stopped"), ("resumed_s", "resumed"))


def run_case(name: str, survey: Path, obstacles: list[Path], cell: float, speedup: float, repeat: int,
             transport: str = "pymavlink", by_cells: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        base = {"survey": {"file": str(survey), "obstacles": [str(o) for o in obstacles], "cell_size_m": cell,
                           "clearance_m": 2.0},
                "mission": {"depth_m": 2.0, "speed_m_s": 1.0},
                "service": {"state_dir": str(Path(tmp) / "state"), "port": 0, "sonar": False,
                            **({"replan_by_water": False} if by_cells else {})}}
        probe = Service(ServiceConfig.from_dict({**base, "vehicle": {"connect": "tcpout://127.0.0.1:9"}}))
        xs, ys = probe.base_free.T.nonzero()
        lon, lat = probe.grid.cell_to_lonlat([(xs[0], ys[0])])[0]
        cells = probe.base_free.size
        with MockVehicle(home=(float(lat), float(lon), 0.0), speedup=speedup) as mock:
            cfg = ServiceConfig.from_dict({**base, "service": {**base["service"], "state_dir": str(Path(tmp) / "s2")},
                                           "vehicle": {"connect": mock.url, "transport": transport,
                                                       "heartbeat_hz": max(2.0, speedup / 2)}})
            svc = Service(cfg)
            t0 = time.monotonic()
            svc.start()
            first = time.monotonic() - t0
            rows = []
            try:
                for k in range(repeat):
                    time.sleep(20.0 / speedup)  # let it sail a little
                    st = svc.vehicles[0].link.status()
                    v = svc.vehicles[0].version
                    t = time.monotonic()
                    svc.add_obstacles(obstacle_ahead(st.lat, st.lon, st.heading_deg, 15.0, 10.0), source="bench")
                    accepted = time.monotonic() - t  # an upper bound of post -> accepted
                    end = t + 120
                    while svc.vehicles[0].version == v and time.monotonic() < end:
                        time.sleep(0.005)
                    if svc.vehicles[0].version == v:
                        raise SystemExit(f"{name}: no new mission within 120 s ({svc.last_error})")
                    # the version counts from the read-back; its record is written after the resume
                    while (rec := svc.store.load_mission(svc.vehicles[0].version)) is None and time.monotonic() < end:
                        time.sleep(0.005)
                    if rec is None:
                        raise SystemExit(f"{name}: no record of mission v{svc.vehicles[0].version} within 120 s")
                    tm = rec["timing"]
                    row = {label: accepted + tm[key] for key, label in STEPS}
                    row["upload + verify"] = tm["verified_s"] - tm["upload_s"]
                    row["planner"] = rec["planning_seconds"]
                    row["braking plan"] = tm["planned_while_braking"]
                    row["items"] = len(rec["items"])
                    rows.append(row)
            finally:
                svc.stop()
    keys = [label for _, label in STEPS] + ["upload + verify", "planner"]
    med = {k: statistics.median(r[k] for r in rows) for k in keys}
    return {"case": name, "cells": cells, "first_plan_s": first, "items": rows[-1]["items"],
            "braking_plans": sum(r["braking plan"] for r in rows), "n": len(rows), **med}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="the harbour case only")
    ap.add_argument("--transport", choices=("pymavlink", "mavsdk"), default="pymavlink")
    ap.add_argument("--by-cells", action="store_true", help="replan by the cells not yet covered")
    ap.add_argument("--json", action="store_true", help="end with the target rows as JSON (bench/run_all.py)")
    args = ap.parse_args(argv)
    cases = [("harbour, 4 m cells", EXAMPLES / "harbour.survey.geojson", [EXAMPLES / "harbour.obstacles.geojson"], 4.0)]
    tmp = Path(tempfile.mkdtemp())
    if not args.quick:
        cases.append(("2 km square, 4 m cells (500x500)", square_survey(tmp, 47.397742, 8.545594, 2000.0), [], 4.0))
    print(f"replan latency on the mock (speed-up {args.speedup:g}, {args.transport}, remainder by "
          f"{'cells' if args.by_cells else 'water'}), median of {args.repeat}; "
          "seconds from the obstacle posted (targets on the 2 km square: resumed <= 1.0 s, planning <= 0.1 s)")
    print(f"{'survey':34} {'cells':>7} {'start':>6} {'POSHOLD':>8} {'planning':>9} {'stopped':>8} "
          f"{'upload+verify':>14} {'resumed':>8} {'planner':>8} {'items':>6} {'braking plans':>14}")
    rows = []
    for name, survey, obstacles, cell in cases:
        r = run_case(name, survey, obstacles, cell, args.speedup, args.repeat, args.transport, args.by_cells)
        print(f"{r['case']:34} {r['cells']:7d} {r['first_plan_s']:5.1f}s {r['POSHOLD']:7.3f}s "
              f"{r['planning']:8.3f}s {r['stopped']:7.3f}s {r['upload + verify']:13.3f}s {r['resumed']:7.3f}s "
              f"{r['planner']:7.3f}s {r['items']:6d} {r['braking_plans']:>8d} of {r['n']}", flush=True)
        if r["cells"] > 100_000:  # the 2 km square
            rows += [[f"{label} (2 km / 4 m, speed-up {args.speedup:g}, median of {r['n']})",
                      f"{r[key]:.2f} s (was {was:.2f} s)", f"<= {target:g} s"] for key, label, was, target in TARGETS]
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
