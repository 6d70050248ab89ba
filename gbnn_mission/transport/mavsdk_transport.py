"""The transport over MAVSDK 4.x (the native ``mavsdk`` binding; no mavsdk_server).

Missions go through ``MissionRaw`` (MAVSDK's own transfer, which answers ArduPilot's legacy
MISSION_REQUEST with MISSION_ITEM_INT); commands, heartbeats and the vehicle's streams go through
``MavlinkDirect``; parameters through MAVSDK's ``Param`` plugin (float parameters, MAVLink's
PARAM_SET / PARAM_REQUEST_READ). MAVSDK retries each protocol step 5 times (fixed in MAVSDK); its timeout per step
is set here (``mavsdk_timeout``, default 1 s, longer than ArduSub's 1 s re-request so a lost item
is re-requested before MAVSDK counts a timeout). Whole transfers are retried by
:class:`MissionTransport`. MAVSDK offers no MISSION_WRITE_PARTIAL_LIST: use the pymavlink transport.

Beside another ground station (docs/transport.md): what goes through MavlinkDirect (MISSION_ACK,
used for clear, and COMMAND_ACK) is taken only when addressed to us or broadcast. MAVSDK's own
MissionRaw does not check target_system/target_component (MAVSDK's MavlinkMissionTransferClient
dispatches MISSION_ACK, MISSION_REQUEST(_INT), MISSION_COUNT and MISSION_ITEM_INT by message id
only; measured through MAVProxy, tests/transport/test_shared_link.py): a DENIED the vehicle sends
another ground station ends our upload with DENIED, and a MISSION_COUNT answering another's
download restarts our download at item 0 without forgetting the items it had. So a DENIED from
MissionRaw is looked up in the MISSION_ACKs seen here: addressed to us, the vehicle is busy
(back-off, :class:`~gbnn_mission.transport.base.BusyWait`, then MissionRaw again); addressed to
another, the vehicle still waits for our items, and the transport answers its requests itself
through MavlinkDirect to the end (a ``"retry"`` event). A download is cancelled and waited out when
a DENIED addressed to us arrives (MissionRaw's download ignores DENIED and would time out), and
the items of its last run are kept when another's MISSION_COUNT restarted it.
"""

from __future__ import annotations

import collections
import ctypes
import json
import logging
import math
import threading
import time
from typing import Sequence

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk, log_subscribe
from mavsdk.cmavsdk_loader import _cmavsdk_lib
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkMessage
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionPlan, MissionRaw, MissionRawResult
from mavsdk.plugins.param import Param, ParamError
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

M = mavlink
log = logging.getLogger(__name__)
STREAMS = ("HEARTBEAT", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "STATUSTEXT",
           "COMMAND_ACK", "HOME_POSITION", "MISSION_ACK", "OBSTACLE_DISTANCE", "MISSION_REQUEST",
           "MISSION_REQUEST_INT", "DISTANCE_SENSOR")
#: taken only when addressed to us (or broadcast, 0): behind a router every client sees them all
ADDRESSED = ("COMMAND_ACK", "MISSION_ACK", "MISSION_REQUEST", "MISSION_REQUEST_INT")
#: how long to wait for MavlinkDirect's copy of the DENIED that ended a MissionRaw upload
DENIED_LOOKUP_S = 0.3
#: MAVSDK results that are one MAVLink MISSION_RESULT; the others keep MAVSDK's name.
AS_MAVLINK = {"TOO_MANY_MISSION_ITEMS": "MAV_MISSION_NO_SPACE", "DENIED": "MAV_MISSION_DENIED",
              "INVALID_SEQUENCE": "MAV_MISSION_INVALID_SEQUENCE",
              "TRANSFER_CANCELLED": "MAV_MISSION_OPERATION_CANCELLED"}

_cmavsdk_lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
_cmavsdk_lib.mavsdk_set_timeout_s.restype = None


class _LogRoute:
    """MAVSDK's log into Python logging, each line at most once per ``quiet_s`` (then with how
    often it was repeated): while a link is down MAVSDK logs "Sending message failed" and
    "Connect error" at every try (dozens a second). One for the process, as MAVSDK's log
    subscription is."""

    def __init__(self, quiet_s: float = 5.0):
        self.quiet_s = quiet_s
        self.seen: dict[str, list] = {}  # message -> [when last logged, repeats since]
        self.lock = threading.Lock()

    def __call__(self, level, message, file, line) -> bool:
        import time
        lvl = {0: logging.DEBUG, 1: logging.DEBUG, 2: logging.WARNING}.get(int(level), logging.ERROR)
        now = time.monotonic()
        with self.lock:
            entry = self.seen.get(message)
            if entry is not None and now - entry[0] < self.quiet_s:
                entry[1] += 1
                return True
            repeats = entry[1] if entry is not None else 0
            if len(self.seen) > 256:
                self.seen.clear()
            self.seen[message] = [now, 0]
        log.log(lvl, "%s%s", message, f" (repeated {repeats} times)" if repeats else "")
        return True  # keep MAVSDK's own console output quiet; it goes to Python logging instead


