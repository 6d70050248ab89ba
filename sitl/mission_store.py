"""The mock's stored mission and ArduPilot's mission-item protocol (MissionItemProtocol.cpp).

What is stored is what ArduSub stores (AP_Mission's packed ``Mission_Command``, measured on the
SITL): commands with a location keep x/y, their frame comes back 6->3, 5/2->0, 11->10 and z as
whole centimetres truncated toward zero (``int32(float32(z) * 100.0f)``, read back as
``cm * 0.01f``); commands without one (RTL, DO_*, CONDITION_*, NAV_DELAY) come back in frame 0 with
x, y, z 0; each param is kept only in the integer or float field the command stores it in
(NAV_WAYPOINT keeps param1 as a uint16, NAV_LAND param4 comes back +-1, ...); autocontinue 1; and
item 0 is always the vehicle's own home. Uploads are not atomic: MISSION_COUNT truncates at once,
items are written as they arrive, a request is resent after 1 s and 8 s of silence cancels.
Times are simulated seconds (the vehicle's clock, which runs ``speedup`` times wall time).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import MissionItem
from sitl.faults import Faults

F = mavlink
#: Frames ArduSub accepts at upload, and what each is stored (and read back) as.
STORED_FRAME = {
    F.MAV_FRAME_GLOBAL: F.MAV_FRAME_GLOBAL,
    F.MAV_FRAME_MISSION: F.MAV_FRAME_GLOBAL,
    F.MAV_FRAME_GLOBAL_INT: F.MAV_FRAME_GLOBAL,
    F.MAV_FRAME_GLOBAL_RELATIVE_ALT: F.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    F.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: F.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    F.MAV_FRAME_GLOBAL_TERRAIN_ALT: F.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    F.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: F.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
RESEND_S = 1.0
UPLOAD_TIMEOUT_S = 8.0
DEFAULT_CAPACITY = 655


def f32(v: float) -> float:
    """What a MAVLink float field carries for ``v``."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _c_int(v: float, bits: int, signed: bool = False) -> int:
    """A C float-to-integer conversion into a field of ``bits`` (truncates, then wraps)."""
    n = math.trunc(v) & ((1 << bits) - 1)
    return n - (1 << bits) if signed and n >= 1 << (bits - 1) else n


def _neg(v: float) -> bool:
    return v < 0  # NaN is not negative


