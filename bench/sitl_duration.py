"""Flight time on the real ArduSub SITL against ``estimate_duration_s`` (mission/duration.py).

    ARDUSUB_SITL=../shared/sitl/ardusub .venv/bin/python bench/sitl_duration.py [--speedup 10]

Plans a few small surveys at the SITL's home with ``pipeline.plan_survey`` (lanes, GBNN escapes
round an obstacle, a speed item), flies each on a fresh SITL (sped up, in its own network
namespace) from its start at the surface to MISSION_ITEM_REACHED of the last survey waypoint,
and prints the vehicle's own flight time (time_boot_ms) against the estimate, as a ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from gbnn_mission.geo.survey import Survey  # noqa: E402
from gbnn_mission.mission.build import MissionOptions  # noqa: E402
from gbnn_mission.mission.duration import estimate_duration_s  # noqa: E402
from gbnn_mission.pipeline import plan_survey  # noqa: E402
from gbnn_mission.transport import connect  # noqa: E402
from sitl.ardusub_sitl import FAITHFUL_SPEEDUP, ArduSubSITL  # noqa: E402

HOME = (47.397742, 8.545594)
M_LAT = 111_320.0


def ll(n, e):
    return HOME[0] + n / M_LAT, HOME[1] + e / (M_LAT * math.cos(math.radians(HOME[0])))


def ne(lat, lon):
    return (lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LAT * math.cos(math.radians(HOME[0]))


def box(n0, e0, n1, e1):
    return [[list(reversed(ll(n, e))) for n, e in ((n0, e0), (n0, e1), (n1, e1), (n1, e0), (n0, e0))]]


#: name, survey polygon rings (metres from home), obstacles, cell size, options
CASES = [
    ("lanes 40x24 m, 4 m cells, 1 m/s", box(-2, -2, 38, 22), [], 4.0, MissionOptions(depth=2.0, end="loiter")),
    ("lanes 48x30 m, 6 m cells, 0.8 m/s, 3 m", box(-2, -3, 46, 27), [], 6.0,
     MissionOptions(depth=3.0, speed=0.8, end="loiter")),
    ("30x30 m round a rock, 3 m cells, 1.5 m/s", box(-2, -2, 28, 28), [box(10, 10, 16, 16)], 3.0,
     MissionOptions(depth=2.0, speed=1.5, end="loiter")),
]


def survey_of(rings, obstacles, folder: Path, name: str) -> Survey:
    feats = [{"type": "Feature", "properties": {"name": name}, "geometry": {"type": "Polygon", "coordinates": rings}}]
    feats += [{"type": "Feature", "properties": {"role": "obstacle"}, "geometry": {"type": "Polygon", "coordinates": o}}
              for o in obstacles]
    f = folder / f"{len(list(folder.iterdir()))}.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return Survey.from_file(f)


def fly(mission, *, speedup: float, timeout_s: float) -> float:
    """Seconds of vehicle time from the start (armed in AUTO) to REACHED of the last waypoint."""
    last = max(it.seq for it in mission.items if it.command == mavlink.MAV_CMD_NAV_WAYPOINT and it.seq > 0)
    clock = {"t": 0.0, "start": None, "end": None}

    def on(name, f):
        if name == "GLOBAL_POSITION_INT":
            clock["t"] = f["time_boot_ms"] / 1000
        elif name == "MISSION_ITEM_REACHED" and f["seq"] == last and clock["start"] is not None:
            clock["end"] = clock["end"] or clock["t"]

    with ArduSubSITL.from_env(speedup=speedup) as sitl, \
            connect(sitl.url, "pymavlink", connect_timeout=30, heartbeat_hz=max(10.0, speedup)) as link:
        link.add_listener(on)
        sitl.wait_ready(link)
        link.upload(mission)
        clock["start"] = clock["t"]
        link.start()
        end = time.monotonic() + timeout_s
        while clock["end"] is None:
            if time.monotonic() > end or not link.status().armed:
                raise RuntimeError(f"the mission did not reach item {last} (armed={link.status().armed}, "
                                   f"texts {link.statustexts()[-3:]})")
            time.sleep(0.05)
        return clock["end"] - clock["start"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=FAITHFUL_SPEEDUP)
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, rings, obstacles, cell, options in CASES:
            survey = survey_of(rings, obstacles, Path(tmp), name)
            plan = plan_survey(survey, cell_size=cell, lane_angle=0.0, start_latlon=HOME, options=options)
            mission = plan.missions[0]
            wps = [ne(it.lat, it.lon) for it in mission.items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
            est = estimate_duration_s([(0.0, 0.0)] + wps, speed_m_s=options.speed, depth_m=options.depth)
            length = sum(math.dist(a, b) for a, b in zip([(0.0, 0.0)] + wps, wps))
            naive = length / (options.speed or 1.0)
            sim = fly(mission, speedup=args.speedup, timeout_s=10 + 4 * est / args.speedup)
            rows.append((name, len(wps), length, sim, est, naive))
            print(f"{name}: {len(wps)} waypoints, {length:.0f} m; SITL {sim:.1f} s, estimate {est:.1f} s "
                  f"(ratio {est / sim:.3f}); length/speed {naive:.1f} s (ratio {naive / sim:.3f})", flush=True)
    print("\n| mission | waypoints | length | SITL flight (vehicle time) | estimate | ratio | length / speed |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, n, length, sim, est, naive in rows:
        print(f"| {name} | {n} | {length:.0f} m | {sim:.1f} s | {est:.1f} s | {est / sim:.3f} | {naive / sim:.3f} |")
    worst = max(abs(est / sim - 1) for _, _, _, sim, est, _ in rows)
    print(f"\nworst |ratio - 1| = {worst:.3f} (target 0.15)")
    return 0 if worst <= 0.15 else 1


if __name__ == "__main__":
    raise SystemExit(main())