_route_mavsdk_log = _LogRoute()


def _result_name(result: MissionRawResult) -> str:
    return AS_MAVLINK.get(result.name, result.name)


def _param_result(err: ParamError) -> str:
    """MAVSDK's ParamResult name of ``err`` (TIMEOUT, DOES_NOT_EXIST, WRONG_TYPE...)."""
    return getattr(err.result, "name", None) or str(err.result)


def _to_raw(it: MissionItem) -> RawItem:
    return RawItem(seq=it.seq, frame=it.frame, command=it.command, current=it.current, autocontinue=it.autocontinue,
                   param1=it.param1, param2=it.param2, param3=it.param3, param4=it.param4, x=it.x, y=it.y,
                   z=it.z, mission_type=it.mission_type)


def _from_raw(r) -> MissionItem:
    return MissionItem(seq=r.seq, frame=r.frame, command=r.command, param1=r.param1, param2=r.param2,
                       param3=r.param3, param4=r.param4, x=r.x, y=r.y, z=r.z, current=r.current,
                       autocontinue=r.autocontinue, mission_type=r.mission_type)


def _one_download(items: list[MissionItem]) -> list[MissionItem]:
    """The items of one download out of what MissionRaw returned. Behind a router MissionRaw also
    takes the MISSION_COUNT that answers another ground station's download: it starts again at
    item 0 without forgetting the items it had (measured: 70 items returned for a mission of 50).
    The run after the last restart is a whole download; raises RawFailure("MISMATCH") if there is
    none (the fetch then downloads again)."""
    if all(it.seq == k for k, it in enumerate(items)):
        return items
    last = max(k for k, it in enumerate(items) if it.seq == 0) if any(it.seq == 0 for it in items) else len(items)
    tail = items[last:]
    if tail and all(it.seq == k for k, it in enumerate(tail)):
        log.info("MissionRaw restarted its download %d item(s) in (another ground station's MISSION_COUNT); "
                 "kept the last %d", last, len(tail))
        return tail
    raise RawFailure("MISMATCH", f"MissionRaw returned items out of sequence ({[it.seq for it in items][:20]}...)")


