"""One vehicle of a fleet service: its link, what it reports, its share and its hand-overs.

A :class:`FleetVehicle` is driven by :class:`gbnn_mission.service.fleet.FleetService`; it never
plans. It tracks the cells its own fixes pass over (a :class:`CoverageTracker` of its own, so two
vehicles' fixes are never joined into one segment), hands a mission over with the single-vehicle
service's safe mechanism (:mod:`gbnn_mission.transport.handoff`: hold, full upload verified by
read-back, retarget, resume), and says when it has dropped out:

- **link silent**: no HEARTBEAT for ``fleet.silent_s`` wall seconds;
- **disarmed** outside the service's doing: the service armed it, saw it armed, and now its
  HEARTBEAT says disarmed (the service never disarms a vehicle);
- **failsafe**: a STATUSTEXT containing one of ``fleet.failsafe_texts`` (any case) while it
  holds a share.

A vehicle that dropped out comes back (:meth:`FleetVehicle.may_rejoin`) once it has been heard
again without a break for ``fleet.rejoin_s`` (a silent one is reconnected first, every
``fleet.reconnect_s``), with no failsafe text in that time, and then arms: it is switched to
POSHOLD first (an ArduSub in AUTO would otherwise sail its old mission the moment it arms).
"""

from __future__ import annotations

import contextlib
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import InputError, TransportError
from gbnn_mission.service.config import FleetSection, VehicleSection
from gbnn_mission.service.coverage import CoverageTracker, fixes_to_cells
from gbnn_mission.service.obstacle_map import SonarScans
from gbnn_mission.service.part import FINISH_MARGIN_M, WPNAV_RADIUS_M, Part, complete_here, last_waypoint, reached_end
from gbnn_mission.transport import ArduSubMode, handoff

def moving(st) -> bool:
    """Armed in AUTO with the mission active: sailing it."""
    return bool(st.armed) and st.mode == ArduSubMode.AUTO and st.mission_state == mavlink.MISSION_STATE_ACTIVE


