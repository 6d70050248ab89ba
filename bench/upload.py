"""Upload time of a 654-item mission (home + 653) over TCP loopback to the mock ArduSub, per
transport. Prints one line per transport: best and median of a few runs, upload (with its
read-back verification) and a separate download.

Run: .venv/bin/python bench/upload.py [--runs N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gbnn_mission.mission.items import Mission, MissionItem  # noqa: E402
from gbnn_mission.transport import TRANSPORTS, connect  # noqa: E402
from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle  # noqa: E402

N_ITEMS = 654


def mission() -> Mission:
    lat0, lon0, _ = DEFAULT_HOME
    items = [MissionItem.waypoint(0, lat0, lon0, 0.0)]
    items += [MissionItem.waypoint(i, lat0 + (i % 25) * 4e-5, lon0 + (i // 25) * 4e-5, -3.0) for i in range(1, N_ITEMS)]
    return Mission.from_items(items, name="bench-654")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    m = mission()
    for name in TRANSPORTS:
        with MockVehicle(speedup=1.0) as v, connect(v.url, name) as link:
            up, down = [], []
            for _ in range(args.runs):
                t = time.perf_counter()
                link.upload(m)
                up.append(time.perf_counter() - t)
                t = time.perf_counter()
                got = link.download()
                down.append(time.perf_counter() - t)
                assert len(got) == N_ITEMS
        print(f"{name:10s} {N_ITEMS} items over TCP loopback: upload+verify best {min(up):.3f} s, median "
              f"{statistics.median(up):.3f} s; download best {min(down):.3f} s ({args.runs} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
