"""Read-back verification: what ArduSub stores for what was sent, and the comparison.

ArduSub changes exactly these on read-back (spec: ardusub.md, "Mission protocol"): frame 6 -> 3,
5 and 2 -> 0, 11 -> 10; MAV_CMD_NAV_WAYPOINT param2 -> 0 and NaN param4 -> 0; z rounded to the
centimetre; autocontinue 1; item 0 replaced by the vehicle's home. Anything else is a mismatch.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem

READBACK_FRAME = {
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_MISSION: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
Z_TOLERANCE_M = 0.005 + 1e-6  # the vehicle keeps centimetres; float32 adds a little


def f32(v: float) -> float:
    """``v`` as MAVLink carries it (IEEE single precision)."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def expected_readback(item: MissionItem) -> MissionItem:
    """The item ArduSub returns on download for ``item`` uploaded at the same seq (seq > 0)."""
    p2, p4 = item.param2, item.param4
    if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
        p2 = 0.0
        p4 = 0.0 if math.isnan(p4) else p4
    return replace(item, frame=READBACK_FRAME.get(item.frame, item.frame), param2=p2, param4=p4,
                   z=round(item.z * 100) / 100, current=0, autocontinue=1)


def _same_param(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return f32(a) == f32(b)


def differences(sent: Mission, got: Mission, *, limit: int = 5) -> list[str]:
    """Human-readable differences between a sent mission and its read-back (empty: identical).

    Item 0 is not compared (the vehicle keeps its own home); the item count is.
    """
    out: list[str] = []
    if len(sent) != len(got):
        out.append(f"{len(got)} items on the vehicle, {len(sent)} sent")
    for s, g in zip(sent.items[1:], got.items[1:]):
        e = expected_readback(s)
        bad = [f for f in ("command", "frame", "x", "y") if getattr(e, f) != getattr(g, f)]
        bad += [f for f in ("param1", "param2", "param3", "param4") if not _same_param(getattr(e, f), getattr(g, f))]
        if abs(e.z - g.z) > Z_TOLERANCE_M:
            bad.append("z")
        if g.autocontinue != 1:
            bad.append("autocontinue")
        if bad:
            out.append(f"item {s.seq}: " + ", ".join(f"{f} sent {getattr(s, f)!r} (expected back "
                                                      f"{getattr(e, f)!r}) read {getattr(g, f)!r}" for f in bad))
        if len(out) >= limit:
            out.append("...")
            break
    return out