class FleetVehicle:
    """One ``[[vehicle]]`` entry of a fleet (index from 0 in the config's order)."""

    def __init__(self, index: int, cfg: VehicleSection, fleet: FleetSection, *, grid, connect_fn,
                 transport_options: dict, event, acceptance_radius_m: float = 0.0, connect_lock=None):
        self.index, self.cfg, self.fleet = index, cfg, fleet
        #: held while a MAVSDK link is made: its native ``Mavsdk()`` crashed the process
        #: (segmentation fault) when three were made at once on three threads
        self._connect_lock = connect_lock if connect_lock is not None else threading.Lock()
        self.acceptance_radius_m = acceptance_radius_m
        self.name = cfg.name or f"v{index + 1}"
        self.grid = grid
        self._connect_fn, self._topts, self._event = connect_fn, dict(transport_options), event
        self.tracker = CoverageTracker(grid.navigable.shape)
        #: its OBSTACLE_DISTANCE scans, turned into obstacles by the fleet's loop (service.sonar)
        self.sonar = SonarScans()
        self.track: list[tuple] = []
        self.track_buf: list[tuple] = []
        self.state = "connecting"
        self.link = None
        self.home: tuple[float, float] | None = cfg.dock_latlon
        self.current: Part | None = None
        self.version = 0
        self.wp_radius_m = WPNAV_RADIUS_M
        #: why it dropped out (None while it takes part) and when (monotonic)
        self.dropped: str | None = None
        self.dropped_at = 0.0
        #: the vehicle clock (s) at which a waiting vehicle starts its mission (a launch delay)
        self.resume_at: float | None = None
        self.rejoin_ready = False
        self.lost_share: tuple | None = None
        self.last_error = ""
        #: held by whoever is handing a mission over or re-dividing (one at a time per vehicle)
        self.busy = threading.Lock()
        self._lock = threading.Lock()
        self._tlock = threading.Lock()  # the tracker and its fixes: the loop's and the reader's
        #: every fix since the loop last followed, in order: (wall time, lon, lat, z, surveying);
        #: time None for a reached last waypoint (it covers, it is not a fix of the track)
        self._fixes: list[tuple] = []
        self._resuming = False  # start_now under way: in AUTO the vehicle sails its new share
        self._last_hb: float | None = None
        self._heard_since: float | None = None
        self._failsafe: tuple[float, str] | None = None
        self._expect_armed = False
        self._seen_armed = False
        self._disarmed = False
        self._reconnecting: threading.Thread | None = None
        self._rejoin_after = 0.0
        self._stop = threading.Event()

    # -- link ---------------------------------------------------------------------------------

    def connect(self) -> None:
        """Connect (bounded by the transport's own timeouts) and wait for a position fix.
        Raises :class:`TransportError` / :class:`InputError`."""
        v = self.cfg
        with self._connect_lock if v.transport == "mavsdk" else contextlib.nullcontext():
            link = self._connect_fn(v.connect, v.transport, heartbeat_hz=v.heartbeat_hz, system_id=v.system_id,
                                    component_id=v.component_id, **self._topts)
        try:
            st = link.wait_status(lambda s: s.lat is not None, v.timeout_s)
        except TransportError:
            link.close()
            raise
        if self.acceptance_radius_m:  # before any upload, on every (re)connection
            from gbnn_mission.transport.params import set_acceptance_radius
            try:
                r = set_acceptance_radius(link, self.acceptance_radius_m)
            except TransportError:
                link.close()
                raise
            self.wp_radius_m = r.metres
            self._event("wp-radius", f"{self.name}: {r.describe()}", param=r.param, read_back=r.read_back)
        self._attach(link)
        if self.home is None:
            self.home = (st.home[0], st.home[1]) if st.home else (st.lat, st.lon)

    def _attach(self, link) -> None:
        now = time.monotonic()
        with self._lock:
            self._last_hb = self._heard_since = now
            self._expect_armed = self._seen_armed = self._disarmed = False
        link.add_listener(self._on_message)
        link.add_event_listener(lambda kind, message, **f: self._event(kind, f"{self.name}: {message}", **f))
        self.link = link

    def _on_message(self, name: str, f: dict) -> None:
        """The transport's reader thread: heartbeats, arming, failsafe texts, REACHED."""
        now = time.monotonic()
        if name == "GLOBAL_POSITION_INT":
            # every fix is kept, with whether the vehicle sailed its share then (the state reported
            # just before it): the coverage misses none however late the loop runs; a sped-up
            # vehicle sails metres between two of its ticks, and a lane's end cut short is a
            # cell left out that another vehicle is then sent to sweep again
            link = self.link
            st = link.status() if link is not None else None
            surveying = (self.dropped is None and (self.state == "running" or self._resuming)
                         and st is not None and bool(st.armed) and st.mode == ArduSubMode.AUTO)
            with self._tlock:
                self._fixes.append((time.time(), f["lon"] / 1e7, f["lat"] / 1e7, f["relative_alt"] / 1000,
                                    surveying, f["time_boot_ms"] / 1000))
        elif name == "HEARTBEAT":
            armed = bool(f["base_mode"] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            with self._lock:
                if self._last_hb is None or now - self._last_hb > self.fleet.silent_s:
                    self._heard_since = now  # heard again after a silence
                self._last_hb = now
                if armed and self._expect_armed:
                    self._seen_armed = True
                elif not armed and self._seen_armed:
                    self._disarmed = True
        elif name == "STATUSTEXT":
            text = f.get("text", "")
            text = text.decode(errors="replace") if isinstance(text, (bytes, bytearray)) else str(text)
            text = text.rstrip("\x00")
            if any(p.lower() in text.lower() for p in self.fleet.failsafe_texts):
                with self._lock:
                    self._failsafe = (now, text)
        elif name == "MISSION_CURRENT":
            c = self.current
            if c is not None and f.get("mission_state") == mavlink.MISSION_STATE_ACTIVE and now >= c.started:
                # a holding vehicle keeps the state it had until it is resumed (runner.py): a
                # COMPLETE after this is this share's end, however short it is
                c.seen_active = True
        elif name == "MISSION_ITEM_REACHED":
            link = self.link
            self._reached(f.get("seq"), link.status() if link is not None else None)
        elif name == "OBSTACLE_DISTANCE" and self.dropped is None:
            link = self.link
            self.sonar.take(f, link.status() if link is not None else None)

    def _reached(self, seq, st) -> None:
        """The share's end (:func:`~gbnn_mission.service.part.reached_end`), while it runs or is
        being resumed (a short share can be sailed before resume returns)."""
        c = self.current
        taken, _ = reached_end(c, seq, st, self.wp_radius_m + FINISH_MARGIN_M)
        if taken and (self.state == "running" or self._resuming):
            # it is at the waypoint: its track reaches it too, even when the last fix sampled came
            # before it (a sped-up vehicle, a busy machine), after the fixes before it (follow)
            with self._tlock:
                self._fixes.append((None, c.last_wp[2], c.last_wp[1], None, True, None))
            c.finished = True

    def status(self):
        return self.link.status() if self.link is not None else None

    def position(self) -> tuple[float, float] | None:
        st = self.status()
        return None if st is None or st.lat is None else (st.lat, st.lon)

    def close(self) -> None:
        self._stop.set()
        t = self._reconnecting
        if t is not None:
            t.join(15)
        if self.link is not None:
            self.link.close()

    # -- coverage -----------------------------------------------------------------------------

    def follow(self) -> None:
        """Mark the cells this vehicle's fixes pass over while it sails its share (armed, AUTO),
        from every fix received since the last call, in order."""
        st = self.status()
        with self._tlock:
            fixes, self._fixes = self._fixes, []
            if st is None or st.lat is None or self.dropped:
                self.tracker.break_track()
                return
            cells = iter(fixes_to_cells(self.grid, [f[1:3] for f in fixes if f[4]]))
            for t, lon, lat, z, surveying, vt in fixes:
                if t is not None and (not self.track or tuple(self.track[-1][1:3]) != (lon, lat)):
                    self.track.append((t, lon, lat, z))
                    self.track_buf.append((t, lon, lat, z))
                if surveying:
                    self.tracker.add(*next(cells), vt)  # not joined across a telemetry gap
                else:
                    self.tracker.break_track()
        c = self.current
        if (self.state == "uploaded" and c is not None and moving(st)):
            self.state = "running"  # an operator started the uploaded share (vehicle.start = false)
            self._event("operator-start", f"{self.name}: mission v{c.version} started by the operator")

    def part_finished(self) -> bool:
        st, c = self.status(), self.current
        return (self.state == "running" and c is not None and st is not None
                and (c.finished or (c.seen_active and st.mission_state == mavlink.MISSION_STATE_COMPLETE
                                    and complete_here(c, st, time.monotonic(), self.wp_radius_m + FINISH_MARGIN_M))))

    # -- dropping out and coming back ---------------------------------------------------------

    def dropout_cause(self) -> str | None:
        """Why this vehicle has dropped out now, or None (only while it takes part)."""
        if self.dropped is not None or self.link is None:
            return None
        now = time.monotonic()
        with self._lock:
            if self._last_hb is not None and now - self._last_hb > self.fleet.silent_s:
                return (f"link silent: no HEARTBEAT for {now - self._last_hb:.1f} s "
                        f"(fleet.silent_s {self.fleet.silent_s:g})")
            if self._disarmed and self.state != "done":  # a vehicle done may disarm at its end
                return "disarmed, not by the service"
            if self._failsafe is not None and self.state in ("running", "waiting", "held", "uploaded"):
                return f"failsafe: {self._failsafe[1]!r}"
        return None

    def drop(self, cause: str) -> None:
        """Take the vehicle out: it keeps no share; a silent link is closed and reconnected."""
        self.dropped, self.dropped_at = cause, time.monotonic()
        #: what it was last seen doing (status, share): a vehicle gone silent may still sail it
        self.lost_share = (self.status(), self.current)
        self.state = "dropped"
        self.current = None
        self.resume_at = None
        self.rejoin_ready = False
        self.tracker.break_track()
        with self._lock:
            self._expect_armed = self._seen_armed = self._disarmed = False
            self._failsafe = None
        if cause.startswith("link silent") or self.link is None:
            self._start_reconnect()

    def _start_reconnect(self) -> None:
        if self._reconnecting is not None and self._reconnecting.is_alive():
            return
        self._reconnecting = threading.Thread(target=self._reconnect, name=f"fleet-{self.name}-reconnect",
                                              daemon=True)
        self._reconnecting.start()

    def _reconnect(self) -> None:
        old, self.link = self.link, None
        if old is not None:
            old.close()
        while not self._stop.is_set() and self.dropped is not None:
            try:
                self.connect()
                self._event("reconnected", f"{self.name}: heard again on {self.cfg.connect}")
                return
            except (TransportError, InputError, OSError) as err:
                self.last_error = f"reconnect: {err}"
            self._stop.wait(self.fleet.reconnect_s)

    def may_rejoin(self) -> bool:
        """True once a dropped-out vehicle has been heard for ``rejoin_s`` without a break and
        without a failsafe text (then :meth:`try_arm` says whether it is armable)."""
        if self.dropped is None or self.link is None or self.rejoin_ready:
            return False
        now = time.monotonic()
        with self._lock:
            if self._last_hb is None or now - self._last_hb > self.fleet.silent_s:
                return False
            since = max(self._heard_since or now, self.dropped_at, self._rejoin_after,
                        self._failsafe[0] if self._failsafe else 0.0)
        return now - since >= self.fleet.rejoin_s

    def try_arm(self) -> bool:
        """POSHOLD, then arm: True if the vehicle took both (it then holds, armed, for its share).
        A refusal is reported and tried again after ``rejoin_s``."""
        try:
            st = self.link.status()
            if st.mode != ArduSubMode.POSHOLD:
                self.link.set_mode(ArduSubMode.POSHOLD)
            with self._lock:
                self._expect_armed = True
            if not st.armed:
                self.link.arm()
        except TransportError as err:
            with self._lock:
                self._expect_armed = False
                self._rejoin_after = time.monotonic()
            self._event("rejoin-refused", f"{self.name}: heard again but not armable ({err}); "
                        f"tried again in {self.fleet.rejoin_s:g} s", result=err.result, call=err.call)
            return False
        self.rejoin_ready = True
        return True

    def rejoined(self) -> None:
        self.dropped = None
        self.lost_share = None
        self.rejoin_ready = False
        self.state = "idle"

    # -- hand-over ----------------------------------------------------------------------------

    def hold(self) -> tuple[float, float]:
        """Stop an armed vehicle (or one in AUTO/GUIDED: disarmed in AUTO ArduSub still steps
        through its items) and return where it holds; a vehicle disarmed at its dock is left as it
        is. Never decided from the cached mode alone: just after a resume to AUTO the 1 Hz
        HEARTBEAT still says POSHOLD (issue 22), so an armed vehicle is always braked."""
        st = self.link.status()
        if st.armed or st.mode in (ArduSubMode.AUTO, ArduSubMode.GUIDED):
            return handoff.hold(self.link)
        return st.lat, st.lon

    def give(self, mission, *, version: int, path_cells: np.ndarray, path_end_latlon, delay_s: float = 0.0,
             delay_fn=None) -> float:
        """Hand ``mission`` over: full upload verified by read-back, then resume at item 1 now,
        or after ``delay_s`` of the vehicle's own clock (a launch delay: it holds, or stays at
        its dock, until then). ``delay_fn``, when given, is called once the read-back matched
        and gives the delay instead (the fleet's separation check, made as late as it can be);
        None from it: no delay keeps the separation yet, the vehicle waits and the fleet checks
        again. Returns the monotonic time the read-back matched. Raises :class:`TransportError`,
        the vehicle left holding."""
        self.link.upload(mission)
        verified = time.monotonic()
        if self.dropped is not None:  # dropped out meanwhile: it keeps holding, nothing is resumed
            raise TransportError(f"{self.name} dropped out ({self.dropped}) during the hand-over; "
                                 "left holding", call="hand_over", result="DROPPED")
        self.current = Part(version, mission, np.asarray(path_cells), verified,
                            last_waypoint(mission, path_end_latlon))
        self.version = version
        if self.cfg.start and delay_fn is not None:
            delay_s = delay_fn()
        if not self.cfg.start:
            self.state = "uploaded"
        elif delay_s is None or delay_s > 0:
            self.wait_for(delay_s)
        else:
            self.start_now()
        return verified

    def wait_for(self, delay_s: float | None, *, retry_s: float = 5.0) -> None:
        """Hold (state ``waiting``) and start after ``delay_s`` of the vehicle's own clock; None:
        ``retry_s`` later the fleet checks again whether it may start."""
        st = self.link.status()
        self.resume_at = (st.fix_time_s or 0.0) + (retry_s if delay_s is None else delay_s)
        self.state = "waiting"

    def start_now(self) -> None:
        """Resume the share at item 1 (arming a vehicle at its dock first)."""
        with self._lock:
            self._expect_armed = True
        self._resuming = True  # its fixes in AUTO count from here (it sails before resume returns)
        try:
            handoff.resume(self.link, seq=1)
        finally:
            self._resuming = False
        self.resume_at = None
        self.state = "running"

    def due(self) -> bool:
        """A waiting vehicle whose launch delay is over (by its own clock)."""
        st = self.status()
        return (self.state == "waiting" and self.resume_at is not None and st is not None
                and st.fix_time_s is not None and st.fix_time_s >= self.resume_at)

    def entry(self, share_cells: int, share_of: int) -> dict:
        """This vehicle in the status JSON (views.vehicle_entry)."""
        from gbnn_mission.service import views
        return views.vehicle_entry(self.name, self.index, self.status(), state=self.state,
                                   version=self.current.version if self.current else self.version,
                                   share_cells=share_cells, share_of=share_of,
                                   swept_cells=int(self.tracker.covered.sum()), dropped=self.dropped,
                                   last_error=self.last_error)
