"""QGC WPL 110 ``.waypoints`` files (Mission Planner, MAVProxy, QGroundControl).

One header line ``QGC WPL 110``, then one row per item, row 0 home, 12 tab-separated columns:
seq, current, frame, command, param1..4, latitude, longitude, altitude, autocontinue.
"""

from __future__ import annotations

import math
from pathlib import Path

from gbnn_mission.errors import MissionError
from gbnn_mission.mission.items import Mission, MissionItem, deg_to_e7
from gbnn_mission.textio import read_text

HEADER = "QGC WPL 110"


def render_waypoints(mission: Mission) -> str:
    """The mission as QGC WPL 110 text (lat/lon to the 1e-7 degree of MISSION_ITEM_INT)."""
    lines = [HEADER]
    add = lines.append
    for it in mission.items:  # a number as format(v, ".9g"), a NaN as "nan" whatever its sign
        p1, p2, p3, p4, z = float(it.param1), float(it.param2), float(it.param3), float(it.param4), float(it.z)
        add(f"{str(it.seq)}\t{str(it.current)}\t{str(it.frame)}\t{str(it.command)}\t"
            f"{'nan' if p1 != p1 else format(p1, '.9g')}\t{'nan' if p2 != p2 else format(p2, '.9g')}\t"
            f"{'nan' if p3 != p3 else format(p3, '.9g')}\t{'nan' if p4 != p4 else format(p4, '.9g')}\t"
            f"{it.x / 1e7:.7f}\t{it.y / 1e7:.7f}\t{'nan' if z != z else format(z, '.9g')}\t"
            f"{str(it.autocontinue)}")
    return "\n".join(lines) + "\n"


def read_waypoints(path: str | Path) -> Mission:
    """Read a QGC WPL 110 file. Raises :class:`InputError` (unreadable) or :class:`MissionError`
    naming the line that is wrong."""
    return parse_waypoints(read_text(path), name=str(path))


def parse_waypoints(text: str, *, name: str = "<waypoints>") -> Mission:
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip()[:40] if lines else ""
        raise MissionError(f"{name}: first line is {got!r}, not {HEADER!r}; not a QGC WPL 110 "
                           "waypoints file")
    items = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cols = line.split("\t") if "\t" in line else line.split()
        if len(cols) != 12:
            raise MissionError(f"{name}, line {lineno}: {len(cols)} columns, expected 12 (seq, "
                               "current, frame, command, param1-4, lat, lon, alt, autocontinue)")
        try:
            seq, cur, frame, cmd = (int(c) for c in cols[:4])
            p1, p2, p3, p4, lat, lon, z = (float(c) for c in cols[4:11])
            auto = int(cols[11])
        except ValueError as err:
            raise MissionError(f"{name}, line {lineno}: not a number ({err})") from None
        if not (0 <= frame <= 255 and 0 <= cmd <= 65535 and cur in (0, 1) and auto in (0, 1)):
            raise MissionError(f"{name}, line {lineno}: frame {frame} / command {cmd} / current "
                               f"{cur} / autocontinue {auto} out of range")
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
            raise MissionError(f"{name}, line {lineno}: latitude {lat!r} / longitude {lon!r} out "
                               "of range (lat -90..90, lon -180..180)")
        if not math.isfinite(z):
            raise MissionError(f"{name}, line {lineno}: altitude {z!r} is not a finite number")
        items.append(MissionItem(seq=seq, frame=frame, command=cmd, param1=p1, param2=p2,
                                 param3=p3, param4=p4, x=deg_to_e7(lat), y=deg_to_e7(lon), z=z,
                                 current=cur, autocontinue=auto))
    if not items:
        raise MissionError(f"{name}: no items after the header (a mission needs at least home)")
    try:
        return Mission(tuple(items), name=name, meta={"source": name})
    except MissionError as err:
        raise MissionError(f"{err}; renumber the rows 0, 1, 2, ...") from err
