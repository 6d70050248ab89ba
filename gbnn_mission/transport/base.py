"""The one small interface both transports implement, and the logic they share.

A transport connects to one vehicle, keeps a ground-station HEARTBEAT going in the background
(ArduSub's GCS failsafe disarms after 5 s without one), tracks the vehicle's state from what it
streams, and does the mission work: upload (always verified by read-back), download, clear,
partial write, set-current, arm, mode, start; and parameters (set, always verified by a separate
read-back: :meth:`MissionTransport.set_param`). Every wait is bounded; every failure raises
:class:`TransportError` with the call and the MAVLink result, and after a failed write the
transport downloads what is on the vehicle into ``on_vehicle`` (ArduPilot uploads are not atomic).
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import MISSION_TYPE, Mission, MissionItem
from gbnn_mission.transport.verify import differences

ProgressFn = Callable[[int, int], None]
log = logging.getLogger(__name__)


#: Our ground station's MAVLink ids, on both transports (configurable: ``system_id``,
#: ``component_id``). The sysid stays 255: ArduSub's GCS failsafe counts only the HEARTBEATs of
#: SYSID_MYGCS (255 by default; spec/ardusub.md), so a link of any other sysid (MAVSDK's
#: ground-station default is 245) lets the vehicle disarm 5 s after the last ground station left.
#: The component id is our own, 195 (MAV_COMP_ID_PATHPLANNER: what this program is), so that beside
#: QGroundControl or Mission Planner (255/190, MAV_COMP_ID_MISSIONPLANNER) and MAVProxy (255/230)
#: the vehicle can tell us apart: ArduPilot addresses every mission reply, DENIED included, to the
#: requester's sysid/compid, and behind a router every client sees every reply (docs/transport.md).
#: With 190 the vehicle could not (issue 22: QGroundControl got our upload requests, we its DENIEDs).
GCS_SYSID, GCS_COMPID = 255, mavlink.MAV_COMP_ID_PATHPLANNER


class ArduSubMode(enum.IntEnum):
    """ArduSub's custom modes (pymavlink's SUB_MODE_* values)."""
    STABILIZE = mavlink.SUB_MODE_STABILIZE
    ACRO = mavlink.SUB_MODE_ACRO
    ALT_HOLD = mavlink.SUB_MODE_ALT_HOLD
    AUTO = mavlink.SUB_MODE_AUTO
    GUIDED = mavlink.SUB_MODE_GUIDED
    CIRCLE = mavlink.SUB_MODE_CIRCLE
    SURFACE = mavlink.SUB_MODE_SURFACE
    POSHOLD = mavlink.SUB_MODE_POSHOLD
    MANUAL = mavlink.SUB_MODE_MANUAL


def enum_name(enum_type: str, value: int) -> str:
    """``MAV_MISSION_NO_SPACE`` for (``"MAV_MISSION_RESULT"``, 4); the number if unknown."""
    entry = mavlink.enums.get(enum_type, {}).get(value)
    return entry.name if entry is not None else f"{enum_type}({value})"


@dataclass(frozen=True)
class VehicleStatus:
    """What the vehicle last said about itself (``None``: not heard yet).

    ``z`` is metres relative to home (negative below the surface); ``vn``/``ve`` are the reported
    ground velocity north/east in m/s (GLOBAL_POSITION_INT vx, vy) and ``fix_time_s`` the vehicle's
    clock at that fix (time_boot_ms, simulated seconds on a SITL); ``mission_total`` excludes home;
    ``mission_state`` is a MISSION_STATE value (3 active, 5 complete).

    ``armed`` and ``mode`` are the vehicle's HEARTBEAT, or its ACCEPTED COMMAND_ACK of our own
    arm or mode command when that came later: the ACK is sent after the change, so on an ordered
    link nothing older can follow it, while the next HEARTBEAT may be a second away (1 Hz).
    """
    armed: bool | None = None
    mode: int | None = None
    lat: float | None = None
    lon: float | None = None
    z: float | None = None
    heading_deg: float | None = None
    vn: float | None = None
    ve: float | None = None
    fix_time_s: float | None = None
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_state: int | None = None
    home: tuple[float, float, float] | None = None
    updated: float = 0.0
    #: HEARTBEATs received from the vehicle since connecting, and (monotonic) when the last came
    heartbeats: int = 0
    heartbeat_at: float | None = None
    texts: tuple[str, ...] = field(default=(), repr=False)
    #: the downward rangefinder (DISTANCE_SENSOR of orientation MAV_SENSOR_ROTATION_PITCH_270, or
    #: ArduPilot's RANGEFINDER): the distance it reads (m; beyond ``rangefinder_max_m`` it sees
    #: no seabed), its range as it reports it (None from RANGEFINDER), and (monotonic) when it came
    rangefinder_m: float | None = None
    rangefinder_min_m: float | None = None
    rangefinder_max_m: float | None = None
    rangefinder_at: float | None = None

    def with_fields(self, change: dict) -> "VehicleStatus":
        """A copy with ``change`` (field name -> value): ``dataclasses.replace`` without its
        per-field checks and ``__init__`` (15 frozen fields: 13 us against 3 us), for the reader
        thread's every message. Only the names of fields may be given."""
        new = object.__new__(VehicleStatus)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(change)
        return new

    @property
    def speed_m_s(self) -> float | None:
        """Horizontal speed the vehicle reports (m/s), None before the first fix."""
        return None if self.vn is None or self.ve is None else (self.vn ** 2 + self.ve ** 2) ** 0.5

    @property
    def mode_name(self) -> str:
        try:
            return ArduSubMode(self.mode).name
        except ValueError:
            return str(self.mode)