# Per command: (stores a location?, pack(params) -> stored fields, unpack(fields) -> param1..4).
# The stored fields follow AP_Mission's Mission_Command (p1 is a uint16; content fields by type).
_COMMANDS = {
    F.MAV_CMD_NAV_WAYPOINT: (True, lambda p: (_c_int(p[0], 16),), lambda s: (s[0], 0, 0, 0)),
    F.MAV_CMD_NAV_LOITER_UNLIM: (True, lambda p: (_c_int(abs(p[2]), 16), _neg(p[2])),
                                 lambda s: (0, 0, -s[0] if s[1] else s[0], 0)),
    F.MAV_CMD_NAV_LOITER_TURNS: (True, lambda p: ((_c_int(abs(p[2]), 16) << 8 | _c_int(p[0], 16) & 0xFF) & 0xFFFF,
                                                  _neg(p[2]), p[3] > 0),
                                 lambda s: (s[0] & 0xFF, 0, -(s[0] >> 8) if s[1] else s[0] >> 8, int(s[2]))),
    F.MAV_CMD_NAV_LOITER_TIME: (True, lambda p: (_c_int(p[0], 16), _neg(p[2]), p[3] > 0),
                                lambda s: (s[0], 0, -1 if s[1] else 1, int(s[2]))),
    F.MAV_CMD_NAV_RETURN_TO_LAUNCH: (False, lambda p: (), lambda s: (0, 0, 0, 0)),
    F.MAV_CMD_NAV_LAND: (True, lambda p: (_c_int(p[0], 16), _neg(p[3])), lambda s: (s[0], 0, 0, -1 if s[1] else 1)),
    F.MAV_CMD_NAV_SPLINE_WAYPOINT: (True, lambda p: (_c_int(p[0], 16),), lambda s: (s[0], 0, 0, 0)),
    F.MAV_CMD_NAV_GUIDED_ENABLE: (True, lambda p: (_c_int(p[0], 16),), lambda s: (s[0], 0, 0, 0)),
    F.MAV_CMD_NAV_DELAY: (False, lambda p: (p[0], _c_int(p[1], 8), _c_int(p[2], 8), _c_int(p[3], 8)), lambda s: s),
    F.MAV_CMD_CONDITION_DELAY: (False, lambda p: (p[0],), lambda s: (s[0], 0, 0, 0)),
    F.MAV_CMD_CONDITION_DISTANCE: (False, lambda p: (p[0],), lambda s: (s[0], 0, 0, 0)),
    F.MAV_CMD_CONDITION_YAW: (False, lambda p: (_c_int(p[0], 16, True), p[1], _c_int(p[2], 8, True), _c_int(p[3], 8)),
                              lambda s: s),
    F.MAV_CMD_DO_JUMP: (False, lambda p: (_c_int(p[0], 16), _c_int(p[1], 16, True)), lambda s: (s[0], s[1], 0, 0)),
    F.MAV_CMD_DO_CHANGE_SPEED: (False, lambda p: (_c_int(p[0], 8), p[1], p[2]), lambda s: (*s, 0)),
    F.MAV_CMD_DO_SET_RELAY: (False, lambda p: (_c_int(p[0], 8), _c_int(p[1], 8)), lambda s: (*s, 0, 0)),
    F.MAV_CMD_DO_SET_SERVO: (False, lambda p: (_c_int(p[0], 16), _c_int(p[1], 16)), lambda s: (*s, 0, 0)),
    F.MAV_CMD_DO_LAND_START: (True, lambda p: (), lambda s: (0, 0, 0, 0)),
    F.MAV_CMD_DO_SET_ROI: (True, lambda p: (_c_int(p[0], 16),), lambda s: (s[0], 0, 0, 0)),
}
_NAN_OK = {F.MAV_CMD_NAV_WAYPOINT: 3, F.MAV_CMD_NAV_LAND: 3}  # index of the param that may be NaN
_CENTI = f32(0.01)


def stored_form(msg) -> MissionItem | int:
    """The item ArduSub would store (and read back) for a MISSION_ITEM_INT, or the
    MAV_MISSION_RESULT refusing it. Commands not modelled here are kept as sent (with a location)."""
    frame = STORED_FRAME.get(msg.frame)
    if frame is None:
        return F.MAV_MISSION_UNSUPPORTED_FRAME
    params = [f32(msg.param1), f32(msg.param2), f32(msg.param3), f32(msg.param4)]
    for k, v in enumerate(params):
        if math.isinf(v) or (math.isnan(v) and _NAN_OK.get(msg.command) != k):
            return getattr(F, f"MAV_MISSION_INVALID_PARAM{k + 1}")
    located, pack, unpack = _COMMANDS.get(msg.command, (True, tuple, lambda s: s))
    stored = [f32(float(v)) for v in unpack(pack(params))]
    if not located:
        return MissionItem(seq=msg.seq, frame=F.MAV_FRAME_GLOBAL, command=msg.command, param1=stored[0],
                           param2=stored[1], param3=stored[2], param4=stored[3], current=0, autocontinue=1)
    if abs(msg.x) > 900_000_000:
        return F.MAV_MISSION_INVALID_PARAM5_X
    if abs(msg.y) > 1_800_000_000:
        return F.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(msg.z) or abs(msg.z) >= 83_000:
        return F.MAV_MISSION_INVALID_PARAM7
    cm = math.trunc(f32(f32(msg.z) * 100.0))  # int32 = float32 product: C truncates toward zero
    return MissionItem(seq=msg.seq, frame=frame, command=msg.command, param1=stored[0], param2=stored[1],
                       param3=stored[2], param4=stored[3], x=msg.x, y=msg.y, z=f32(cm * _CENTI) + 0.0,
                       current=0, autocontinue=1)


