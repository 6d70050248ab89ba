"""Benchmark: a lost link, reported and recovered, and the two-obstacle race of a hand-over.

    python bench/link_loss.py [--repeat N] [--races N] [--json]

1. Link loss (issue 22, part 2), on the mock at speed-up 10, each transport, N times: the
   service flies the bundled-style 100 m x 60 m box; the vehicle's process is stopped mid-survey
   and started again on the same address 2 s later. Timed from the service's own status, polled
   every 10 ms: *reported* (the stop -> ``state == "link-lost"``; the target is 5 s with the
   default ``vehicle.link_timeout_s`` of 3 s), *reconnected* (the vehicle back -> the state no
   longer ``link-lost``: heard again and read back; target 10 s) and *resumed* (the vehicle back
   -> a new mission sailing).
2. The race (issue 22, part 1), on the mock at speed-up 1: obstacle A posted on the far
   remainder, B 6 m ahead of the vehicle (buffer 2 m) at a moment of A's hand-over, from at once
   to 2.5 s later; the closest the vehicle came to B's centre over the races (must stay > 2 m).

Medians and extremes are printed; ``--json`` adds the figures beside their targets as a JSON list
of [figure, value, target] rows on the last line (bench/run_all.py).
"""

from __future__ import annotations

import argparse
import json
import math
import socket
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

HOME = (47.397742, 8.545594)
M_LAT = 111_320.0


def offset(n: float, e: float) -> tuple[float, float]:
    return HOME[1] + e / (M_LAT * math.cos(math.radians(HOME[0]))), HOME[0] + n / M_LAT


def en(lat: float, lon: float) -> tuple[float, float]:
    return (lon - HOME[1]) * M_LAT * math.cos(math.radians(HOME[0])), (lat - HOME[0]) * M_LAT


def box(folder: Path, n0, e0, n1, e1) -> Path:
    ring = [list(offset(n0, e0)), list(offset(n0, e1)), list(offset(n1, e1)), list(offset(n1, e0)),
            list(offset(n0, e0))]
    f = folder / "survey.geojson"
    f.write_text(json.dumps({"type": "Feature", "properties": {"name": "box"},
                             "geometry": {"type": "Polygon", "coordinates": [ring]}}))
    return f


def config(folder: Path, survey: Path, url: str, transport: str, speedup: float, speed: float) -> ServiceConfig:
    return ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": 10.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "speed_m_s": speed},
        "vehicle": {"connect": url, "transport": transport, "timeout_s": 10.0, "heartbeat_hz": max(2.0, speedup)},
        "service": {"state_dir": str(folder / "state"), "port": 0, "retry_delay_s": 0.2, "sonar": False}})


def wait(pred, timeout: float) -> float:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return time.monotonic() - t0
        time.sleep(0.01)
    raise RuntimeError(f"timed out after {timeout} s")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def link_loss_once(transport: str) -> tuple[float, float, float]:
    port = free_port()
    mock = MockVehicle(f"tcp://127.0.0.1:{port}", speedup=10.0, home=(*HOME, 0.0), gcs_silent_wall_s=0.5).start()
    second = None
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        service = Service(config(folder, box(folder, -5, -5, 55, 95), mock.url, transport, 10.0, 2.0))
        try:
            service.start()
            wait(lambda: service.status()["covered_cells"] >= 6, 60)
            mock.stop()
            reported = wait(lambda: service.state == "link-lost", 10)
            time.sleep(2.0)
            version = service.vehicles[0].current.version
            second = MockVehicle(f"tcp://127.0.0.1:{port}", speedup=10.0, home=(*HOME, 0.0),
                                 gcs_silent_wall_s=0.5).start()
            t_back = time.monotonic()
            wait(lambda: service.state != "link-lost", 20)
            reconnected = time.monotonic() - t_back
            wait(lambda: service.state == "running" and service.vehicles[0].current.version > version, 30)
            resumed = time.monotonic() - t_back
            return reported, reconnected, resumed
        finally:
            service.stop()
            mock.stop()
            if second is not None:
                second.stop()


def races(n: int) -> list[float]:
    """The closest approach to B (m) in each of ``n`` races, on one survey at speed-up 1."""
    mock = MockVehicle(speedup=1.0, home=(*HOME, 0.0), gcs_silent_wall_s=0.5).start()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        service = Service(config(folder, box(folder, -5, -5, 195, 295), mock.url, "pymavlink", 1.0, 1.0))
        try:
            service.start()
            for k in range(n):
                wait(lambda: service.state == "running" and (service.vehicles[0].link.status().speed_m_s or 0) > 0.8, 60)
                st = service.vehicles[0].link.status()
                heading = math.atan2(st.ve, st.vn)
                lonlat = service.grid.cell_to_lonlat(service.vehicles[0].current.path)
                here = en(st.lat, st.lon)
                far = max(lonlat, key=lambda p: math.dist(here, en(p[1], p[0])))
                version = service.vehicles[0].current.version
                point = lambda e, n_, oid, buf: json.dumps({  # noqa: E731
                    "type": "Feature", "properties": {"id": oid, "buffer_m": buf},
                    "geometry": {"type": "Point", "coordinates": list(offset(n_, e))}})
                fe, fn = en(far[1], far[0])
                service.add_obstacles(point(fe, fn, f"a{k}", 1.0), source="bench")
                time.sleep(2.5 * k / max(1, n - 1))
                lat, lon, _ = mock.position
                e, n_ = en(lat, lon)
                b = (e + 6.0 * math.sin(heading), n_ + 6.0 * math.cos(heading))
                since = len(mock.track())
                service.add_obstacles(point(*b, f"b{k}", 2.0), source="bench")
                wait(lambda: service.state == "done" or (service.vehicles[0].current.version > version
                                                         and service.state == "running"), 60)
                time.sleep(3.0)
                out.append(min((math.dist(b, en(p.lat, p.lon)) for p in mock.track()[since:]), default=6.0))
                if service.state == "done":
                    break
        finally:
            service.stop()
            mock.stop()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="link losses per transport")
    ap.add_argument("--races", type=int, default=20, help="two-obstacle races (0: none)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'link loss (mock at 10x)':28} {'reported':>20} {'reconnected':>20} {'resumed':>20}")
    for transport in ("pymavlink", "mavsdk"):
        runs = [link_loss_once(transport) for _ in range(args.repeat)]
        cols = []
        for k in range(3):
            vals = [r[k] for r in runs]
            cols.append(f"{statistics.median(vals):.2f} ({min(vals):.2f}-{max(vals):.2f}) s")
        print(f"{transport:28} {cols[0]:>20} {cols[1]:>20} {cols[2]:>20}")
        rows += [[f"link loss reported ({transport}, max of {args.repeat})", f"{max(r[0] for r in runs):.2f} s",
                  "<= 5 s"],
                 [f"reconnected after the vehicle's return ({transport}, max)", f"{max(r[1] for r in runs):.2f} s",
                  "<= 10 s"]]
    if args.races:
        closest = races(args.races)
        print(f"\ntwo-obstacle race (mock at 1x, {len(closest)} races): closest to B's centre "
              f"{min(closest):.2f} m (median {statistics.median(closest):.2f} m; B's buffer 2 m)")
        rows.append([f"two-obstacle race: closest to B ({len(closest)} races)", f"{min(closest):.2f} m", "> 2 m"])
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
