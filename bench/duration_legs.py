"""Fly timed legs on the real ArduSub SITL and record them for bench/duration_fit.py.

    ARDUSUB_SITL=../shared/sitl/ardusub ARDUSUB_SITL_DEFAULTS=../shared/sitl/sub.parm \\
        .venv/bin/python bench/duration_legs.py [--quick] [--speedup 10] [--out bench/data/sitl_legs.json]

One SITL (sped up, in its own network namespace) flies a few short missions one after the other:
legs of 5-100 m at 0.5-2 m/s (DO_CHANGE_SPEED), turns of 0, 45, 90, 135 and 180 degrees between
them, depths 2-10 m. The first mission starts at the surface (it descends on its first leg);
each later one starts at rest where the one before ended (POSHOLD, upload, AUTO). For each
mission the file holds its waypoints (north, east metres from home), speed, depth, whether it
started at the surface, the start and every MISSION_ITEM_REACHED on the vehicle's clock
(time_boot_ms; the start is the ACK of the command that starts it) and the flown track (vehicle clock, north, east, z) at about 2 Hz of vehicle time.
Nothing here is timed by the wall clock.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport import ArduSubMode, connect
from sitl.ardusub_sitl import FAITHFUL_SPEEDUP, ArduSubSITL

HOME = (47.397742, 8.545594)
M_LAT = 111_320.0
M_LON = M_LAT * math.cos(math.radians(HOME[0]))
#: the recorded track keeps one fix per this much vehicle time (s)
SAMPLE_S = 0.4

#: name, speed (m/s), depth (m), legs as (length m, turn degrees clockwise from the leg before;
#: the first leg's turn is its heading, degrees clockwise from north)
MISSIONS = [
    ("1 m/s, 3 m: 30 m from the surface, straight on, 45, 90, 180", 1.0, 3.0,
     [(30, 0), (15, 0), (20, 45), (10, -90), (10, 180)]),
    ("1.5 m/s, 3 m: 60 m lanes, 5 m cross legs (90, 90)", 1.5, 3.0,
     [(60, 180), (5, 90), (60, 90), (5, -90), (30, -90)]),
    ("2 m/s, 5 m: 100 m, 180, 90, 45", 2.0, 5.0, [(100, 0), (50, 180), (30, 90), (30, -45)]),
    ("0.5 m/s, 10 m: 20 m, 5 m, 90, 180, 45", 0.5, 10.0, [(20, 90), (5, 90), (20, 90), (20, 180), (10, 45)]),
    ("0.8 m/s, 2 m: 40 m, 135, 0, 180", 0.8, 2.0, [(40, 270), (20, 135), (20, 0), (40, 180)]),
    ("1 m/s, 5 m: 100 m, 90 to a 5 m leg, 90, 45", 1.0, 5.0,
     [(100, 180), (5, -90), (60, -90), (15, 45), (15, 0)]),
    ("2 m/s, 3 m: 5 m legs, 90, 135, 0", 2.0, 3.0, [(40, 0), (5, 90), (5, 90), (10, 135), (5, 0), (20, -135)]),
    ("1 m/s, 10 m: 135, 45, 180", 1.0, 10.0, [(30, 90), (30, 135), (20, -45), (20, 180), (10, 90)]),
    ("0.5 m/s, 3 m: 50 m, 45, 135", 0.5, 3.0, [(50, 180), (10, 45), (10, -135)]),
    ("1.5 m/s, 5 m: 45 degree zig-zag", 1.5, 5.0, [(30, 270), (20, 45), (20, -45), (20, 45), (40, 180)]),
    ("0.8 m/s, 3 m: lanes of 30 m, 4 m cross legs", 0.8, 3.0,
     [(30, 0), (4, 90), (30, 90), (4, -90), (30, -90)]),
]
QUICK = [0, 3]
MAV_CMD_DO_SET_MISSION_CURRENT = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT


def ll(n: float, e: float) -> tuple[float, float]:
    return HOME[0] + n / M_LAT, HOME[1] + e / M_LON


def ne(lat: float, lon: float) -> tuple[float, float]:
    return (lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LON


def waypoints_from(start_ne, legs) -> list[tuple[float, float]]:
    """Waypoints (north, east) from ``start_ne`` along ``legs`` [(length m, turn degrees)]."""
    pts, (n, e) = [], start_ne
    heading = 0.0
    for k, (length, turn) in enumerate(legs):
        heading = math.radians(turn) if k == 0 else heading + math.radians(turn)
        n, e = n + length * math.cos(heading), e + length * math.sin(heading)
        pts.append((round(n, 3), round(e, 3)))
    return pts


def mission_of(points_ne, *, speed: float, depth: float) -> Mission:
    home = MissionItem.waypoint(0, *HOME, 0.0, frame=mavlink.MAV_FRAME_GLOBAL)
    change = MissionItem(seq=0, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
                         param1=1.0, param2=speed, param3=-1.0)
    wps = MissionItem.waypoints(0, [ll(n, e) for n, e in points_ne], -depth)
    return Mission.from_items([home, change, *wps], name="leg")


class Log:
    """The vehicle's reports on its own clock: fixes and MISSION_ITEM_REACHED."""

    def __init__(self):
        self.lock = threading.Lock()
        self.t = 0.0
        self.fixes: list[tuple[float, float, float, float]] = []
        self.reached: list[tuple[int, float]] = []
        self.acks: list[tuple[int, float]] = []

    def __call__(self, name: str, f: dict) -> None:
        with self.lock:
            if name == "GLOBAL_POSITION_INT":
                self.t = f["time_boot_ms"] / 1000
                n, e = ne(f["lat"] / 1e7, f["lon"] / 1e7)
                self.fixes.append((self.t, n, e, f["relative_alt"] / 1000))
            elif name == "MISSION_ITEM_REACHED":
                self.reached.append((f["seq"], self.t))
            elif name == "COMMAND_ACK" and f["result"] == mavlink.MAV_RESULT_ACCEPTED:
                self.acks.append((f["command"], self.t))


