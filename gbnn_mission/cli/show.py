"""``gbnn-mission show FILE``: summary of a .waypoints or .plan mission file."""

from __future__ import annotations

import argparse
import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.export import read_mission


def _name(enum: str, value: int) -> str:
    e = mavlink.enums[enum].get(value)
    return e.name if e is not None else str(value)


def summary(mission) -> list[str]:
    """Lines describing ``mission``: item count, commands, frames, depths, extent, length."""
    items = mission.items
    lines = [f"{mission.name}: {len(items)} items (item 0 = home)"]
    if not items:
        return lines
    h = items[0]
    lines.append(f"  home: {h.lat:.7f}, {h.lon:.7f} ({_name('MAV_FRAME', h.frame)})")
    counts: dict[str, int] = {}
    for it in items[1:]:
        key = f"{_name('MAV_CMD', it.command)} / {_name('MAV_FRAME', it.frame)}"
        counts[key] = counts.get(key, 0) + 1
    for key, n in sorted(counts.items()):
        lines.append(f"  {n:5d} x {key}")
    pos = [it for it in items[1:] if it.has_position]
    if pos:
        lats, lons = [it.lat for it in pos], [it.lon for it in pos]
        zs = sorted({round(it.z, 2) for it in pos})
        length = sum(_metres(a, b) for a, b in zip(pos, pos[1:]))
        lines.append(f"  extent: lat {min(lats):.7f}..{max(lats):.7f}, lon {min(lons):.7f}.."
                     f"{max(lons):.7f}; z {zs[0]:g}..{zs[-1]:g} m; track {length:.0f} m")
    if any(it.z > 0 and it.frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                     mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) for it in pos):
        lines.append("  warning: positive z in a relative frame: ArduSub skips those items")
    return lines


def _metres(a, b) -> float:
    """Great-circle distance (haversine, mean Earth radius): good enough for a summary."""
    p1, p2 = math.radians(a.lat), math.radians(b.lat)
    dl, dp = math.radians(b.lon - a.lon), p2 - p1
    s = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * 6371008.8 * math.asin(min(1.0, math.sqrt(s)))


def register(sub) -> None:
    p = sub.add_parser("show", help="summarise a .waypoints or .plan mission file",
                       description="Read a mission file back and print a summary.")
    p.add_argument("file", help="a .waypoints (QGC WPL 110) or .plan (QGroundControl) file")
    p.add_argument("--items", action="store_true", help="also list every item")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    m = read_mission(args.file)
    for line in summary(m):
        print(line)
    if args.items:
        for it in m.items:
            print(f"  {it.seq:4d} {_name('MAV_CMD', it.command):28s} {_name('MAV_FRAME', it.frame):34s}"
                  f" {it.lat:12.7f} {it.lon:12.7f} {it.z:8.2f}  p1-4 {it.param1:g} {it.param2:g} "
                  f"{it.param3:g} {it.param4:g}")
    return 0
