"""Handing a new mission to a vehicle that is under way, safely.

ArduPilot uploads are not atomic: ``MISSION_COUNT`` truncates the stored mission at once, items
are written as they arrive, and on reaching its target the vehicle reads whatever item k+1 is
stored at that moment (spec/ardusub.md, "Changing the mission while the vehicle sails it"). So an
upload in AUTO can make the vehicle fly old items, new items or a mix. The mechanism here is
**hold, full upload, verify, retarget, resume**:

1. POSHOLD: the vehicle stops (measured on SITL: 1.7 s from 0.84 m/s, 0.8 m past the command
   point) and holds; in POSHOLD it executes no mission item, whatever is written meanwhile.
2. The new remainder is planned from where the vehicle now holds.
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

from gbnn_mission.transport.base import ArduSubMode


def hold(link, *, settle_timeout: float = 5.0, settle_m: float = 0.15) -> tuple[float, float]:
    """Switch to POSHOLD and wait (bounded) until the vehicle has stopped; returns (lat, lon)."""
    st = link.status()
    if st.mode != ArduSubMode.POSHOLD:
        link.set_mode(ArduSubMode.POSHOLD)
    end = time.monotonic() + settle_timeout
    last = None
    while True:
        st = link.wait_status(lambda s: s.lat is not None, timeout=max(0.1, end - time.monotonic()))
        here = (st.lat, st.lon)
        if last is not None and _dist_m(last, here) < settle_m:
            return here
        if time.monotonic() >= end:
            return here  # still drifting slowly: plan from where it is now
        last = here
        time.sleep(0.1)


def resume(link, *, seq: int = 1) -> None:
    """Retarget to ``seq`` while holding, then AUTO (arming first if the vehicle disarmed)."""
    st = link.status()
    if not st.armed:
        link.arm()
    if st.mode == ArduSubMode.GUIDED:
        link.set_mode(ArduSubMode.POSHOLD)  # never set-current in GUIDED
    link.set_current(seq, reset=st.mission_state == mavlink.MISSION_STATE_COMPLETE)
    link.set_mode(ArduSubMode.AUTO)


def hand_over(link, mission, *, progress=None):
    """Upload ``mission`` (verified) to a holding vehicle and resume it at item 1.

    Returns the read-back mission. Raises :class:`TransportError` (the vehicle keeps holding)."""
    on_vehicle = link.upload(mission, progress=progress)
    resume(link, seq=1)
    return on_vehicle


def _dist_m(a, b) -> float:
    dlat = math.radians(b[0] - a[0])
    dlon = math.radians(b[1] - a[1]) * math.cos(math.radians(a[0]))
    return 6371000.0 * math.hypot(dlat, dlon)


__all__ = ["hold", "resume", "hand_over"]
