"""QGroundControl ``.plan`` files (JSON): mission SimpleItems, plannedHomePosition, geoFence and
rallyPoints. QGC writes positions [lat, lon(, alt)]; item 0 (home) is ``plannedHomePosition``, not
an item. MAVSDK's importer refuses a plan without the geoFence and rallyPoints sections."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gbnn_mission.errors import MissionError
from gbnn_mission.export import jsontext
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.items import Mission, MissionItem, deg_to_e7
from gbnn_mission.textio import parse_json, read_text


@dataclass(frozen=True)
class PlanFence:
    """Fence and rally points, lat/lon degrees. Polygons are lists of (lat, lon) without the
    closing vertex; circles are (lat, lon, radius_m)."""

    inclusion: tuple = ()
    exclusion: tuple = ()
    circles: tuple = ()
    rally: tuple = ()   # (lat, lon, alt)


def _p(v: float):
    return None if math.isnan(v) else float(v)  # QGC writes NaN params as null


def render_plan(mission: Mission, fence: PlanFence = PlanFence(), *,
                cruise_speed: float = 1.0) -> str:
    """The mission (item 0 = home) and fence as .plan JSON text."""
    if not mission.items:
        raise MissionError(f"{mission.name}: a .plan needs at least the home item")
    home = mission.items[0]
    items = jsontext.array(_simple_items(mission.items[1:]))
    doc = {
        "fileType": "Plan", "version": 1, "groundStation": "gbnn-mission",
        "mission": {
            "version": 2, "firmwareType": mavcodes.MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": mavcodes.MAV_TYPE_SUBMARINE, "cruiseSpeed": cruise_speed,
            "hoverSpeed": cruise_speed, "plannedHomePosition": [home.x / 1e7, home.y / 1e7, float(home.z)],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "polygons": [{"inclusion": inc, "version": 1,
                          "polygon": jsontext.positions([(lat, lon) for lat, lon in poly], allow_nan=False)}
                         for inc, polys in ((True, fence.inclusion), (False, fence.exclusion))
                         for poly in polys],
            "circles": [{"inclusion": False, "version": 1,
                         "circle": {"center": [lat, lon], "radius": r}} for lat, lon, r in fence.circles],
        },
        "rallyPoints": {"version": 2, "points": [[lat, lon, alt] for lat, lon, alt in fence.rally]},
    }
    return jsontext.dumps(doc, indent=1, allow_nan=False) + "\n"


def _simple_items(items) -> list[jsontext.Raw]:
    """Mission items as the SimpleItem dicts
    ``{"type": "SimpleItem", "autoContinue", "command", "doJumpId", "frame", "params": [param1-4
    (NaN as null), lat, lon, alt]}`` that json.dumps(indent=1, allow_nan=False) writes: one
    template per item, a finite float written as its repr (json.dumps' text for it) in place."""
    r = float.__repr__

    def other(v: float) -> str:  # a param's NaN (null) or infinity (refused, as json.dumps does)
        return "null" if v != v else jsontext.scalar_text(v, allow_nan=False)

    def strict(v: float) -> str:  # a position's NaN or infinity: refused
        return jsontext.scalar_text(v, allow_nan=False)

    out = []
    for it in items:
        p1, p2, p3, p4 = float(it.param1), float(it.param2), float(it.param3), float(it.param4)
        lat, lon, z = it.x / 1e7, it.y / 1e7, float(it.z)
        out.append(jsontext.Raw(
            f'{{\n "type": "SimpleItem",\n "autoContinue": {"true" if it.autocontinue else "false"},\n '
            f'"command": {int.__repr__(int(it.command))},\n "doJumpId": {int.__repr__(it.seq)},\n '
            f'"frame": {int.__repr__(int(it.frame))},\n "params": [\n  '
            f'{r(p1) if p1 - p1 == 0.0 else other(p1)},\n  {r(p2) if p2 - p2 == 0.0 else other(p2)},\n  '
            f'{r(p3) if p3 - p3 == 0.0 else other(p3)},\n  {r(p4) if p4 - p4 == 0.0 else other(p4)},\n  '
            f'{r(lat) if lat - lat == 0.0 else strict(lat)},\n  {r(lon) if lon - lon == 0.0 else strict(lon)},\n  '
            f'{r(z) if z - z == 0.0 else strict(z)}\n ]\n}}'))
    return out


def read_plan(path: str | Path) -> Mission:
    """Read a .plan's mission: item 0 from ``plannedHomePosition``, then the SimpleItems.
    Raises :class:`InputError` (unreadable, not JSON) or :class:`MissionError` (bad content)."""
    return parse_plan(read_text(path), name=str(path))


def parse_plan(text: str, *, name: str = "<plan>") -> Mission:
    doc = parse_json(text, source=name, expect="a QGroundControl .plan")
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionError(f"{name}: not a QGroundControl plan (\"fileType\" is not \"Plan\")")
    mis = doc.get("mission")
    if not isinstance(mis, dict) or not isinstance(mis.get("items"), list):
        raise MissionError(f"{name}: no \"mission\" with an \"items\" list")
    home = _position(mis.get("plannedHomePosition"), f"{name}: plannedHomePosition")
    items = [MissionItem(seq=0, frame=mavcodes.MAV_FRAME_GLOBAL, command=mavcodes.MAV_CMD_NAV_WAYPOINT,
                         x=deg_to_e7(home[0]), y=deg_to_e7(home[1]), z=home[2])]
    for i, it in enumerate(mis["items"]):
        where = f"{name}, mission item {i}"
        if not isinstance(it, dict) or it.get("type") != "SimpleItem":
            kind = it.get("type") if isinstance(it, dict) else type(it).__name__
            raise MissionError(f"{where}: {kind!r} items are not supported (only SimpleItem); "
                               "in QGroundControl convert survey patterns to waypoints first")
        params = it.get("params")
        cmd, frame = it.get("command"), it.get("frame")
        if not (isinstance(params, list) and len(params) == 7):
            raise MissionError(f"{where}: \"params\" must be a list of 7 values")
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (cmd, frame)):
            raise MissionError(f"{where}: \"command\" and \"frame\" must be non-negative integers")
        vals = [math.nan if v is None else v for v in params]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            raise MissionError(f"{where}: params {params!r} must be numbers (or null)")
        lat, lon, z = _position(vals[4:7], where)
        items.append(MissionItem(seq=0, frame=frame, command=cmd, param1=float(vals[0]),
                                 param2=float(vals[1]), param3=float(vals[2]), param4=float(vals[3]),
                                 x=deg_to_e7(lat), y=deg_to_e7(lon), z=z,
                                 autocontinue=1 if it.get("autoContinue", True) else 0))
    return Mission.from_items(items, name=name, meta={"source": name})


def _position(v, where: str) -> tuple[float, float, float]:
    if not (isinstance(v, list) and len(v) == 3
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)):
        raise MissionError(f"{where}: expected [lat, lon, alt] numbers, got {v!r}")
    lat, lon, z = (float(c) for c in v)
    if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(z)
            and abs(lat) <= 90 and abs(lon) <= 180):
        raise MissionError(f"{where}: [lat, lon, alt] {v!r} out of range (lat -90..90, lon -180..180)")
    return lat, lon, z