class MavsdkTransport(MissionTransport):
    """Connect with MAVSDK to ``url`` (``tcpout://HOST:5760``, ``udpin://0.0.0.0:14550``, ...).

    Raises TransportError(call="connect") if the URL is refused or no autopilot appears within
    ``connect_timeout`` s. ``transfer_timeout`` bounds one upload/download in wall seconds (default:
    10 s + 50 ms an item). Other options: :class:`MissionTransport`.
    """

    name = "mavsdk"
    #: MAVSDK sends HEARTBEATs of its own as a ground station (Configuration): pausing ours
    #: leaves those, so a vehicle that still hears us keeps its GCS failsafe off
    pauses_heartbeats = False

    def __init__(self, url: str, *, connect_timeout: float = 10.0, mavsdk_timeout: float = 1.0,
                 transfer_timeout: float | None = None, **options):
        super().__init__(**options)
        self.url, self.transfer_timeout = url, transfer_timeout
        log_subscribe(_route_mavsdk_log)
        # sysid 255 (SYSID_MYGCS), not MAVSDK's ground-station default of 245: ArduSub's GCS
        # failsafe counts only the HEARTBEATs of sysid 255 and disarms 5 s after the last one. A
        # ground station's configuration with our ids set, not create_manual(): that takes the
        # component type from the compid, and for 195 MAVSDK would send HEARTBEATs of type
        # MAV_TYPE_ONBOARD_CONTROLLER (measured), which QGroundControl behind a router may take for
        # a vehicle of sysid 255; this way they are MAV_TYPE_GCS.
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        config.system_id, config.component_id = self.system_id, self.component_id
        #: every MISSION_ACK the vehicle sent, to whomever: (monotonic time, type, target sysid, compid)
        self._ack_log: collections.deque = collections.deque(maxlen=64)
        self._on_our_denied = None  # set while a download waits: a DENIED addressed to us ends it
        #: the mission requests and acks addressed to us: (number, monotonic time, "REQ", seq | "ACK", type)
        self._rx: collections.deque = collections.deque(maxlen=4096)
        self._rx_count = 0
        self._step_s = mavsdk_timeout  # one protocol step of our own (_finish_upload)
        self._mavsdk = Mavsdk(config)
        _cmavsdk_lib.mavsdk_set_timeout_s(self._mavsdk._handle, mavsdk_timeout)
        res = self._mavsdk.add_any_connection(url)
        if res != ConnectionResult.SUCCESS:
            self._mavsdk.destroy()
            raise TransportError(f"MAVSDK refused connection {url}: {res.name}", call="connect", result=res.name)
        system = self._mavsdk.first_autopilot(connect_timeout)
        if system is None:
            self._mavsdk.destroy()
            raise TransportError(f"no autopilot on {url} within {connect_timeout} s", call="connect", result="TIMEOUT")
        self._system = system
        self._raw = MissionRaw(system)
        self._direct = MavlinkDirect(system)
        self._param = Param(system)
        for name in STREAMS:
            self._direct.subscribe_message(name, self._on_direct)
        self._start_heartbeat()

    def _on_direct(self, msg, _user_data) -> None:
        if msg.system_id != self.target_system:
            return
        if msg.message_name == "HEARTBEAT" and msg.component_id != self.target_component:
            return
        fields = json.loads(msg.fields_json)
        if msg.message_name in ADDRESSED and not self._addressed_to_us(msg.message_name, fields):
            return
        self._on_message(msg.message_name, fields)

    def _addressed_to_us(self, name: str, f: dict) -> bool:
        ts, tc = f.get("target_system", 0), f.get("target_component", 0)
        ours = ts in (0, self.system_id) and tc in (0, self.component_id)
        if name == "MISSION_ACK":
            with self._cv:
                self._ack_log.append((time.monotonic(), f.get("type"), ts, tc))
                if ours:
                    self._rx_count += 1
                    self._rx.append((self._rx_count, time.monotonic(), "ACK", f.get("type")))
                self._cv.notify_all()
            hook = self._on_our_denied
            if ours and hook is not None and f.get("type") == M.MAV_MISSION_DENIED:
                hook()
        elif ours and name in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and f.get("mission_type", 0) == 0:
            with self._cv:
                self._rx_count += 1
                self._rx.append((self._rx_count, time.monotonic(), "REQ", f.get("seq")))
                self._cv.notify_all()
        return ours

    def _denied_since(self, t0: float) -> str | None:
        """Whose DENIED ended a MissionRaw transfer started at ``t0`` (MAVSDK ends on the first it
        gets): "us", or "SYSID/COMPID" of the ground station it was addressed to; None if
        MavlinkDirect showed none within DENIED_LOOKUP_S."""
        end = time.monotonic() + DENIED_LOOKUP_S
        with self._cv:
            while True:
                first = next(((ts, tc) for t, typ, ts, tc in self._ack_log
                              if t >= t0 and typ == M.MAV_MISSION_DENIED), None)
                if first is not None:
                    ours = first[0] in (0, self.system_id) and first[1] in (0, self.component_id)
                    return "us" if ours else f"{first[0]}/{first[1]}"
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)

    def _direct_send(self, name: str, fields: dict) -> None:
        try:
            self._direct.send_message(MavlinkMessage(message_name=name, target_system_id=self.target_system,
                                                     target_component_id=self.target_component,
                                                     fields_json=json.dumps(fields)))
        except Exception as err:  # MavlinkDirectError: the link is gone
            raise TransportError(f"MAVSDK could not send {name}: {err}", call=name, result="CONNECTION_ERROR") from err

    def _send_heartbeat(self) -> None:
        self._direct_send("HEARTBEAT", {"type": M.MAV_TYPE_GCS, "autopilot": M.MAV_AUTOPILOT_INVALID, "base_mode": 0,
                                        "custom_mode": 0, "system_status": M.MAV_STATE_ACTIVE, "mavlink_version": 3})

    def _send_command_long(self, command: int, params: Sequence[float]) -> None:
        fields = {"target_system": self.target_system, "target_component": self.target_component,
                  "command": command, "confirmation": 0}
        fields.update({f"param{i + 1}": float(p) for i, p in enumerate(params)})
        self._direct_send("COMMAND_LONG", fields)

    # -- parameters ------------------------------------------------------------------------------
    def _param_get(self, name: str) -> ParamReading:
        try:
            return ParamReading(name, float(self._param.get_param_float(name)), M.MAV_PARAM_TYPE_REAL32)
        except ParamError as err:
            if _param_result(err) != "WRONG_TYPE":
                raise RawFailure(_param_result(err), f"MAVSDK get_param_float({name}): {err}") from err
        try:  # an integer parameter (RNGFND1_TYPE is an INT8): MAVSDK reads it only as one
            return ParamReading(name, float(self._param.get_param_int(name)), M.MAV_PARAM_TYPE_INT32)
        except ParamError as err:
            raise RawFailure(_param_result(err), f"MAVSDK get_param_int({name}): {err}") from err

    def _param_set(self, name: str, value: float) -> None:
        try:
            self._param.set_param_float(name, float(value))
        except ParamError as err:
            raise RawFailure(_param_result(err), f"MAVSDK set_param_float({name}, {value:g}): {err}") from err

    def _close_link(self) -> None:
        self._mavsdk.destroy()

    # -- mission -------------------------------------------------------------------------------
    def _wait(self, start, cancel, n: int, call: str, *, end_on_denied: bool = False):
        """Run a MAVSDK async transfer and wait for its final callback, bounded. With
        ``end_on_denied`` a DENIED addressed to us cancels it: RawFailure("MAV_MISSION_DENIED")."""
        done = threading.Event()
        box = {}

        def finish(result, data=None):
            if result == MissionRawResult.NEXT:
                return
            box["result"], box["data"] = result, data
            done.set()

        def denied():
            box["denied"] = True
            done.set()

        if end_on_denied:
            self._on_our_denied = denied
        try:
            start(finish)
            timeout = self.transfer_timeout if self.transfer_timeout is not None else 10.0 + 0.05 * n
            finished = done.wait(timeout)
        finally:
            self._on_our_denied = None
        if not finished or "result" not in box:
            try:
                cancel()
            except Exception as err:  # MissionRawError: nothing left to cancel
                log.debug("cancel after timeout: %s", err)
            if box.get("denied"):
                raise RawFailure("MAV_MISSION_DENIED", f"{call}: the vehicle answered MAV_MISSION_DENIED (busy)")
            raise RawFailure("TIMEOUT", f"{call} did not finish within {timeout:.1f} s")
        if box["result"] != MissionRawResult.SUCCESS:
            raise RawFailure(_result_name(box["result"]), f"MAVSDK {call}: {box['result'].name}")
        return box["data"]

    def _send_mission(self, items: list[MissionItem], progress: ProgressFn | None) -> None:
        n = len(items)
        plan = MissionPlan([_to_raw(it) for it in items])

        def start(finish):
            def cb(result, data, _ud):
                if result == MissionRawResult.NEXT and progress:
                    progress(min(n, int(round(data.progress * (n + 1)))), n)
                finish(result)
            self._raw.upload_mission_with_progress_async(plan, cb)

        busy = self._busy_waiter("upload")
        while True:
            t0 = time.monotonic()
            try:
                self._wait(start, self._raw.cancel_mission_upload, n, "upload_mission")
                return
            except RawFailure as f:
                if f.result != "MAV_MISSION_DENIED":
                    raise
            whose = self._denied_since(t0)
            if whose in ("us", None):
                busy.pause("MissionRaw upload_mission: MAV_MISSION_DENIED" + (" addressed to us" if whose else ""))
                continue
            # MissionRaw took a DENIED meant for another ground station; the vehicle still waits
            # for our items: answer them ourselves (restarting instead, each restart ended again
            # at the other's next read: on the SITL 10 s without one upload done)
            self._event("retry", f"upload: MAVSDK's MissionRaw ended the upload on a MAV_MISSION_DENIED addressed "
                        f"to {whose}, not to us ({self.system_id}/{self.component_id}); answering the vehicle's "
                        f"requests through MavlinkDirect", call="upload", attempt=self._op_attempt,
                        result="MAV_MISSION_DENIED", addressed_to=whose)
            self._finish_upload(items, progress, t0)
            return

    def _finish_upload(self, items: list[MissionItem], progress: ProgressFn | None, t0: float) -> None:
        """Serve the rest of the upload begun at ``t0``, from the vehicle's last request: each
        MISSION_REQUEST(_INT) addressed to us gets its MISSION_ITEM_INT through MavlinkDirect, until
        the vehicle's final MISSION_ACK (an INVALID_SEQUENCE, an item that crossed a request, is
        ignored, as ArduPilot goes on)."""
        n, done = len(items), set()
        with self._cv:
            since = [e for e in self._rx if e[1] >= t0]
        reqs = [e for e in since if e[2] == "REQ"]
        if any(e[2] == "ACK" and e[3] == M.MAV_MISSION_ACCEPTED for e in since):
            return  # the DENIED came as our last item went: the vehicle took the upload
        pending = [e for e in since if e[0] >= reqs[-1][0]] if reqs else []
        cursor = since[-1][0] if since else self._rx_count
        last, tries = None, 0
        while True:
            for _, _, kind, value in pending:
                if kind == "ACK":
                    if value == M.MAV_MISSION_ACCEPTED:
                        return
                    if value in (M.MAV_MISSION_INVALID_SEQUENCE, M.MAV_MISSION_DENIED):
                        continue  # an item that crossed a request / a stale DENIED: ArduPilot goes on
                    raise RawFailure(enum_name("MAV_MISSION_RESULT", value), f"refused at item {max(done, default=0)}")
                if 0 <= value < n:
                    tries = 0
                    if value not in done:
                        done.add(value)
                        if progress:
                            progress(len(done), n)
                    last = value
                    self._send_item(items[value])
            with self._cv:
                end = time.monotonic() + self._step_s
                while self._rx_count <= cursor and (left := end - time.monotonic()) > 0:
                    self._cv.wait(left)
                pending = [e for e in self._rx if e[0] > cursor]
                cursor = self._rx_count
            if not pending:
                tries += 1
                if tries > 5:
                    raise RawFailure("TIMEOUT", f"the vehicle went silent after item {max(done, default=0)} "
                                                f"({len(done)}/{n} sent) while we answered it through MavlinkDirect")
                if last is not None:
                    self._send_item(items[last])

    def _send_item(self, it: MissionItem) -> None:
        # a NaN goes as JSON null: MavlinkDirect refuses NaN, and sends null as NaN (measured)
        p = {f"param{i}": None if math.isnan(v) else v
             for i, v in enumerate((it.param1, it.param2, it.param3, it.param4), start=1)}
        self._direct_send("MISSION_ITEM_INT", {
            "target_system": self.target_system, "target_component": self.target_component, "seq": it.seq,
            "frame": it.frame, "command": it.command, "current": it.current, "autocontinue": it.autocontinue,
            **p, "x": it.x, "y": it.y, "z": None if math.isnan(it.z) else it.z,
            "mission_type": M.MAV_MISSION_TYPE_MISSION})

    def _fetch_mission(self, timeout: float) -> list[MissionItem]:
        end = time.monotonic() + timeout
        busy = self._busy_waiter("download")
        while True:
            try:
                data = self._wait(lambda finish: self._raw.download_mission_async(lambda r, d, _u: finish(r, d)),
                                  self._raw.cancel_mission_download, 0, "download_mission", end_on_denied=True)
                return _one_download([_from_raw(r) for r in data])
            except RawFailure as f:
                if f.result == "MAV_MISSION_DENIED":
                    busy.pause("MAV_MISSION_DENIED to our read", deadline=end)
                    continue
                if time.monotonic() > end:
                    raise
                self._event("retry", f"download: {f.detail or f.result}; trying again", call="download",
                            attempt=self._op_attempt, result=f.result)
                self._closed.wait(0.05)  # a MissionRaw that fails at once is not asked in a tight loop

    def _clear_mission(self) -> None:
        # MISSION_CLEAR_ALL itself (through MavlinkDirect), so that ArduSub can refuse it mid-mission
        # as it does; MissionRaw.clear_mission is not used for that reason.
        for _ in range(self.command_retries):
            with self._cv:
                n = len(self._mission_acks)
            self._direct_send("MISSION_CLEAR_ALL", {"target_system": self.target_system,
                                                    "target_component": self.target_component,
                                                    "mission_type": M.MAV_MISSION_TYPE_MISSION})
            end = time.monotonic() + self.command_timeout
            with self._cv:
                while len(self._mission_acks) == n and (left := end - time.monotonic()) > 0:
                    self._cv.wait(left)
                if len(self._mission_acks) > n:
                    result = self._mission_acks[n]
                    if result == M.MAV_MISSION_ACCEPTED:
                        return
                    raise RawFailure(enum_name("MAV_MISSION_RESULT", result), "MISSION_CLEAR_ALL refused")
        raise RawFailure("TIMEOUT", "no MISSION_ACK for MISSION_CLEAR_ALL")

    def _send_partial(self, start: int, items: list[MissionItem]) -> None:
        raise RawFailure("UNSUPPORTED", "MAVSDK has no MISSION_WRITE_PARTIAL_LIST")

    def write_partial(self, start: int, items) -> None:
        """Not offered by MAVSDK: raises TransportError(result="UNSUPPORTED") without touching the
        vehicle. Connect with ``transport="pymavlink"`` for partial writes."""
        raise TransportError("MAVSDK offers no MISSION_WRITE_PARTIAL_LIST; connect with transport='pymavlink' "
                             "to replace a range of items", call="write_partial", result="UNSUPPORTED")
