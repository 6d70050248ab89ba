"""Did the mission really start? Armed in AUTO, and sailing towards its first waypoint.

An accepted arm and AUTO do not mean the vehicle sails: ArduSub takes AUTO, starts a
terrain-frame waypoint with the seabed out of its rangefinder's range, says "Terrain data
(rangefinder) not available", "Attempting auto failsafe recovery", and 2 s later "Terrain
failsafe recovery timeout!" and disarms (spec/ardusub.md, measured on the SITL). A disarmed
vehicle in AUTO even reports every remaining item REACHED. So a start is confirmed only when, over
``settle_s`` of the vehicle's own clock (past that 2 s recovery), it stayed armed in AUTO and came
``progress_m`` closer to its first waypoint (or reached it); otherwise :func:`confirm_start` raises
with what the vehicle said (its STATUSTEXTs since the start).

>>> mark = len(link.statustexts())                    # doctest: +SKIP
>>> link.start()
>>> confirm_start(link, mission, texts_since=mark).describe()
'armed, mode AUTO, current item 1, 3.2 m closer to item 1 after 4.1 s (vehicle clock)'
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport.base import ArduSubMode, VehicleStatus

#: seconds of the vehicle's clock the start is watched at least: past ArduSub's 2 s terrain
#: failsafe recovery (and the 1 s it takes to start the item)
SETTLE_S = 4.0
#: a link lost this long (wall seconds) while a start is watched fails it (LINK_LOST)
LOST_GRACE_S = 3.0
#: metres closer to the first waypoint that count as sailing towards it
PROGRESS_M = 1.0
_M_PER_DEG = 111_320.0
_RELATIVE = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


@dataclass(frozen=True)
class StartConfirmation:
    """A confirmed start: the first waypoint's seq, how much closer the vehicle came (m) and over
    how long (s, the vehicle's clock when it reports one), and the item it is on now."""
    target_seq: int
    closer_m: float
    after_s: float
    mission_seq: int | None

    def describe(self) -> str:
        return (f"armed, mode AUTO, current item {self.mission_seq}, {self.closer_m:.1f} m closer to item "
                f"{self.target_seq} after {self.after_s:.1f} s (vehicle clock)")


def first_target(mission: Mission, seq: int = 1) -> MissionItem:
    """The first navigation item with a position at or after ``seq`` (what the vehicle sails to)."""
    for it in mission.items[seq:]:
        if it.has_position:
            return it
    raise TransportError(f"{mission.name}: no waypoint at or after item {seq} to sail to", call="confirm_start",
                         result="NO_WAYPOINT")


def _distance_m(st: VehicleStatus, target: MissionItem) -> float | None:
    """3D distance to ``target`` (depth counted in the relative frame; in the terrain frame the
    depth it means is unknown here, so only the horizontal distance)."""
    if st.lat is None or st.lon is None:
        return None
    dn = (target.lat - st.lat) * _M_PER_DEG
    de = (target.lon - st.lon) * _M_PER_DEG * math.cos(math.radians(st.lat))
    dz = (target.z - st.z) if target.frame in _RELATIVE and st.z is not None else 0.0
    return math.sqrt(dn * dn + de * de + dz * dz)


def _clock(st: VehicleStatus, wall0: float) -> float:
    return st.fix_time_s if st.fix_time_s is not None else time.monotonic() - wall0


def confirm_start(link, mission: Mission, *, seq: int = 1, timeout: float = 30.0, settle_s: float = SETTLE_S,
                  progress_m: float = PROGRESS_M, texts_since: int | None = None,
                  lost_grace_s: float = LOST_GRACE_S) -> StartConfirmation:
    """Watch a mission just started (``link.start()``) until it is sailing, bounded by ``timeout``
    wall seconds.

    Confirmed when the vehicle, armed in AUTO throughout, has been watched for ``settle_s`` of its
    own clock and has come ``progress_m`` closer to the first waypoint at or after ``seq`` (or
    passed it: MISSION_CURRENT beyond it). ``texts_since``: the number of the link's STATUSTEXTs
    before the start (``len(link.statustexts())``), so that a reason sent during the start is
    reported too; None: those from this call on.

    Returns:
        a :class:`StartConfirmation`.
    Raises:
        TransportError: call ``confirm_start``, result ``DISARMED`` (the vehicle disarmed),
            ``MODE_CHANGED`` (it left AUTO), ``NO_PROGRESS`` (not closer within ``timeout``) or
            ``LINK_LOST`` (the transport has declared the link lost for ``lost_grace_s``: a lost
            link is never "started"; a moment's loss is waited out);
            the message carries the vehicle's STATUSTEXTs since the start ("Terrain failsafe...").
    """
    target = first_target(mission, seq)
    mark = len(link.statustexts()) if texts_since is None else texts_since
    wall0 = time.monotonic()
    end = wall0 + timeout
    st = link.status()
    t0, d0 = _clock(st, wall0), _distance_m(st, target)
    best = 0.0

    def said() -> str:
        texts = [t for t in link.statustexts()[mark:] if t]
        return "; ".join(f'"{t}"' for t in texts[-6:]) if texts else "no STATUSTEXT from the vehicle"

    while True:
        st = link.status()
        lost = link.lost_since if link.link_lost() else None
        if lost is not None and time.monotonic() - lost >= lost_grace_s:
            raise TransportError(f"the start could not be watched: the link was lost {time.monotonic() - lost:.1f} s "
                                 f"ago (it said: {said()})", call="confirm_start", result="LINK_LOST")
        if lost is not None:  # a moment's loss: what the status says is old, wait for the next word
            try:
                link.wait_status(lambda s, u=st.updated: s.updated != u, 0.2)
            except TransportError:
                pass
            continue
        if not st.armed:
            raise TransportError(f"the mission did not start: the vehicle disarmed (it said: {said()})",
                                 call="confirm_start", result="DISARMED")
        if st.mode != ArduSubMode.AUTO:
            raise TransportError(f"the mission did not start: the vehicle left AUTO for {st.mode_name} "
                                 f"(it said: {said()})", call="confirm_start", result="MODE_CHANGED")
        d = _distance_m(st, target)
        if d0 is None:
            d0 = d
        elif d is not None:
            best = max(best, d0 - d)
        passed = st.mission_seq is not None and st.mission_seq > target.seq
        after = _clock(st, wall0) - t0
        if after >= settle_s and (best >= progress_m or passed or (d is not None and d < progress_m)):
            return StartConfirmation(target.seq, best, after, st.mission_seq)
        left = end - time.monotonic()
        if left <= 0:
            raise TransportError(f"the mission did not start: armed in AUTO, but {best:.1f} m closer to item "
                                 f"{target.seq} after {after:.1f} s (vehicle clock; {progress_m:g} m needed within "
                                 f"{timeout:g} s of wall time; it said: {said()})", call="confirm_start",
                                 result="NO_PROGRESS")
        try:  # wake at the next message (bounded): the status changes with every fix and HEARTBEAT
            link.wait_status(lambda s, u=st.updated: s.updated != u, min(left, 0.5))
        except TransportError:
            pass  # nothing new within 0.5 s: look again (the deadline is checked above)
