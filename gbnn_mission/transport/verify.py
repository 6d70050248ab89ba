"""Read-back verification: what ArduSub stores for what was sent, and the comparison.

ArduPilot converts each MISSION_ITEM_INT into its packed ``Mission_Command``
(``AP_Mission::mavlink_int_to_mission_cmd``) and back (``mission_cmd_to_mavlink_int``) on download,
so the read-back differs from what was sent in exactly these ways (spec: ardusub.md, "Mission
protocol"; every rule below was measured on the ArduSub 4.7.0-dev SITL on 2026-12-16 and is
replayed by ``tests/transport/test_verify.py`` from the recorded read-back):

- **Commands with a position** (``stored_in_location``: NAV_WAYPOINT, NAV_LAND, NAV_LOITER_*,
  NAV_SPLINE_WAYPOINT, NAV_GUIDED_ENABLE, DO_SET_ROI, DO_LAND_START, and any command not in
  :data:`PARAMS`) keep x and y; the frame comes back 6 -> 3, 5 and 2 -> 0, 11 -> 10; z is stored as
  whole centimetres, ``int32(float32(z) * 100.0f)`` (C truncates toward zero: -2.0074 and -2.0099
  -> -2.00, -2.995 -> -2.99, -0.004 -> 0.00, and -8.19, whose float32 is just above -8.19, ->
  -8.18), and read back as ``cm * 0.01f``.
- **Commands without a position** (NAV_RETURN_TO_LAUNCH, NAV_DELAY, DO_CHANGE_SPEED, DO_JUMP,
  DO_SET_SERVO, DO_SET_RELAY, the CONDITION_* commands) come back in frame 0 with x, y and z 0,
  whatever was sent (Mission Planner writes its DO items in frame 3).
- **Parameters** are kept only where the command stores them, in the field type it stores them in
  (:data:`PARAMS`); the others come back 0. NAV_WAYPOINT keeps only param1 (hold time) as a
  uint16 (2.5 -> 2; param2 acceptance radius, param3 and param4 yaw, NaN included, -> 0);
  NAV_LAND keeps param1 and sends param4 back as -1 if it was negative, else 1 (0 and NaN -> 1);
  NAV_LOITER_UNLIM keeps param3 (radius) as +-uint16 (-3.5 -> -3); DO_CHANGE_SPEED keeps param1
  (speed type, uint8), param2 and param3 (floats).
- autocontinue comes back 1; item 0 is replaced by the vehicle's home (not compared).

Every other difference (count, command, x, y, any param, frame, z by even one centimetre,
autocontinue) is a mismatch. Floats are compared exactly as float32, the width MAVLink carries.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem

M = mavlink
READBACK_FRAME = {
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_MISSION: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}


def f32(v: float) -> float:
    """``v`` as MAVLink carries it (IEEE single precision)."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


_F32_CENTI = struct.unpack("<f", struct.pack("<f", 0.01))[0]


def stored_z(z: float) -> float:
    """The z ArduSub reads back for ``z`` sent: whole centimetres, truncated toward zero from the
    float32 product ``float32(z) * 100.0f``, read back as the float32 product ``cm * 0.01f``
    (measured: -818 cm reads back -8.17999935, not the nearest float32 to -8.18).

    >>> stored_z(-2.0074), stored_z(-2.995), stored_z(-0.004), round(stored_z(-8.19), 4)
    (-2.0, -2.990000009536743, 0.0, -8.18)
    """
    if not math.isfinite(z):
        return z  # refused at upload (MAV_MISSION_INVALID_PARAM7): never matches a read-back
    cm = math.trunc(f32(f32(z) * 100.0))
    return f32(cm * _F32_CENTI) + 0.0  # + 0.0: -0.0 reads back as 0.0


# -- how each stored field converts a float param (C float -> integer conversion truncates) ---------
def _uint(bits: int) -> Callable[[float], float]:
    def conv(v: float) -> float:
        return float(math.trunc(v) % (1 << bits))  # 70000 -> 4464 in a uint16, as measured
    return conv


def _int(bits: int) -> Callable[[float], float]:
    def conv(v: float) -> float:
        n = math.trunc(v) % (1 << bits)
        return float(n - (1 << bits) if n >= 1 << (bits - 1) else n)
    return conv


def _float(v: float) -> float:
    return f32(v)


def _signed_u16_abs(v: float) -> float:
    """A radius stored as uint16 of |v| with a counter-clockwise flag (LOITER_UNLIM param3)."""
    r = float(math.trunc(abs(v)) % (1 << 16))
    return -r if v < 0 else r


def _signed_u8_abs_high(v: float) -> float:
    """LOITER_TURNS radius: uint16 of |v| kept in the high byte of p1, sign as a flag."""
    r = float(math.trunc(abs(v)) % (1 << 16) & 0xFF)
    return -r if v < 0 else r


def _sign_pm1(v: float) -> float:
    """A direction flag read back as -1 (negative sent) or 1 (anything else, 0 and NaN too)."""
    return -1.0 if v < 0 else 1.0


def _flag_positive(v: float) -> float:
    return 1.0 if v > 0 else 0.0