@dataclass
class _Transfer:
    client: object
    sysid: int
    compid: int
    first: int
    last: int
    next_seq: int
    last_receive: float
    last_request: float
    silent: bool = False


class MissionProtocol:
    """Upload, partial write, download and clear, answering as ArduSub does.

    ``send(msg, client)`` sends a MAVLink message to one client; ``text(s)`` sends a STATUSTEXT;
    ``now()`` is the simulated clock; ``clear_allowed()`` says whether MISSION_CLEAR_ALL may run
    (ArduSub refuses it while armed mid-mission); ``faults()`` returns the current :class:`Faults`.

    Several ground stations (measured on the SITL with two clients on SERIAL0/1, and through
    MAVProxy; tests/sitl/test_router.py): every reply goes to the link the request came from,
    addressed to the requester's sysid/compid; an item's answer goes to the transfer's link. While
    an upload is in progress, a MISSION_COUNT of other ids, and any MISSION_REQUEST_LIST or
    MISSION_REQUEST(_INT), get MAV_MISSION_DENIED; a MISSION_COUNT of the uploader's ids (from any
    link) restarts the upload there. Behind a router every client sees every reply.
    """

    def __init__(self, home: MissionItem, *, send: Callable, text: Callable, now: Callable,
                 clear_allowed: Callable[[], bool], faults: Callable[[], Faults],
                 consume_fault: Callable[[], None], capacity: int = DEFAULT_CAPACITY):
        self.items: list[MissionItem] = [home]
        self.capacity = capacity
        self.changed = 0  # bumped on every write, so the navigator can notice
        self._send, self._text, self._now = send, text, now
        self._clear_allowed, self._faults, self._consume_fault = clear_allowed, faults, consume_fault
        self._rx: _Transfer | None = None

    @property
    def receiving(self) -> bool:
        return self._rx is not None

    def set_home(self, home: MissionItem) -> None:
        self.items[0] = home

    # -- helpers ------------------------------------------------------------------------------
    def _ack(self, client, msg, result: int) -> None:
        self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                       result, F.MAV_MISSION_TYPE_MISSION), client)

    def _request(self) -> None:
        rx = self._rx
        self._send(mavlink.MAVLink_mission_request_message(rx.sysid, rx.compid, rx.next_seq,
                                                           F.MAV_MISSION_TYPE_MISSION), rx.client)
        rx.last_request = self._now()

    def _wrong_type(self, client, msg) -> bool:
        if getattr(msg, "mission_type", 0) != F.MAV_MISSION_TYPE_MISSION:
            self._ack(client, msg, F.MAV_MISSION_UNSUPPORTED)
            return True
        return False

    def _start(self, client, msg, first: int, last: int) -> None:
        t = self._now()
        self._rx = _Transfer(client, msg.get_srcSystem(), msg.get_srcComponent(), first, last, first, t, t)
        self._request()

    # -- messages -----------------------------------------------------------------------------
    def on_count(self, client, msg) -> None:
        if self._wrong_type(client, msg):
            return
        rx = self._rx
        if rx is not None and (msg.get_srcSystem(), msg.get_srcComponent()) != (rx.sysid, rx.compid):
            self._ack(client, msg, F.MAV_MISSION_DENIED)
            return
        if msg.count > self.capacity:
            self._ack(client, msg, F.MAV_MISSION_NO_SPACE)
            self._text(f"Only {self.capacity} items are supported")
            return
        self._rx = None
        if msg.count < len(self.items):  # truncate at once; home always stays
            del self.items[max(1, msg.count):]
            self.changed += 1
        if msg.count == 0:
            self._ack(client, msg, F.MAV_MISSION_ACCEPTED)
            return
        self._start(client, msg, 0, msg.count - 1)

    def on_write_partial(self, client, msg) -> None:
        if self._wrong_type(client, msg):
            return
        n = len(self.items)
        if msg.start_index > n or msg.end_index > n or msg.end_index < msg.start_index or msg.start_index < 0:
            self._text("Flight plan update rejected")
            self._ack(client, msg, F.MAV_MISSION_ERROR)
            return
        self._start(client, msg, msg.start_index, msg.end_index)

    def on_item(self, client, msg) -> None:
        rx = self._rx
        if rx is None or rx.silent:
            return  # not receiving: ArduPilot has no link for it and drops it
        # ArduPilot answers an item on the link of the transfer (addressed to the item's sender,
        # wherever it came from: measured on the SITL, a client on another port got no DENIED)
        if msg.seq != rx.next_seq:
            self._ack(rx.client, msg, F.MAV_MISSION_INVALID_SEQUENCE)
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (rx.sysid, rx.compid):
            self._ack(rx.client, msg, F.MAV_MISSION_DENIED)
            return
        client = rx.client
        faults = self._faults()
        result = stored_form(msg)
        if faults.error_ack_at is not None and msg.seq == faults.error_ack_at:
            result = faults.error_ack_result
            self._consume_fault()
        elif not isinstance(result, int) and msg.seq == 0:
            result = None  # the uploaded home is never written
        elif not isinstance(result, int):
            if msg.seq < len(self.items):
                self.items[msg.seq] = result
            elif msg.seq == len(self.items):
                self.items.append(result)
            else:
                result = F.MAV_MISSION_ERROR
            if not isinstance(result, int):
                self.changed += 1
        if isinstance(result, int):
            self._ack(client, msg, result)
            self._rx = None
            return
        rx.last_receive = self._now()
        rx.next_seq += 1
        if rx.next_seq > rx.last:
            self._ack(client, msg, F.MAV_MISSION_ACCEPTED)
            self._rx = None
            return
        if faults.silent_after is not None and msg.seq >= faults.silent_after:
            rx.silent = True
            self._consume_fault()
            return
        self._request()

    def on_request_list(self, client, msg) -> None:
        if self._wrong_type(client, msg):
            return
        if self._rx is not None:
            self._ack(client, msg, F.MAV_MISSION_DENIED)
            return
        self._send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                         len(self.items), F.MAV_MISSION_TYPE_MISSION), client)

    def on_request(self, client, msg, *, as_int: bool) -> None:
        if self._wrong_type(client, msg):
            return
        if self._rx is not None:
            self._ack(client, msg, F.MAV_MISSION_DENIED)
            return
        if not 0 <= msg.seq < len(self.items):
            self._ack(client, msg, F.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = self.items[msg.seq]
        args = (msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command, 0, 1,
                it.param1, it.param2, it.param3, it.param4)
        if as_int:
            out = mavlink.MAVLink_mission_item_int_message(*args, it.x, it.y, it.z, F.MAV_MISSION_TYPE_MISSION)
        else:
            out = mavlink.MAVLink_mission_item_message(*args, it.x / 1e7, it.y / 1e7, it.z,
                                                       F.MAV_MISSION_TYPE_MISSION)
        self._send(out, client)

    def on_clear_all(self, client, msg) -> None:
        if self._wrong_type(client, msg):
            return
        if self._rx is not None or not self._clear_allowed():
            self._ack(client, msg, F.MAV_MISSION_ERROR)
            return
        del self.items[1:]
        self.changed += 1
        self._ack(client, msg, F.MAV_MISSION_ACCEPTED)

    def update(self) -> None:
        """Resend the pending request after 1 s; cancel the transfer after 8 s of silence."""
        rx = self._rx
        if rx is None:
            return
        t = self._now()
        if t - rx.last_receive > UPLOAD_TIMEOUT_S:
            self._rx = None
            self._text("Mission upload timeout")
            self._send(mavlink.MAVLink_mission_ack_message(rx.sysid, rx.compid, F.MAV_MISSION_OPERATION_CANCELLED,
                                                           F.MAV_MISSION_TYPE_MISSION), rx.client)
            return
        if not rx.silent and t - rx.last_request > RESEND_S:
            self._request()


def home_item(lat: float, lon: float, alt_m: float) -> MissionItem:
    """Item 0 as ArduSub reads it back: the current home, frame 0, absolute altitude."""
    return MissionItem(seq=0, frame=F.MAV_FRAME_GLOBAL, command=F.MAV_CMD_NAV_WAYPOINT,
                       x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=f32(round(alt_m * 100) / 100))