def fly(link, log: Log, name: str, speed: float, depth: float, legs, *, timeout_s: float) -> dict:
    with log.lock:
        here = log.fixes[-1]
    surfaced = here[3] > -0.5
    pts = waypoints_from((here[1], here[2]), legs)
    mission = mission_of(pts, speed=speed, depth=depth)
    last = len(mission.items) - 1
    link.upload(mission)
    complete = link.status().mission_state == mavlink.MISSION_STATE_COMPLETE
    with log.lock:
        mark = len(log.fixes)
        t_command = log.t
        n_reached, n_acks = len(log.reached), len(log.acks)
    link.start()
    # the start: AUTO accepted (a fresh mission starts at item 1 then), or, after a mission that
    # is COMPLETE, the set-current that restarts it (the vehicle's clock at its ACK; at speed-up
    # 10 the three commands of start() take a second or two of vehicle time)
    starts = MAV_CMD_DO_SET_MISSION_CURRENT if complete else mavlink.MAV_CMD_DO_SET_MODE
    wait_ack = time.monotonic() + 2.0
    while (t_start := next((t for c, t in log.acks[n_acks:] if c == starts), None)) is None:
        if time.monotonic() > wait_ack:
            raise RuntimeError(f"{name}: no COMMAND_ACK of command {starts} seen after start()")
        time.sleep(0.02)
    end = time.monotonic() + timeout_s
    while True:
        with log.lock:
            got = {s: t for s, t in log.reached[n_reached:] if t >= t_start}
        if last in got:
            break
        if time.monotonic() > end or not link.status().armed:
            raise RuntimeError(f"{name}: item {last} not reached (armed={link.status().armed}, "
                               f"texts {link.statustexts()[-3:]})")
        time.sleep(0.05)
    time.sleep(0.3)
    with log.lock:
        fixes = [f for f in log.fixes[mark:] if f[0] >= t_command and f[0] <= got[last] + 1.0]
    track, next_t = [], -math.inf
    for f in fixes:
        if f[0] >= next_t:
            track.append([round(f[0], 3), round(f[1], 3), round(f[2], 3), round(f[3], 2)])
            next_t = f[0] + SAMPLE_S
    reached = [got.get(seq) for seq in range(2, last + 1)]  # waypoint k is item k + 2
    link.set_mode(ArduSubMode.POSHOLD)
    return {"name": name, "speed_m_s": speed, "depth_m": depth, "from_surface": surfaced,
            "start_ne": [round(here[1], 3), round(here[2], 3)], "waypoints_ne": pts,
            "t_command_s": round(t_command, 3), "t_start_s": round(t_start, 3), "reached_s": [round(t, 3) if t is not None else None for t in reached],
            "track": track}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=FAITHFUL_SPEEDUP)
    ap.add_argument("--quick", action="store_true", help=f"only missions {QUICK} (fewer legs)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "data" / "sitl_legs.json")
    args = ap.parse_args(argv)
    todo = [MISSIONS[i] for i in QUICK] if args.quick else MISSIONS
    log = Log()
    out = []
    with ArduSubSITL.from_env(speedup=args.speedup) as sitl, \
            connect(sitl.url, "pymavlink", connect_timeout=30, heartbeat_hz=max(10.0, args.speedup)) as link:
        link.add_listener(log)
        sitl.wait_ready(link, timeout=90)
        # GLOBAL_POSITION_INT at 5 Hz of vehicle time (the default stream is slower): the fixes
        # time MISSION_ITEM_REACHED too
        link.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000,
                     call="set_message_interval(GLOBAL_POSITION_INT)")
        while not log.fixes:
            time.sleep(0.05)
        for name, speed, depth, legs in todo:
            budget = sum(length for length, _ in legs) / speed + 15 * len(legs) + 20
            w0 = time.monotonic()
            rec = fly(link, log, name, speed, depth, legs, timeout_s=10 + 3 * budget / args.speedup)
            flown = rec["reached_s"][-1] - rec["t_start_s"]
            print(f"{name}: {len(legs)} legs, {flown:.1f} s of vehicle time "
                  f"({time.monotonic() - w0:.0f} s wall)", flush=True)
            out.append(rec)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "about": "ArduSub SITL legs flown by bench/duration_legs.py: times on the vehicle's clock (s), "
                 "positions in metres north/east of home, z in metres (negative below the surface); "
                 "reached_s[k] is MISSION_ITEM_REACHED of waypoints_ne[k]",
        "speedup": args.speedup, "missions": out}, separators=(",", ":")) + "\n")
    print(f"{sum(len(m['waypoints_ne']) for m in out)} legs in {len(out)} missions -> {args.out} "
          f"({args.out.stat().st_size / 1000:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
