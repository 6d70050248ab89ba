"""The mission part a vehicle sails, and when it has reached its end: one record and one set of
rules for a single vehicle and for each vehicle of a fleet (the service's, service/vehicle.py).
Pure: a vehicle's reported status (:class:`~gbnn_mission.transport.VehicleStatus`) and its
mission in, a verdict out.

A part ends at its last survey waypoint (whatever end item follows: a NAV_LOITER_UNLIM end never
completes on ArduSub, spec/ardusub.md). The vehicle's word for that is taken only when it sails:
a disarmed ArduSub in AUTO reports every remaining item REACHED and the mission COMPLETE at once,
wherever it is, up to a second before the HEARTBEAT that says it disarmed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.transport import ArduSubMode

#: ArduSub's default WPNAV_RADIUS (every waypoint is reached within it; param2 is not stored),
#: assumed unless mission.acceptance_radius_m sets it (then the value read back is used)
WPNAV_RADIUS_M = 2.0
#: how much farther the last fix before a REACHED may be (one fix of travel at 3 Hz and 2 m/s)
FINISH_MARGIN_M = 2.0
#: a COMPLETE away from the last survey waypoint counts as the part's end after this long armed
#: (wall seconds: a failsafe's disarm shows in the next HEARTBEAT, within a second)
COMPLETE_AWAY_S = 2.0
#: above this z (m relative to home) a vehicle is at the surface: out of the others' way at rest
SURFACE_Z_M = -0.5


@dataclass
class Part:
    """The mission version a vehicle sails: its items, the route's cells, its last survey waypoint."""

    version: int
    mission: object
    path: np.ndarray
    #: (monotonic) when its read-back matched: a MISSION_CURRENT ACTIVE after it is this part's
    started: float
    #: seq and (lat, lon) of the last survey waypoint (the end item, if any, comes after it)
    last_wp: tuple[int, float, float] | None = None
    seen_active: bool = False
    #: the last survey waypoint was reached while sailing (:func:`reached_end`)
    finished: bool = False
    #: (monotonic) since when a COMPLETE away from the last waypoint has lasted (:func:`complete_here`)
    complete_away_at: float | None = None


def last_waypoint(mission, path_end: tuple[float, float] | None = None) -> tuple[int, float, float] | None:
    """(seq, lat, lon) of the mission's last survey waypoint: the last MAV_CMD_NAV_WAYPOINT on
    the planned path's last cell ``path_end`` (lat, lon) when there is one (with ``end = "rtl"``
    the way home follows it as waypoints), else the last MAV_CMD_NAV_WAYPOINT (a part of a split
    mission ends on its own last waypoint; the end item, if any, comes after it)."""
    wps = [it for it in mission.items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    if not wps:
        return None
    on_end = [it for it in wps if path_end is not None and dist_m((it.lat, it.lon), path_end) < 0.5]
    it = (on_end or wps)[-1]
    return it.seq, it.lat, it.lon


def dist_m(a, b) -> float:
    """Metres between two (lat, lon) points a few hundred metres apart (equirectangular)."""
    dlat = math.radians(b[0] - a[0])
    dlon = math.radians(b[1] - a[1]) * math.cos(math.radians(a[0]))
    return 6371000.0 * math.hypot(dlat, dlon)


def sailing(st) -> bool:
    """Armed in AUTO with the mission active or complete: what a REACHED must come from."""
    return (bool(st.armed) and st.mode == ArduSubMode.AUTO
            and st.mission_state in (mavlink.MISSION_STATE_ACTIVE, mavlink.MISSION_STATE_COMPLETE))


def moving(st) -> bool:
    """Armed in AUTO with the mission active: sailing it."""
    return bool(st.armed) and st.mode == ArduSubMode.AUTO and st.mission_state == mavlink.MISSION_STATE_ACTIVE


def at_surface(st) -> bool:
    return st is None or st.z is None or st.z > SURFACE_Z_M


def reached_end(part: Part | None, seq, st, radius_m: float) -> tuple[bool, float | None]:
    """Is MISSION_ITEM_REACHED ``seq`` (``st``: the state reported just before it) the end of
    ``part``? The last survey waypoint, reached while sailing, the vehicle's last fix within
    ``radius_m`` (its acceptance radius plus :data:`FINISH_MARGIN_M`) of it. Returns (taken,
    how far off the last fix was; None when ``seq`` is not the part's last waypoint)."""
    if part is None or part.last_wp is None or seq != part.last_wp[0] or st is None or st.lat is None:
        return False, None
    off = dist_m((st.lat, st.lon), part.last_wp[1:])
    return sailing(st) and off <= radius_m, off


def complete_here(part: Part, st, now: float, radius_m: float) -> bool:
    """Is a MISSION_CURRENT COMPLETE (``st``) the end of ``part``? Only from an armed vehicle at
    its last survey waypoint (within ``radius_m``), or one that has stayed COMPLETE and armed for
    :data:`COMPLETE_AWAY_S` of ``now`` (monotonic) away from it."""
    if not st.armed:
        return False
    if part.last_wp is None or st.lat is None or dist_m((st.lat, st.lon), part.last_wp[1:]) <= radius_m:
        return True
    if part.complete_away_at is None:
        part.complete_away_at = now
    return now - part.complete_away_at >= COMPLETE_AWAY_S


def part_done(part: Part, st, now: float, radius_m: float, *, active_at: float | None) -> bool:
    """Has ``part`` ended? Its last survey waypoint was reached while sailing (``finished``:
    :func:`reached_end`), or the mission is COMPLETE (``st``) here (:func:`complete_here`) after a
    MISSION_CURRENT ACTIVE that came since its read-back matched (``active_at``, monotonic)."""
    if active_at is not None and active_at >= part.started:
        # ACTIVE since the read-back matched: a holding vehicle keeps the state it had until
        # it is resumed, so a COMPLETE after this is this part's end
        part.seen_active = True
    return part.finished or (part.seen_active and st.mission_state == mavlink.MISSION_STATE_COMPLETE
                             and complete_here(part, st, now, radius_m))


def legs_clear(mission, grid, hazards_m, *, here: tuple[float, float] | None = None, from_seq: int = 1) -> bool:
    """True if no leg of ``mission`` from item ``from_seq`` on (from ``here``, the vehicle's
    (lat, lon), when given) touches ``hazards_m`` (grown obstacles, projected metres), checked
    exactly in metres. The legs are the mission's own waypoints: a route finished to the water's
    edges (lane ends run on, passes along the edge: path/swath.py) sails where no cell centre is,
    and a check of the route's cells alone would miss an obstacle posted on such a pass."""
    import shapely
    from shapely.geometry import LineString, Point

    if hazards_m is None or hazards_m.is_empty:
        return True
    pts = [(it.lat, it.lon) for it in mission.items[max(1, from_seq):] if it.has_position]
    if here is not None and here[0] is not None:
        pts.insert(0, here)
    if not pts:
        return True
    lat, lon = np.array(pts, float).T
    e, n = grid.lonlat_to_metres(lon, lat)
    xy = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
    geom = Point(xy[0]) if len(xy) == 1 else LineString(xy)
    shapely.prepare(hazards_m)
    return not hazards_m.intersects(geom)
