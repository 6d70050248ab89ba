"""Handing a new mission to a vehicle that is under way, safely.

ArduPilot uploads are not atomic: ``MISSION_COUNT`` truncates the stored mission at once, items
are written as they arrive, and on reaching its target the vehicle reads whatever item k+1 is
stored at that moment (spec/ardusub.md, "Changing the mission while the vehicle sails it"). So an
upload in AUTO can make the vehicle fly old items, new items or a mix. The mechanism here is
**hold, full upload, verify, retarget, resume**:

1. POSHOLD: the vehicle stops (measured on SITL: 1.7 s from 0.84 m/s, 0.8 m past the command
   point) and holds; in POSHOLD it executes no mission item, whatever is written meanwhile.
   "Stopped" is the vehicle's own reported speed under 0.1 m/s for 0.5 s of its clock.
2. The new remainder is planned from where the vehicle now holds. It may be planned while the
   vehicle brakes, from where it will stop (:func:`stopping_point`), and is then used only if
   the vehicle did stop in the cell the plan starts from (the caller checks; else it plans again
   from the stop). Nothing is written to the vehicle before :func:`wait_stopped` returns.
3. Full upload, then read-back compared item by item (the transport's ``upload``).
4. ``MAV_CMD_DO_SET_MISSION_CURRENT`` 1 (with reset after a COMPLETE mission), then AUTO: the
   vehicle resumes cleanly at the new item 1 (measured on SITL). Set-current is never sent in
   GUIDED, where ArduSub would sail towards the item outside AUTO.

If any step fails the vehicle is left holding (a failed upload while holding leaves it holding;
a retry works), the failure is reported and the caller retries. Partial writes
(``MISSION_WRITE_PARTIAL_LIST``) were considered: they are clean only for a same-length tail and
still race the vehicle for item k+1, so they are not used for replans.
"""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.transport.base import ArduSubMode

#: Seconds of the vehicle's speed at the POSHOLD switch that it still travels while braking:
#: the mock brakes with a 0.75 s time constant; the SITL went 0.8 m on from 0.84 m/s (0.95 s).
BRAKE_S = 0.85


def brake(link) -> int:
    """Command POSHOLD and return at the vehicle's ACK, while it still brakes: in POSHOLD it
    executes no mission item. :func:`wait_stopped` waits for the stop.

    Always commanded, whatever the cached mode says: the mode comes from a 1 Hz HEARTBEAT, which
    just after a resume to AUTO still said POSHOLD, and a brake skipped on it let the vehicle sail
    through an obstacle posted during a hand-over (issue 22). ArduSub accepts a switch to the mode
    it is in. Returns the vehicle's HEARTBEAT count at the ACK: the confirmation is the first
    HEARTBEAT after it (:func:`wait_stopped`)."""
    link.set_mode(ArduSubMode.POSHOLD)
    return link.status().heartbeats


def stopping_point(status) -> tuple[float, float]:
    """Where a vehicle braking in POSHOLD will come to rest, (lat, lon): its last fix plus
    :data:`BRAKE_S` seconds of its reported velocity. An estimate, to plan with while it brakes:
    the plan is used only if the vehicle then stops in the cell the plan starts from."""
    lat, lon = status.lat, status.lon
    if status.vn is None or status.ve is None:
        return lat, lon
    dn, de = status.vn * BRAKE_S, status.ve * BRAKE_S
    return (lat + math.degrees(dn / 6371000.0),
            lon + math.degrees(de / (6371000.0 * max(math.cos(math.radians(lat)), 1e-6))))


def hold(link, *, below_m_s: float = 0.1, for_s: float = 0.5, timeout: float = 10.0) -> tuple[float, float]:
    """Switch to POSHOLD and wait until the vehicle has stopped; returns (lat, lon) of that fix:
    :func:`brake`, then :func:`wait_stopped`.

    Stopped means the horizontal speed the vehicle itself reports (GLOBAL_POSITION_INT vx, vy)
    stays under ``below_m_s`` on every fix for ``for_s`` seconds of the vehicle's clock
    (time_boot_ms: simulated seconds on a sped-up SITL). On the SITL POSHOLD stops from 0.82 m/s
    to under 0.1 m/s in about 1.7 s; ArduSub streams a fix every 1/3 s with sub.parm.

    Raises:
        TransportError: ``result="NOT_STOPPED"`` if that has not happened within ``timeout`` wall
            seconds (the vehicle is left in POSHOLD), or the mode switch's own failure.
    """
    mark = brake(link)
    return wait_stopped(link, below_m_s=below_m_s, for_s=for_s, timeout=timeout, braked_at=mark)


#: times POSHOLD is commanded again when a HEARTBEAT after the brake's ACK shows another mode
REBRAKES = 2