@dataclass(frozen=True)
class ParamReading:
    """One parameter as the vehicle reported it (PARAM_VALUE): ``type`` is a MAV_PARAM_TYPE."""
    name: str
    value: float
    type: int = mavlink.MAV_PARAM_TYPE_REAL32

    @property
    def type_name(self) -> str:
        return enum_name("MAV_PARAM_TYPE", self.type)


def param_matches(sent: float, got: ParamReading) -> bool:
    """True if the vehicle's ``got`` is ``sent`` as its type stores it: a REAL32 within a few
    float32 steps (150.4 comes back 150.39999389648438), an integer type exactly once rounded."""
    if got.type in (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_REAL64):
        return abs(got.value - sent) <= 4 * 2.0 ** -23 * max(1.0, abs(sent))
    return round(sent) == got.value


class RawFailure(Exception):
    """A mission transfer failed below the shared logic; ``result`` is the MAVLink/MAVSDK name."""

    def __init__(self, result: str, detail: str = ""):
        super().__init__(detail or result)
        self.result, self.detail = result, detail


#: Results worth another attempt: the link lost or doubled something. A vehicle's refusal is final.
#: MAV_MISSION_DENIED is not among them: a DENIED addressed to us means the vehicle is busy with
#: another ground station's transfer, and the transports wait that out themselves (``busy_timeout``,
#: past ArduPilot's 8 s timeout of an abandoned upload) without using up these attempts; a DENIED
#: that reaches :meth:`MissionTransport.upload` is a vehicle that stayed busy longer than that.
RETRYABLE = {"TIMEOUT", "MAV_MISSION_OPERATION_CANCELLED", "MAV_MISSION_INVALID_SEQUENCE", "MISMATCH",
             "CANCELLED", "TRANSFER_CANCELLED", "INVALID_SEQUENCE", "NO_SYSTEM", "BUSY", "UNKNOWN"}

#: The busy back-off: the first wait after a DENIED addressed to us, doubled up to BUSY_MAX_S.
BUSY_FIRST_S, BUSY_MAX_S = 0.05, 1.0

EventFn = Callable[..., None]


class BusyWait:
    """The back-off of one operation while the vehicle answers MAV_MISSION_DENIED addressed to us:
    ArduPilot refuses a MISSION_COUNT of another sysid/compid, and every MISSION_REQUEST_LIST or
    MISSION_REQUEST_INT, while an upload is in progress (a live one, or an abandoned one until its
    8 s timeout). Waits of 0.05 s doubling to 1 s, until ``busy_timeout`` s have passed since the
    first; each is reported as a ``"busy"`` event."""

    def __init__(self, transport: "MissionTransport", call: str):
        self.transport, self.call = transport, call
        self.first: float | None = None
        self.n = 0

    def pause(self, detail: str, *, deadline: float | None = None) -> None:
        """Wait one back-off; raises RawFailure("MAV_MISSION_DENIED") once the vehicle has been
        busy for ``busy_timeout`` s (or ``deadline``, a monotonic time, would be passed)."""
        t = self.transport
        now = time.monotonic()
        if self.first is None:
            self.first = now
        busy_for = now - self.first
        left = t.busy_timeout - busy_for
        if deadline is not None:
            left = min(left, deadline - now)
        if left <= 0 or t._closed.is_set():
            raise RawFailure("MAV_MISSION_DENIED", f"the vehicle stayed busy with another transfer for "
                             f"{busy_for:.1f} s ({self.n} waits; {detail}); is another ground station "
                             f"uploading a mission?")
        delay = min(BUSY_FIRST_S * 2 ** self.n, BUSY_MAX_S, left)
        self.n += 1
        t._event("busy", f"{self.call}: the vehicle is busy with another transfer ({detail}); waiting "
                 f"{delay:.2f} s (wait {self.n}, busy for {busy_for:.2f} s)", call=self.call,
                 attempt=t._op_attempt, result="MAV_MISSION_DENIED", busy_wait=self.n, wait_s=round(delay, 3))
        t._closed.wait(delay)