_u8, _u16, _i8, _i16 = _uint(8), _uint(16), _int(8), _int(16)
_ = None  # not stored: reads back 0

#: Per command: how param1..4 come back (None: not stored, reads back 0) and whether the command
#: keeps a position (``AP_Mission::stored_in_location``). From AP_Mission.cpp, checked on the SITL.
PARAMS: dict[int, tuple[tuple, bool]] = {
    M.MAV_CMD_NAV_WAYPOINT: ((_u16, _, _, _), True),
    M.MAV_CMD_NAV_LOITER_UNLIM: ((_, _, _signed_u16_abs, _), True),
    M.MAV_CMD_NAV_LOITER_TURNS: ((lambda v: _u16(v) % 256, _, _signed_u8_abs_high, _flag_positive), True),
    M.MAV_CMD_NAV_LOITER_TIME: ((_u16, _, _sign_pm1, _flag_positive), True),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: ((_, _, _, _), False),
    M.MAV_CMD_NAV_LAND: ((_u16, _, _, _sign_pm1), True),
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: ((_u16, _, _, _), True),
    M.MAV_CMD_NAV_GUIDED_ENABLE: ((_u16, _, _, _), True),
    M.MAV_CMD_NAV_DELAY: ((_float, _u8, _u8, _u8), False),
    M.MAV_CMD_CONDITION_DELAY: ((_float, _, _, _), False),
    M.MAV_CMD_CONDITION_DISTANCE: ((_float, _, _, _), False),
    M.MAV_CMD_CONDITION_YAW: ((_i16, _float, _i8, _u8), False),
    M.MAV_CMD_DO_JUMP: ((_u16, _i16, _, _), False),
    M.MAV_CMD_DO_CHANGE_SPEED: ((_u8, _float, _float, _), False),
    M.MAV_CMD_DO_SET_RELAY: ((_u8, _u8, _, _), False),
    M.MAV_CMD_DO_SET_SERVO: ((_u16, _u16, _, _), False),
    M.MAV_CMD_DO_LAND_START: ((_, _, _, _), True),
    M.MAV_CMD_DO_SET_ROI: ((_u16, _, _, _), True),
}


def _param_back(conv, v: float) -> float:
    if conv is None:
        return 0.0
    if not math.isfinite(v):
        # ArduSub refuses a NaN param at upload (sanity_check_params) except WAYPOINT / LAND param4,
        # which are not stored or stored as a flag; an expected NaN never matches a read-back
        return conv(v) if conv in (_sign_pm1, _flag_positive) else v
    return conv(v)


def expected_readback(item: MissionItem) -> MissionItem:
    """The item ArduSub returns on download for ``item`` uploaded at the same seq (seq > 0).

    Commands not in :data:`PARAMS` are expected back exactly as sent (with a position): a vehicle
    that changes them is reported, never assumed right.
    """
    convs, positional = PARAMS.get(item.command, ((_float, _float, _float, _float), True))
    params = [_param_back(c, getattr(item, f"param{k}")) for k, c in enumerate(convs, 1)]
    if positional:
        frame, x, y, z = READBACK_FRAME.get(item.frame, item.frame), item.x, item.y, stored_z(item.z)
    else:
        frame, x, y, z = M.MAV_FRAME_GLOBAL, 0, 0, 0.0
    return replace(item, frame=frame, param1=params[0], param2=params[1], param3=params[2], param4=params[3],
                   x=x, y=y, z=z, current=0, autocontinue=1)


def _same_float(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return f32(a) == f32(b)


FIELDS = ("command", "frame", "x", "y", "z", "param1", "param2", "param3", "param4", "autocontinue")


def item_differences(sent: MissionItem, got: MissionItem) -> list[str]:
    """The fields in which ``got`` is not what ArduSub returns for ``sent`` (empty: it is)."""
    e = expected_readback(sent)
    bad = []
    for f in FIELDS:
        want, have = getattr(e, f), getattr(got, f)
        same = _same_float(want, have) if isinstance(want, float) or isinstance(have, float) else want == have
        if not same:
            bad.append(f)
    return bad


def differences(sent: Mission, got: Mission, *, limit: int = 5, seqs: range | None = None) -> list[str]:
    """Human-readable differences between a sent mission and its read-back (empty: identical).

    Item 0 is not compared (the vehicle keeps its own home); the item count is. ``seqs`` limits
    the comparison to those items (a partial write; the count is then not compared).
    """
    out: list[str] = []
    if seqs is None and len(sent) != len(got):
        out.append(f"{len(got)} items on the vehicle, {len(sent)} sent")
    for s, g in zip(sent.items[1:], got.items[1:]):
        if seqs is not None and s.seq not in seqs:
            continue
        bad = item_differences(s, g)
        if bad:
            e = expected_readback(s)
            out.append(f"item {s.seq}: " + ", ".join(f"{f} sent {getattr(s, f)!r} (expected back "
                                                      f"{getattr(e, f)!r}) read {getattr(g, f)!r}" for f in bad))
        if len(out) >= limit:
            out.append("...")
            break
    return out