def wait_stopped(link, *, below_m_s: float = 0.1, for_s: float = 0.5, timeout: float = 10.0,
                 braked_at: int | None = None) -> tuple[float, float]:
    """Wait until the vehicle, switched to POSHOLD by :func:`brake`, has stopped (see :func:`hold`,
    the same rule and errors, ``timeout`` counted from this call); returns (lat, lon) of the fix
    that shows it. The calm streak may start at the last fix received before the call.

    Stopped also needs the vehicle's own word that it holds: a HEARTBEAT after the brake's ACK
    (``braked_at``, what :func:`brake` returned; default the count at this call) saying POSHOLD.
    One saying another mode (the command crossed a mode change, or another ground station
    switched it) gets POSHOLD commanded again, :data:`REBRAKES` times at most; then
    TransportError(result="NOT_HELD")."""
    end = time.monotonic() + timeout
    calm_since: float | None = None
    seen: float | None = None
    st = link.status()
    mark = st.heartbeats if braked_at is None else braked_at
    held, rebrakes = False, 0
    while True:
        left = end - time.monotonic()
        try:
            st = link.wait_status(lambda s: s.heartbeats > mark or (
                s.fix_time_s is not None and s.fix_time_s != seen and s.vn is not None), timeout=max(0.0, left))
        except TransportError as err:
            speed = "no speed reported" if st.speed_m_s is None else f"last reported speed {st.speed_m_s:.2f} m/s"
            left_in = ("it is left in POSHOLD" if held else "POSHOLD was commanded and acknowledged, but no "
                       "HEARTBEAT since has confirmed it")
            raise TransportError(f"hold: the vehicle did not stay under {below_m_s} m/s for {for_s} s within "
                                 f"{timeout} s of POSHOLD ({speed}); {left_in}: retry, or raise the hold "
                                 "timeout", call="hold", result="NOT_STOPPED") from err
        if st.heartbeats > mark:
            mark = st.heartbeats
            if st.mode == ArduSubMode.POSHOLD:
                held = True
            else:
                held, calm_since = False, None
                rebrakes += 1
                if rebrakes > REBRAKES:
                    raise TransportError(f"hold: POSHOLD was commanded {rebrakes} times and acknowledged, but the "
                                         f"vehicle reports {st.mode_name}: another ground station may be "
                                         "commanding it", call="hold", result="NOT_HELD")
                mark = brake(link)
        if st.fix_time_s is None or st.fix_time_s == seen or st.vn is None:
            continue
        seen = st.fix_time_s
        if st.speed_m_s < below_m_s:
            calm_since = st.fix_time_s if calm_since is None else calm_since
            if held and st.fix_time_s - calm_since >= for_s:
                return st.lat, st.lon
        else:
            calm_since = None


def resume(link, *, seq: int = 1) -> None:
    """Retarget to ``seq`` while holding, then AUTO (arming first if the vehicle disarmed)."""
    st = link.status()
    if not st.armed:
        link.arm()
    if st.mode == ArduSubMode.GUIDED:
        link.set_mode(ArduSubMode.POSHOLD)  # never set-current in GUIDED
    link.set_current(seq, reset=st.mission_state == mavlink.MISSION_STATE_COMPLETE)
    link.set_mode(ArduSubMode.AUTO)


def where_words(status, *, lost: bool) -> str:
    """What is known of a vehicle after a failed hand-over, in words, from its last reported
    ``status`` and whether its link is ``lost``: never "holding" unless the vehicle itself last
    said so."""
    if lost:
        return (f"the link is lost; the vehicle was last reported {status.mode_name}, "
                f"{'armed' if status.armed else 'disarmed'} (it holds only if POSHOLD took)")
    state = f"the vehicle reports {status.mode_name}, {'armed' if status.armed else 'disarmed'}"
    return state + (": it is left holding" if status.mode == ArduSubMode.POSHOLD else "")


def hand_over(link, mission, *, progress=None, marks: dict | None = None):
    """Upload ``mission`` (verified) to a holding vehicle and resume it at item 1.

    ``marks``: if given, gets the ``time.monotonic()`` of ``"verified"`` (the read-back matched)
    and ``"resumed"`` (AUTO acknowledged). Returns the read-back mission. Raises
    :class:`TransportError` (the vehicle keeps holding)."""
    on_vehicle = link.upload(mission, progress=progress)
    if marks is not None:
        marks["verified"] = time.monotonic()
    resume(link, seq=1)
    if marks is not None:
        marks["resumed"] = time.monotonic()
    return on_vehicle


__all__ = ["BRAKE_S", "brake", "stopping_point", "hold", "wait_stopped", "resume", "hand_over"]
