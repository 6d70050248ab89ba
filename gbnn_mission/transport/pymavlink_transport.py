"""The transport over pymavlink: the whole mission protocol by hand, including what MAVSDK does not
offer (MISSION_WRITE_PARTIAL_LIST), and the fallback when MAVSDK is not usable.

Only pymavlink's byte I/O (``mavutil`` connections, serial included) is used; encoding and parsing
use one MAVLink 2 ``ardupilotmega`` object per direction, so nothing depends on pymavlink's
process-wide MAVLink-version switch.

Beside another ground station (docs/transport.md): mission messages and COMMAND_ACKs addressed
to another sysid/compid are dropped by the reader (behind a router every client sees every
reply); a MAV_MISSION_DENIED addressed to us is the vehicle busy with another transfer, waited out
with a back-off (:class:`~gbnn_mission.transport.base.BusyWait`); a mission message that arrived
before the request it would answer was sent is stale and ignored (no fixed sleep per stale one).
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Sequence

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import MissionItem
from gbnn_mission.transport.base import (
    MissionTransport,
    ParamReading,
    ProgressFn,
    RawFailure,
    enum_name,
)
from gbnn_mission.transport.urls import to_pymavlink

M = mavlink
MISSION_MESSAGES = {"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT"}
#: messages taken only when addressed to us (or broadcast, 0): behind a router every client sees the
#: vehicle's replies to the others
ADDRESSED = MISSION_MESSAGES | {"COMMAND_ACK"}
#: bytes read at most per wake of the reader (a stream of several messages is parsed at once)
READ_CHUNK = 65536


class _Writer:
    def __init__(self, conn):
        self._conn = conn

    def write(self, buf: bytes) -> None:
        self._conn.write(buf)


class PymavlinkTransport(MissionTransport):
    """Connect with pymavlink to ``url`` (MAVSDK style, see :mod:`gbnn_mission.transport.urls`).

    ``item_timeout`` (s) is how long one protocol step waits before resending (ArduSub re-requests
    after 1 s itself); ``item_retries`` bounds the resends of one step. Other options: see
    :class:`MissionTransport`. Raises TransportError(call="connect") if no heartbeat arrives
    within ``connect_timeout`` s.
    """

    name = "pymavlink"

    def __init__(self, url: str, *, connect_timeout: float = 10.0, item_timeout: float = 1.5,
                 item_retries: int = 5, **options):
        super().__init__(**options)
        self.url, self.item_timeout, self.item_retries = url, item_timeout, item_retries
        #: the vehicle closed the TCP link (the reader then stops: see _read_loop)
        self.peer_closed = False
        device, baud = to_pymavlink(url)
        try:
            self._conn = mavutil.mavlink_connection(device, baud=baud or 115200, source_system=self.system_id,
                                                    source_component=self.component_id, autoreconnect=False)
        except (OSError, ValueError) as err:
            raise TransportError(f"cannot open {url}: {err}", call="connect", result="CONNECTION_ERROR") from err
        self._tx_lock = threading.Lock()
        self._enc = M.MAVLink(_Writer(self._conn), srcSystem=self.system_id, srcComponent=self.component_id)
        self._heartbeats: dict[int, bytes] = {}  # our HEARTBEAT packed, by sequence number
        self._dec = M.MAVLink(None)
        self._dec.robust_parsing = True
        self._mission_q: queue.Queue = queue.Queue()  # (monotonic arrival time, message)
        #: mission messages and COMMAND_ACKs dropped as addressed to another ground station
        self.not_ours = 0
        self._reader = threading.Thread(target=self._read_loop, name="pymavlink-reader", daemon=True)
        self._reader.start()
        self._start_heartbeat()
        try:
            self.wait_status(lambda s: s.mode is not None, connect_timeout)
        except TransportError as err:
            self.close()
            raise TransportError(f"no ArduSub heartbeat from {url} within {connect_timeout} s", call="connect",
                                 result="TIMEOUT") from err

    # -- link ----------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        with self._tx_lock:
            if self.peer_closed:  # mavutil would print "Connection reset" at every write
                raise TransportError(f"the link to {self.url} is closed (the vehicle went away); "
                                     "reconnecting", call=msg.get_type(), result="CONNECTION_ERROR")
            self._enc.send(msg)

    def _reopen(self) -> bool:
        """Open the connection again (the link fell silent or the vehicle closed it); the reader
        reads from the new one at its next wake. Raises OSError/ValueError if it cannot be opened."""
        device, baud = to_pymavlink(self.url)
        new = mavutil.mavlink_connection(device, baud=baud or 115200, source_system=self.system_id,
                                         source_component=self.component_id, autoreconnect=False, retries=0)
        with self._tx_lock:
            old, self._conn = self._conn, new
            self._enc.file = _Writer(new)
            dec = M.MAVLink(None)
            dec.robust_parsing = True
            self._dec = dec  # a partial frame of the old connection is not continued
            self.peer_closed = False
        try:
            old.close()
        except OSError:
            pass
        return True

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            if self.peer_closed:  # nothing to read until _reopen (mavutil prints "EOF" at each try)
                self._closed.wait(0.1)
                continue
            try:
                ready = self._conn.select(0.05)
                # everything that has arrived (up to READ_CHUNK): mavutil's own default is the
                # bytes its idle parser needs next (8), i.e. 3-4 reads and parses per message
                data = self._conn.recv(READ_CHUNK)
            except (OSError, ValueError) as err:
                if self._closed.is_set():
                    return
                if isinstance(err, OSError) and isinstance(self._conn, mavutil.mavtcp):
                    self.peer_closed = True  # reset by the vehicle: nothing more on this socket
                self._closed.wait(0.1 if self.peer_closed else 0.05)
                continue
            if not data:
                if ready and isinstance(self._conn, mavutil.mavtcp):
                    # readable but empty: the vehicle closed the TCP link (pymavlink printed "EOF on
                    # TCP socket"). Nothing more will arrive on it: the link falls silent, and the
                    # link supervision (MissionTransport) reconnects (_reopen) with a back-off
                    self.peer_closed = True
                    self._closed.wait(0.1)
                continue
            for msg in self._dec.parse_buffer(bytes(data)) or []:
                name = msg.get_type()
                if name == "BAD_DATA" or msg.get_srcSystem() != self.target_system:
                    continue
                if name in ADDRESSED and not self._for_us(msg):
                    self.not_ours += 1
                    continue
                if name in MISSION_MESSAGES:
                    self._mission_q.put((time.monotonic(), msg))
                elif name != "HEARTBEAT" or msg.get_srcComponent() == self.target_component:
                    self._on_message(name, msg.to_dict())

    def _for_us(self, msg) -> bool:
        """Addressed to our sysid/compid, or broadcast (0; a MAVLink 2 frame trims zeros)."""
        return (getattr(msg, "target_system", 0) in (0, self.system_id)
                and getattr(msg, "target_component", 0) in (0, self.component_id))

    def _send_heartbeat(self) -> None:
        # the same bytes for each sequence number: packed once per number, not at every beat (a
        # heartbeat per simulated second of a sped-up vehicle is tens to hundreds a second)
        with self._tx_lock:
            if self.peer_closed:
                return  # nobody to beat to until _reopen (and no "Connection reset" print each time)
            seq = self._enc.seq
            buf = self._heartbeats.get(seq)
            if buf is None:
                buf = self._heartbeats[seq] = M.MAVLink_heartbeat_message(
                    M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3).pack(self._enc)
            self._conn.write(buf)
            self._enc.seq = (seq + 1) % 256

    def _send_command_long(self, command: int, params: Sequence[float]) -> None:
        self._send(M.MAVLink_command_long_message(self.target_system, self.target_component, command, 0, *params))

    # -- parameters (PARAM_VALUE arrives through _on_message) ----------------------------------
    def _param_exchange(self, name: str, make) -> ParamReading:
        for _ in range(self.item_retries + 1):
            mark = self._param_mark()
            self._send(make())
            got = self._await_param(name, mark, self.item_timeout)
            if got is not None:
                return got
        raise RawFailure("TIMEOUT", f"no PARAM_VALUE for {name} after {self.item_retries + 1} tries of "
                                    f"{self.item_timeout} s (ArduPilot does not answer for a name it lacks)")

    def _param_get(self, name: str) -> ParamReading:
        return self._param_exchange(name, lambda: M.MAVLink_param_request_read_message(
            self.target_system, self.target_component, name.encode(), -1))

    def _param_set(self, name: str, value: float) -> None:
        self._param_exchange(name, lambda: M.MAVLink_param_set_message(
            self.target_system, self.target_component, name.encode(), float(value), M.MAV_PARAM_TYPE_REAL32))

    def _close_link(self) -> None:
        self._reader.join(2.0)
        self._conn.close()

    # -- mission protocol ----------------------------------------------------------------------
    def _drain(self) -> float:
        """Forget what is queued; returns the time from which a message counts as an answer."""
        while True:
            try:
                self._mission_q.get_nowait()
            except queue.Empty:
                return time.monotonic()

    def _next(self, timeout: float, since: float):
        """The next mission message (of the mission type) that arrived after ``since``, or None."""
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            try:
                t, msg = self._mission_q.get(timeout=left)
            except queue.Empty:
                return None
            if t >= since and getattr(msg, "mission_type", 0) == M.MAV_MISSION_TYPE_MISSION:
                return msg
        return None

    def _item_message(self, it: MissionItem):
        return M.MAVLink_mission_item_int_message(self.target_system, self.target_component, it.seq, it.frame,
                                                  it.command, it.current, it.autocontinue, it.param1, it.param2,
                                                  it.param3, it.param4, it.x, it.y, it.z, M.MAV_MISSION_TYPE_MISSION)

    def _serve(self, opener, items: dict[int, MissionItem], progress: ProgressFn | None, call: str) -> None:
        """Answer the vehicle's requests for ``items`` (by seq) until its final MISSION_ACK.

        Before the vehicle's first request, a DENIED is the vehicle busy with another ground
        station's upload (ArduPilot refuses a MISSION_COUNT of other ids while it receives one):
        back off, then send the opener again. Acks that cannot answer this transfer are stale
        (an earlier request's or transfer's, crossing ours) and ignored: a DENIED after the first
        request (ArduPilot denies only another sender's items), an ACCEPTED or CANCELLED before it.
        """
        since = self._drain()
        self._send(opener)
        busy = self._busy_waiter(call)
        last_sent, tries, n = None, 0, len(items)
        done = set()
        requested = False
        while True:
            msg = self._next(self.item_timeout, since)
            if msg is None:
                tries += 1
                if tries > self.item_retries:
                    got = f"after item {max(done)}" if done else "before the first item"
                    raise RawFailure("TIMEOUT", f"the vehicle went silent {got} ({len(done)}/{n} sent)")
                self._send(opener if last_sent is None else self._item_message(items[last_sent]))
                continue
            t = msg.get_type()
            if t in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and msg.seq in items:
                requested = True
                if msg.seq not in done:
                    tries = 0
                    done.add(msg.seq)
                    if progress:
                        progress(len(done), n)
                last_sent = msg.seq
                self._send(self._item_message(items[msg.seq]))
            elif t == "MISSION_ACK":
                r = msg.type
                if r == M.MAV_MISSION_ACCEPTED and len(done) == n:
                    return
                if r == M.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # a doubled item crossed a request; ArduPilot keeps receiving
                if r == M.MAV_MISSION_DENIED and not requested:
                    busy.pause(f"MAV_MISSION_DENIED to our {opener.get_type()}")
                    since = self._drain()
                    self._send(opener)
                    tries = 0
                    continue
                if r == M.MAV_MISSION_DENIED or (not requested and r in (M.MAV_MISSION_ACCEPTED,
                                                                          M.MAV_MISSION_OPERATION_CANCELLED)):
                    continue  # stale
                if r == M.MAV_MISSION_ACCEPTED:
                    raise RawFailure("PROTOCOL_ERROR", f"accepted after {len(done)} of {n} items")
                raise RawFailure(enum_name("MAV_MISSION_RESULT", r), f"refused at item {max(done) if done else 0}")

    def _send_mission(self, items: list[MissionItem], progress: ProgressFn | None) -> None:
        opener = M.MAVLink_mission_count_message(self.target_system, self.target_component, len(items),
                                                 M.MAV_MISSION_TYPE_MISSION)
        self._serve(opener, {it.seq: it for it in items}, progress, "upload")

    def _send_partial(self, start: int, items: list[MissionItem]) -> None:
        opener = M.MAVLink_mission_write_partial_list_message(self.target_system, self.target_component, start,
                                                              start + len(items) - 1, M.MAV_MISSION_TYPE_MISSION)
        self._serve(opener, {it.seq: it for it in items}, None, "write_partial")

    def _fetch_mission(self, timeout: float) -> list[MissionItem]:
        """Download (bounded by ``timeout``). A DENIED to our request (ArduPilot refuses reads while
        any upload is in progress) is waited out with the busy back-off, and the download starts
        over: an upload that began under it changes what it reads."""
        end = time.monotonic() + timeout
        busy = self._busy_waiter("download")
        while True:
            items = self._fetch_once(end)
            if items is not None:
                return items
            busy.pause("MISSION_ACK MAV_MISSION_DENIED to our read", deadline=end)

    def _fetch_once(self, end: float) -> list[MissionItem] | None:
        """One download; None if the vehicle answered DENIED (busy); raises RawFailure on timeout."""
        ts, tc = self.target_system, self.target_component
        count = None
        while count is None:
            if time.monotonic() > end:
                raise RawFailure("TIMEOUT", "no MISSION_COUNT before the download's deadline")
            since = self._drain()
            self._send(M.MAVLink_mission_request_list_message(ts, tc, M.MAV_MISSION_TYPE_MISSION))
            wait_end = min(end, time.monotonic() + self.item_timeout)
            while count is None and (left := wait_end - time.monotonic()) > 0:
                msg = self._next(left, since)
                if msg is not None and msg.get_type() == "MISSION_COUNT":
                    count = msg.count
                elif msg is not None and msg.get_type() == "MISSION_ACK" and msg.type == M.MAV_MISSION_DENIED:
                    return None
        items: list[MissionItem] = []
        for seq in range(count):
            for _ in range(self.item_retries + 1):
                since = self._drain()
                self._send(M.MAVLink_mission_request_int_message(ts, tc, seq, M.MAV_MISSION_TYPE_MISSION))
                got = self._await_item(seq, since)
                if got is None:
                    continue
                if got == "DENIED":
                    return None  # an upload started under the download: read it again once done
                items.append(got)
                break
            else:
                raise RawFailure("TIMEOUT", f"item {seq} of {count} not received after {self.item_retries + 1} requests")
        self._send(M.MAVLink_mission_ack_message(ts, tc, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION))
        return items

    def _await_item(self, seq: int, since: float) -> MissionItem | str | None:
        wait_end = time.monotonic() + self.item_timeout
        while (left := wait_end - time.monotonic()) > 0:
            m = self._next(left, since)
            if m is not None and m.get_type() == "MISSION_ITEM_INT" and m.seq == seq:
                return MissionItem(seq=m.seq, frame=m.frame, command=m.command, param1=m.param1, param2=m.param2,
                                   param3=m.param3, param4=m.param4, x=m.x, y=m.y, z=m.z, current=m.current,
                                   autocontinue=m.autocontinue, mission_type=m.mission_type)
            if m is not None and m.get_type() == "MISSION_ACK" and m.type == M.MAV_MISSION_DENIED:
                return "DENIED"
        return None

    def _clear_mission(self) -> None:
        for _ in range(self.item_retries + 1):
            since = self._drain()
            self._send(M.MAVLink_mission_clear_all_message(self.target_system, self.target_component,
                                                           M.MAV_MISSION_TYPE_MISSION))
            wait_end = time.monotonic() + self.item_timeout
            while (left := wait_end - time.monotonic()) > 0:
                m = self._next(left, since)
                if m is not None and m.get_type() == "MISSION_ACK":
                    if m.type == M.MAV_MISSION_ACCEPTED:
                        return
                    raise RawFailure(enum_name("MAV_MISSION_RESULT", m.type), "MISSION_CLEAR_ALL refused")
        raise RawFailure("TIMEOUT", "no MISSION_ACK for MISSION_CLEAR_ALL")