class MissionTransport(ABC):
    """Talk to one ArduSub vehicle. Use as a context manager, or call :meth:`close`.

    Options (keyword-only, shared by both transports): ``attempts`` (whole-transfer attempts on a
    lossy link, default 4), ``command_timeout`` (s per COMMAND_LONG try, 1.0), ``command_retries``
    (5), ``readback_timeout`` (s for the download after a failure: over the vehicle's 8 s upload
    timeout, default 12), ``heartbeat_hz`` (2; at speed-up N keep it above N/5), ``system_id`` and
    ``component_id`` (the ids we speak as: :data:`GCS_SYSID`, :data:`GCS_COMPID`),
    ``busy_timeout`` (s to wait, with a short back-off, while the vehicle answers DENIED because
    another ground station's transfer is in progress: 10, past ArduPilot's 8 s timeout of an
    abandoned upload). Mission messages and COMMAND_ACKs addressed to another sysid/compid (not
    0, broadcast) are not ours and are ignored. Every retry and busy wait is reported to the
    listeners of :meth:`add_event_listener`.
    """

    name = "base"
    #: :attr:`heartbeats_paused` stops every HEARTBEAT the vehicle gets from this link
    pauses_heartbeats = True

    def __init__(self, *, attempts: int = 4, command_timeout: float = 1.0, command_retries: int = 5,
                 readback_timeout: float = 12.0, heartbeat_hz: float = 2.0, target_system: int = 1,
                 target_component: int = 1, system_id: int = GCS_SYSID, component_id: int = GCS_COMPID,
                 busy_timeout: float = 10.0, link_timeout_s: float = 3.0, reconnect_max_s: float = 4.0,
                 reconnect: bool = True):
        self.link_timeout_s, self.reconnect_max_s, self.reconnect = link_timeout_s, reconnect_max_s, reconnect
        #: (monotonic) since when the link is lost (no HEARTBEAT for link_timeout_s), None while up
        self.lost_since: float | None = None
        #: True: no HEARTBEAT is sent (a fleet vehicle out for its silence: its own GCS failsafe
        #: then fires even when only its downlink is lost); the link is still read
        self.heartbeats_paused = False
        #: times the link was lost and heard again
        self.reconnects = 0
        self._link_thread: threading.Thread | None = None
        self.attempts, self.command_timeout, self.command_retries = attempts, command_timeout, command_retries
        self.readback_timeout, self.heartbeat_hz = readback_timeout, heartbeat_hz
        self.target_system, self.target_component = target_system, target_component
        for what, v in (("system_id", system_id), ("component_id", component_id)):
            if not 1 <= int(v) <= 255:
                raise TransportError(f"{what} {v!r}: a MAVLink id is 1-255 (0 is broadcast)", call="connect",
                                     result="INVALID_ARGUMENT")
        self.system_id, self.component_id, self.busy_timeout = int(system_id), int(component_id), busy_timeout
        self._event_listeners: list[EventFn] = []
        self._op_attempt = 1  # the whole-transfer attempt in progress (for the events)
        self._cv = threading.Condition()
        self._status = VehicleStatus()
        self._reached: list[int] = []
        self._texts: list[str] = []
        self._acks: list[tuple[int, int]] = []
        self._mission_acks: list[int] = []
        self._param_values: list[ParamReading] = []
        self._closed = threading.Event()
        self._hb_thread: threading.Thread | None = None
        self._listeners: list[Callable[[str, dict], None]] = []
        #: command -> the state change its ACCEPTED ACK confirms (our arm and mode commands)
        self._effects: dict[int, dict] = {}

    def add_listener(self, fn: Callable[[str, dict], None]) -> None:
        """Call ``fn(name, fields)`` for every message the vehicle streams (on the reader thread:
        keep it quick). The replanning service takes OBSTACLE_DISTANCE this way."""
        self._listeners.append(fn)

    # -- retry events --------------------------------------------------------------------------
    def add_event_listener(self, fn: EventFn) -> None:
        """Call ``fn(kind, message, **fields)`` for every retry and busy wait, on the calling thread:
        ``kind`` is ``"retry"`` (a whole transfer tried again, or MAVSDK's transfer restarted) or
        ``"busy"`` (a back-off while the vehicle is busy with another ground station's transfer);
        ``fields`` carry ``call`` (upload, download...), ``attempt`` (the whole-transfer attempt,
        from 1), ``result`` (the MAVLink/MAVSDK result) and, for a busy wait, ``busy_wait`` (its
        number) and ``wait_s``. The service writes them to its event log; the upload CLI prints them.

        >>> link.add_event_listener(lambda kind, msg, **f: print(kind, msg))   # doctest: +SKIP
        """
        self._event_listeners.append(fn)

    def _event(self, kind: str, message: str, **fields) -> None:
        for fn in self._event_listeners:
            try:
                fn(kind, message, **fields)
            except Exception:  # a broken event log must not fail the vehicle's transfer
                log.exception("event listener %r failed on %s: %s", fn, kind, message)

    def _busy_waiter(self, call: str) -> "BusyWait":
        return BusyWait(self, call)

    # -- implementation hooks ------------------------------------------------------------------
    @abstractmethod
    def _send_mission(self, items: list[MissionItem], progress: ProgressFn | None) -> None:
        """Upload ``items`` (seq 0..N-1); raise :class:`RawFailure` on failure."""

    @abstractmethod
    def _fetch_mission(self, timeout: float) -> list[MissionItem]:
        """Download the stored mission (item 0 home); raise :class:`RawFailure` on failure."""

    @abstractmethod
    def _clear_mission(self) -> None:
        """MISSION_CLEAR_ALL; raise :class:`RawFailure` on failure."""

    @abstractmethod
    def _send_partial(self, start: int, items: list[MissionItem]) -> None:
        """MISSION_WRITE_PARTIAL_LIST for seq start..start+len-1; raise :class:`RawFailure`."""

    @abstractmethod
    def _param_get(self, name: str) -> ParamReading:
        """PARAM_REQUEST_READ ``name`` (bounded retries); raise :class:`RawFailure` (result
        ``TIMEOUT`` when the vehicle never answers: ArduPilot is silent for an unknown name)."""

    @abstractmethod
    def _param_set(self, name: str, value: float) -> None:
        """PARAM_SET ``name`` to ``value`` as a REAL32 until the vehicle echoes a PARAM_VALUE for it
        (bounded retries); raise :class:`RawFailure`."""

    @abstractmethod
    def _send_command_long(self, command: int, params: Sequence[float]) -> None:
        """Send one COMMAND_LONG to the vehicle (the ACK arrives through :meth:`_on_message`)."""

    @abstractmethod
    def _send_heartbeat(self) -> None:
        """Send one ground-station HEARTBEAT."""

    @abstractmethod
    def _close_link(self) -> None:
        """Release the connection."""

    # -- messages from the vehicle -------------------------------------------------------------
    def _on_message(self, name: str, f: dict) -> None:
        """Feed one message from the vehicle (fields by MAVLink name) into the tracked state."""
        for fn in self._listeners:
            fn(name, f)
        with self._cv:
            # one new status per message, made by with_fields (replace() was most of this call's
            # cost, at 10 messages per simulated second of a sped-up vehicle)
            if name == "HEARTBEAT":
                change = dict(armed=bool(f["base_mode"] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED), mode=f["custom_mode"],
                              heartbeats=self._status.heartbeats + 1, heartbeat_at=time.monotonic())
            elif name == "GLOBAL_POSITION_INT":
                change = dict(lat=f["lat"] / 1e7, lon=f["lon"] / 1e7, z=f["relative_alt"] / 1000,
                              heading_deg=f["hdg"] / 100 if f["hdg"] != 65535 else None,
                              vn=f["vx"] / 100, ve=f["vy"] / 100, fix_time_s=f["time_boot_ms"] / 1000)
            elif name == "MISSION_CURRENT":
                change = dict(mission_seq=f["seq"], mission_total=f.get("total"), mission_state=f.get("mission_state"))
            elif name == "HOME_POSITION":
                change = dict(home=(f["latitude"] / 1e7, f["longitude"] / 1e7, f["altitude"] / 1000))
            elif name == "DISTANCE_SENSOR":
                if f["orientation"] != mavlink.MAV_SENSOR_ROTATION_PITCH_270:
                    return  # not looking down at the seabed
                change = dict(rangefinder_m=f["current_distance"] / 100, rangefinder_min_m=f["min_distance"] / 100,
                              rangefinder_max_m=f["max_distance"] / 100, rangefinder_at=time.monotonic())
            elif name == "RANGEFINDER":
                change = dict(rangefinder_m=float(f["distance"]), rangefinder_at=time.monotonic())
            elif name == "MISSION_ITEM_REACHED":
                self._reached.append(f["seq"])
                change = {}
            elif name == "STATUSTEXT":
                text = f["text"]
                text = text.decode(errors="replace") if isinstance(text, (bytes, bytearray)) else str(text)
                self._texts.append(text.rstrip("\x00"))
                change = dict(texts=tuple(self._texts[-10:]))
            elif name == "COMMAND_ACK":
                self._acks.append((f["command"], f["result"]))
                effect = self._effects.pop(f["command"], None)
                change = dict(effect) if effect and f["result"] == mavlink.MAV_RESULT_ACCEPTED else {}
            elif name == "MISSION_ACK":
                self._mission_acks.append(f["type"])
                change = {}
            elif name == "PARAM_VALUE":
                pid = f["param_id"]
                pid = pid.decode(errors="replace") if isinstance(pid, (bytes, bytearray)) else str(pid)
                self._param_values.append(ParamReading(pid.rstrip("\x00"), float(f["param_value"]),
                                                       int(f["param_type"])))
                change = {}
            else:
                return
            change["updated"] = time.monotonic()
            self._status = self._status.with_fields(change)
            self._cv.notify_all()

    # -- state ---------------------------------------------------------------------------------
    def status(self) -> VehicleStatus:
        """The vehicle's last reported state."""
        with self._cv:
            return self._status

    def reached(self) -> list[int]:
        """Every MISSION_ITEM_REACHED seq received since connecting, in order. Not proof of
        progress on its own: a disarmed ArduSub in AUTO reports all remaining items at once."""
        with self._cv:
            return list(self._reached)

    def statustexts(self) -> list[str]:
        with self._cv:
            return list(self._texts)

    def wait_status(self, predicate: Callable[[VehicleStatus], bool], timeout: float) -> VehicleStatus:
        """Wait (bounded) until ``predicate(status)``; raises TransportError(result="TIMEOUT")."""
        end = time.monotonic() + timeout
        with self._cv:
            while not predicate(self._status):
                left = end - time.monotonic()
                if left <= 0:
                    raise TransportError(f"vehicle state did not reach the expected condition within {timeout} s "
                                         f"(last: {self._status})", call="wait_status", result="TIMEOUT")
                self._cv.wait(left)
            return self._status

    # -- heartbeat -----------------------------------------------------------------------------
    def _start_heartbeat(self) -> None:
        def beat() -> None:
            period = 1.0 / self.heartbeat_hz
            while not self._closed.wait(period):
                if self.heartbeats_paused:
                    continue
                try:
                    self._send_heartbeat()
                except (OSError, TransportError):
                    if self._closed.is_set():
                        return
        self._send_heartbeat()
        self._hb_thread = threading.Thread(target=beat, name=f"{self.name}-heartbeat", daemon=True)
        self._hb_thread.start()
        self._link_thread = threading.Thread(target=self._supervise, name=f"{self.name}-link", daemon=True)
        self._link_thread.start()

    # -- link supervision ----------------------------------------------------------------------
    def _reopen(self) -> bool:
        """Open the connection again after the link was lost; False if the transport has nothing to
        do (MAVSDK reconnects a TCP link by itself). Raises OSError/TransportError on failure."""
        return False

    def link_lost(self) -> bool:
        """True while the link is lost: no HEARTBEAT from the vehicle for ``link_timeout_s``."""
        return self.lost_since is not None

    def _supervise(self) -> None:
        """Declare the link lost after ``link_timeout_s`` without a HEARTBEAT (an event, and
        :meth:`link_lost`), reopen it with a back-off (0.5 s doubling to ``reconnect_max_s``), and
        declare it restored at the first HEARTBEAT after that (an event; :attr:`reconnects`)."""
        opened = time.monotonic()
        backoff, next_try, tries = 0.5, 0.0, 0
        while not self._closed.wait(0.1):
            now = time.monotonic()
            with self._cv:
                heard = self._status.heartbeat_at
            if self.lost_since is None:
                if now - (heard if heard is not None else opened) <= self.link_timeout_s:
                    continue
                self.lost_since, backoff, next_try, tries = now, 0.5, now, 0
                silent = now - heard if heard is not None else now - opened
                log.warning("%s: link lost (no HEARTBEAT for %.1f s)", self.name, silent)
                self._event("link-lost", f"no HEARTBEAT from the vehicle for {silent:.1f} s (link_timeout_s "
                            f"{self.link_timeout_s:g}); reconnecting", silent_s=round(silent, 2))
                with self._cv:
                    self._cv.notify_all()
            elif heard is not None and heard > self.lost_since:
                lost_for = now - self.lost_since
                with self._cv:
                    self.lost_since = None
                    self.reconnects += 1
                    self._cv.notify_all()
                log.warning("%s: link restored after %.1f s", self.name, lost_for)
                self._event("link-restored", f"the vehicle is heard again, {lost_for:.1f} s after the link was "
                            f"declared lost ({tries} reconnect attempt(s))", lost_s=round(lost_for, 2))
            elif self.reconnect and now >= next_try:
                tries += 1
                try:
                    opened_one = self._reopen()
                except (OSError, ValueError, TransportError) as err:
                    log.debug("%s: reconnect attempt %d: %s", self.name, tries, err)
                    opened_one = False
                # a connection just opened gets at least 1.5 s for the vehicle's first HEARTBEAT (1 Hz)
                next_try = now + (max(backoff, 1.5) if opened_one else backoff)
                backoff = min(backoff * 2, self.reconnect_max_s)

    def close(self) -> None:
        """Stop the heartbeat and release the link (idempotent)."""
        if self._closed.is_set():
            return
        self._closed.set()
        if self._hb_thread is not None:
            self._hb_thread.join(2.0)
        if self._link_thread is not None:
            self._link_thread.join(2.0)
        self._close_link()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- mission -------------------------------------------------------------------------------
    @staticmethod
    def prepare(mission: Mission) -> list[MissionItem]:
        """MAVSDK's rules, applied for both transports: seq 0..N-1, current only on item 0, one type."""
        if not len(mission):
            raise TransportError(f"{mission.name}: nothing to upload (no items; item 0 must be home)",
                                 call="upload", result="NO_MISSION_AVAILABLE")
        return [replace(it, seq=i, current=1 if i == 0 else 0, mission_type=MISSION_TYPE)
                for i, it in enumerate(mission.items)]

    def download(self) -> Mission:
        """The mission stored on the vehicle (item 0 is its home)."""
        try:
            items = self._fetch_mission(self.readback_timeout)
        except RawFailure as f:
            raise TransportError(f"download failed: {f.result} {f.detail}".strip(), call="download",
                                 result=f.result) from f
        return Mission.from_items(items, name="on-vehicle")

    def _after_failure(self) -> tuple[Mission | None, str]:
        try:
            on = self.download()
            return on, f"the vehicle now holds {len(on)} items (home + {len(on) - 1})"
        except TransportError as err:
            return None, f"what is on the vehicle could not be read back ({err.result})"

    def upload(self, mission: Mission, *, progress: ProgressFn | None = None) -> Mission:
        """Upload, then read back and compare; returns the read-back mission.

        Link failures (timeouts, cancels, a read-back mismatch) are retried ``attempts`` times in
        all; a refusal by the vehicle (NO_SPACE, UNSUPPORTED_FRAME, ERROR...) is not. An upload whose
        final ACK was lost but whose read-back matches is a success: the read-back is the proof. A
        vehicle busy with another ground station's transfer is waited for (``busy_timeout``) inside
        an attempt, not counted as one. Each new attempt is reported as a ``"retry"`` event.

        Raises:
            TransportError: with ``result`` the MAVLink/MAVSDK result and ``on_vehicle`` what the
                vehicle holds after the failure (None if it could not be read).
        """
        items = self.prepare(mission)
        sent = Mission(tuple(items), name=mission.name)
        result, detail = "", ""
        on_vehicle = None
        try:
            for attempt in range(1, self.attempts + 1):
                self._op_attempt = attempt
                if attempt > 1:
                    self._event("retry", f"upload of {mission.name!r}: attempt {attempt - 1} of {self.attempts} "
                                f"failed ({result}{': ' + detail if detail else ''}); trying again", call="upload",
                                attempt=attempt, result=result)
                try:
                    self._send_mission(items, progress)
                    result = ""
                except RawFailure as f:
                    result, detail = f.result, f.detail
                try:
                    on_vehicle = Mission.from_items(self._fetch_mission(self.readback_timeout), name="on-vehicle")
                except RawFailure as f:
                    on_vehicle = None
                    if not result:
                        result, detail = f.result, f"read-back failed: {f.detail}"
                if on_vehicle is not None:
                    diffs = differences(sent, on_vehicle)
                    if not diffs:
                        return on_vehicle
                    if not result:
                        result, detail = "MISMATCH", "; ".join(diffs)
                if result not in RETRYABLE:
                    break
        finally:
            self._op_attempt = 1
        where = (f"the vehicle now holds {len(on_vehicle)} items (home + {len(on_vehicle) - 1})"
                 if on_vehicle is not None else "what is on the vehicle could not be read back")
        raise TransportError(f"upload of {mission.name!r} ({len(items)} items incl. home) failed after "
                             f"{attempt} attempt(s): {result}{': ' + detail if detail else ''}; {where}",
                             call="upload", result=result, on_vehicle=on_vehicle)

    def write_partial(self, start: int, items: Sequence[MissionItem]) -> Mission:
        """Replace items ``start..start+len(items)-1`` in place (MISSION_WRITE_PARTIAL_LIST), verify
        them by read-back and return the whole read-back mission. ``start == count`` appends one."""
        if start < 1:
            raise TransportError(f"write_partial start {start}: item 0 is home; start at 1 or later",
                                 call="write_partial", result="INVALID_ARGUMENT")
        if not items:
            raise TransportError("write_partial: no items given", call="write_partial", result="INVALID_ARGUMENT")
        new = [replace(it, seq=start + i, current=0, mission_type=MISSION_TYPE) for i, it in enumerate(items)]
        try:
            self._send_partial(start, new)
            result = ""
        except RawFailure as f:
            result, detail = f.result, f.detail
        on, where = self._after_failure()
        if not result and on is not None:
            expected = list(on.items)
            if len(expected) >= start + len(new):
                expected[start:start + len(new)] = new
                # only the written items: the others are read-back forms already (re-converting
                # them is not idempotent, e.g. a z of -8.18 would be expected back as -8.17)
                diffs = differences(Mission(tuple(expected[:len(on)]), name="expected"), on,
                                    seqs=range(start, start + len(new)))
                if not diffs:
                    return on
                result, detail = "MISMATCH", "; ".join(diffs)
            else:
                result, detail = "MISMATCH", f"only {len(on)} items on the vehicle after writing up to {start + len(new) - 1}"
        elif not result:
            result, detail = "TIMEOUT", "no read-back"
        raise TransportError(f"partial write of items {start}..{start + len(new) - 1} failed: {result}"
                             f"{': ' + detail if detail else ''}; {where}", call="write_partial",
                             result=result, on_vehicle=on)

    def clear(self) -> None:
        """Remove every item but home (MISSION_CLEAR_ALL; ArduSub refuses it mid-mission when armed)."""
        try:
            self._clear_mission()
        except RawFailure as f:
            on, where = self._after_failure()
            raise TransportError(f"clear failed: {f.result} (ArduSub refuses it while armed mid-mission); "
                                 f"{where}", call="clear", result=f.result, on_vehicle=on) from f

    # -- parameters ----------------------------------------------------------------------------
    def _await_param(self, name: str, since: int, timeout: float) -> ParamReading | None:
        """The first PARAM_VALUE for ``name`` received after the first ``since`` ones (bounded)."""
        end = time.monotonic() + timeout
        with self._cv:
            while True:
                for r in self._param_values[since:]:
                    if r.name == name:
                        return r
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)

    def _param_mark(self) -> int:
        with self._cv:
            return len(self._param_values)

    def get_param(self, name: str) -> ParamReading:
        """Read parameter ``name`` from the vehicle (PARAM_REQUEST_READ / PARAM_VALUE).

        Raises:
            TransportError: call ``get_param(NAME)``, result ``TIMEOUT`` if the vehicle never
                answered (ArduPilot sends nothing for a name it does not have).
        """
        try:
            return self._param_get(name)
        except RawFailure as f:
            raise TransportError(f"reading parameter {name} failed: {f.result} ({f.detail or 'no detail'}); "
                                 f"check the name exists on this firmware (e.g. in QGroundControl's parameter "
                                 f"list)", call=f"get_param({name})", result=f.result) from f

    def set_param(self, name: str, value: float) -> ParamReading:
        """Set parameter ``name`` (a float, sent as REAL32) and read it back; returns the read-back.

        The read-back is a separate PARAM_REQUEST_READ after the PARAM_SET was echoed, and must
        equal ``value`` as the parameter's type stores it (:func:`param_matches`).

        Raises:
            TransportError: call ``set_param(NAME)``; result the MAVLink/MAVSDK result (``TIMEOUT``,
                ``DOES_NOT_EXIST``...) or ``MISMATCH`` if the vehicle reports another value
                (the message says which).
        """
        call = f"set_param({name})"
        try:
            self._param_set(name, value)
            got = self._param_get(name)
        except RawFailure as f:
            raise TransportError(f"setting parameter {name} to {value:g} failed: {f.result} "
                                 f"({f.detail or 'no detail'}); what the vehicle holds for it is not known",
                                 call=call, result=f.result) from f
        if not param_matches(value, got):
            raise TransportError(f"setting parameter {name} to {value:g}: the vehicle reports {got.value:g} "
                                 f"({got.type_name}) on read-back; it now holds {got.value:g}",
                                 call=call, result="MISMATCH")
        return got

    # -- commands ------------------------------------------------------------------------------
    def command(self, command: int, *params: float, call: str = "", effect: dict | None = None) -> None:
        """COMMAND_LONG with bounded retries until its COMMAND_ACK; raises unless ACCEPTED.

        ``effect``: the status fields an ACCEPTED ACK confirms (``{"mode": 16}``), applied when the
        ACK is read, in the order of the vehicle's messages (see :class:`VehicleStatus`)."""
        call = call or enum_name("MAV_CMD", command)
        p = (list(params) + [0.0] * 7)[:7]
        with self._cv:
            n_texts = len(self._texts)
        for _ in range(self.command_retries):
            with self._cv:
                n_acks = len(self._acks)
                if effect:
                    self._effects[command] = effect
                else:
                    self._effects.pop(command, None)
            self._send_command_long(command, p)
            end = time.monotonic() + self.command_timeout
            with self._cv:
                while True:
                    for cmd, res in self._acks[n_acks:]:
                        if cmd == command:
                            if res == mavlink.MAV_RESULT_ACCEPTED:
                                return
                            texts = "; ".join(self._texts[n_texts:]) or "no reason given"
                            raise TransportError(f"{call} refused by the vehicle: {enum_name('MAV_RESULT', res)} "
                                                 f"({texts})", call=call, result=enum_name("MAV_RESULT", res))
                    left = end - time.monotonic()
                    if left <= 0:
                        break
                    self._cv.wait(left)
        raise TransportError(f"{call}: no COMMAND_ACK after {self.command_retries} tries of "
                             f"{self.command_timeout} s; is the vehicle connected?", call=call, result="TIMEOUT")

    def request_home(self, timeout: float = 3.0) -> tuple[float, float, float] | None:
        """The vehicle's home (lat, lon, alt): from its HOME_POSITION, asked for with
        MAV_CMD_REQUEST_MESSAGE when none has arrived yet (ArduSub sends one when a link first
        talks to it and then only on request: measured on the SITL). None if the vehicle has no
        home yet or does not answer within ``timeout`` (bounded)."""
        st = self.status()
        if st.home is not None:
            return st.home
        try:
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(mavlink.MAVLINK_MSG_ID_HOME_POSITION),
                         call="MAV_CMD_REQUEST_MESSAGE(HOME_POSITION)")
        except TransportError:
            return None  # no home set yet (DENIED/FAILED) or no answer: the caller decides
        try:
            return self.wait_status(lambda s: s.home is not None, timeout).home
        except TransportError:
            return None

    def arm(self) -> None:
        """Arm (MAV_CMD_COMPONENT_ARM_DISARM 1); raises with the PreArm text if refused."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, call="arm", effect={"armed": True})

    def disarm(self) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, call="disarm", effect={"armed": False})

    def set_mode(self, mode: ArduSubMode | int) -> None:
        """Switch to an ArduSub custom mode (MAV_CMD_DO_SET_MODE); raises if refused (e.g. AUTO
        without a position estimate)."""
        mode = ArduSubMode(mode)
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(mode),
                     call=f"set_mode({mode.name})", effect={"mode": int(mode)})

    def set_current(self, seq: int, *, reset: bool = False) -> None:
        """Make ``seq`` the current item (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged; DENIED for
        an invalid seq). ``reset`` is needed after the mission is COMPLETE. In GUIDED ArduSub sails
        towards the item: set the current item after switching to AUTO."""
        self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, seq, 1 if reset else 0, call=f"set_current({seq})")

    def start(self, *, seq: int = 1) -> VehicleStatus:
        """Start the uploaded mission: arm, switch to AUTO, then set the current item ``seq``
        (after AUTO: a set-current in GUIDED would sail off in GUIDED). Returns once the vehicle's
        HEARTBEAT shows it armed in AUTO (bounded by the command timeouts)."""
        self.arm()
        self.set_mode(ArduSubMode.AUTO)
        st = self.status()
        self.set_current(seq, reset=st.mission_state == mavlink.MISSION_STATE_COMPLETE)
        return self.wait_status(lambda s: bool(s.armed) and s.mode == ArduSubMode.AUTO,
                                max(3.0, self.command_timeout * self.command_retries))
