"""The replanning service: connect, plan, upload, start, then track and replan until done.

Threads (all stopped by :meth:`Service.stop`, every wait bounded):
- the control loop: reads the vehicle's reports, marks covered cells, persists state, notices
  obstacle changes and the end of a mission part, and replans (see :mod:`gbnn_mission.transport.handoff`);
- the HTTP server (:mod:`.api`, uvicorn) and the folder watcher (:mod:`.watcher`);
- the transport's own reader and heartbeat threads; OBSTACLE_DISTANCE arrives by a listener.
"""

from __future__ import annotations

import logging
import re
import time
from collections import deque

import numpy as np
import shapely
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import GeometryError, MissionError, TransportError
from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.path.route import route_clear
from gbnn_mission.service import obstacles as obs
from gbnn_mission.service import views
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.core import ServiceCore
from gbnn_mission.service.coverage import CoverageTracker, fixes_to_cells
from gbnn_mission.service.obstacle_map import SonarScans
from gbnn_mission.service.part import (
    FINISH_MARGIN_M,
    WPNAV_RADIUS_M,
    Part,
    complete_here,
    last_waypoint,
    legs_clear,
    reached_end,
)
from gbnn_mission.service.replan import HORIZON_MOVES, replan, warm_up
from gbnn_mission.transport import ArduSubMode, connect, differences, handoff
from gbnn_mission.transport.params import set_acceptance_radius
from gbnn_mission.transport.rangefinder import check_rangefinder, terrain_altitudes
from gbnn_mission.transport.start import confirm_start

#: ArduSub's STATUSTEXTs of its GCS failsafe ("MYGCS: 255, heartbeat lost" on the SITL; the mock
#: says "GCS Failsafe")
GCS_FAILSAFE = re.compile(r"gcs.*(failsafe|heartbeat lost)|heartbeat lost", re.IGNORECASE)
log = logging.getLogger("gbnn_mission.service")
#: a first start refused by the vehicle or its rangefinder: serve stops and says why
START_REFUSALS = {"DISARMED", "MODE_CHANGED", "NO_PROGRESS", "NO_RANGEFINDER", "NOT_DOWNWARD", "NO_RANGE",
                  "OUT_OF_RANGE", "NOT_REPORTING"}


class Service(ServiceCore):
    """One survey on one vehicle. ``start()`` returns once the first mission runs (or failed).

    ``horizon_moves``: how far ahead a replan after an obstacle change plans (replan.py).
    """

    def __init__(self, cfg: ServiceConfig, *, connect_fn=connect, transport_options: dict | None = None,
                 horizon_moves: int = HORIZON_MOVES):
        super().__init__(cfg)
        self.horizon_moves = horizon_moves
        #: the vehicle's acceptance radius (m): its WPNAV_RADIUS as read back once set, else the default
        self.wp_radius_m = WPNAV_RADIUS_M
        self.tracker = CoverageTracker(self.base_free.shape, self.store.load_covered(self.base_free.shape))
        self.track = [tuple(p) for p in self.store.load_track()]
        self._track_buf: list = []
        self.current: Part | None = None
        self.sonar = SonarScans()
        self._fixes: list = []  # (wall time, lon, lat, z, surveying) of each fix since the last tick
        #: (monotonic time, seq, state just before) of the latest MISSION_ITEM_REACHEDs: a part
        #: can be sailed to its end before the service has made it current (see _replan)
        self._reached_log: deque = deque(maxlen=64)
        #: (monotonic) when the latest MISSION_CURRENT saying ACTIVE came (on the reader thread)
        self._active_at: float | None = None
        self._resuming = False  # a hand-over is under way: in AUTO the vehicle sails the new mission
        self._armed_seen = False  # armed at the last tick (an uncommanded disarm is reported)
        self._before_loss = "running"  # the state when the link was lost
        self._connect_fn, self._topts = connect_fn, dict(transport_options or {})
        #: True once the service starts missions itself (vehicle.start) or the operator started one
        self._operate = cfg.vehicle.start
        self.link = None

    # -- obstacles (API, folder, sonar) -------------------------------------------------------

    def _on_message(self, name: str, fields: dict) -> None:
        if name == "GLOBAL_POSITION_INT":
            # every fix is kept (with whether the vehicle was surveying then) and wakes the loop:
            # the track and coverage miss no fix however late the loop runs, and the loop keeps
            # pace with the vehicle's clock (a sped-up mock or SITL), not only every 50 ms of ours
            st = self.link.status() if self.link is not None else None
            surveying = ((self.state == "running" or self._resuming) and st is not None and bool(st.armed)
                         and st.mode == ArduSubMode.AUTO)
            with self._lock:
                self._fixes.append((time.time(), fields["lon"] / 1e7, fields["lat"] / 1e7,
                                    fields["relative_alt"] / 1000, surveying, fields["time_boot_ms"] / 1000))
            self._wake.set()
        if name == "OBSTACLE_DISTANCE" and self.cfg.service.sonar:
            self.sonar.take(fields, self.link.status() if self.link is not None else None)
            self._wake.set()
        elif name == "MISSION_CURRENT":
            if fields.get("mission_state") == mavlink.MISSION_STATE_ACTIVE:
                self._active_at = time.monotonic()
        elif name == "MISSION_ITEM_REACHED":
            # judged with the state the vehicle reported just before it (on the reader thread):
            # a disarmed ArduSub in AUTO reports every remaining item at once, far from them
            st = self.link.status() if self.link else None
            self._reached_log.append((time.monotonic(), fields.get("seq"), st))
            self._reached_at_last_wp(fields.get("seq"), st)

    # -- what the core asks of a service ------------------------------------------------------

    def covered(self) -> np.ndarray:
        return self.tracker.covered.copy()

    def _coverage_changed(self) -> bool:
        changed, self.tracker.changed = self.tracker.changed, False
        return changed

    def _take_tracks(self):
        buf, self._track_buf = self._track_buf, []
        return buf

    def _write_tracks(self, tracks) -> None:
        self.store.append_track(tracks)

    # -- events and status --------------------------------------------------------------------

    def reachable(self, free: np.ndarray | None = None) -> np.ndarray:
        """Navigable cells the vehicle can still reach from its cell, plus those already covered."""
        free = self.free() if free is None else free
        st = self.link.status() if self.link is not None else None
        reach = free.copy()
        if st is not None and st.lat is not None:
            x, y = self.grid.lonlat_to_cell(st.lon, st.lat)
            if 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x]:
                reach = reachable_mask(free, (x, y))
        with self._lock:
            return reach | (self.tracker.covered & free)

    def status(self) -> dict:
        with self._lock:
            free = self.free()
            reach = self.reachable(free)
            cov = self.tracker.covered & reach
            st = self.link.status() if self.link is not None else None
            n = int(reach.sum())
            out = {
                "state": self.state, "mission_version": self.current.version if self.current else 0,
                "covered_cells": int(cov.sum()), "navigable_cells": int(free.sum()), "reachable_cells": n,
                # nothing reachable (obstacles take every cell): the survey's share covered, not 100 %
                "coverage_rate": float(cov.sum() / n) if n else obs.survey_share(self.grid, self.tracker.covered),
                "obstacles": len(self.obstacles), "last_error": self.last_error,
                "link": self._link_status(),
                "vehicle": {} if st is None else {
                    "lat": st.lat, "lon": st.lon, "z": st.z, "heading_deg": st.heading_deg,
                    "mode": st.mode_name if st.mode is not None else None, "armed": st.armed,
                    "mission_seq": st.mission_seq, "mission_state": st.mission_state,
                    "last_reached": (self.link.reached() or [None])[-1]},
            }
        out["events"] = self.store.events(20)  # outside the lock the reader thread needs
        return out

    def _link_status(self) -> dict:
        """The link as the operator needs it: lost or not, for how long, since the last HEARTBEAT."""
        link = self.link
        if link is None:
            return {"lost": None, "lost_s": None, "heartbeat_age_s": None, "reconnects": 0}
        st, now = link.status(), time.monotonic()
        lost = link.lost_since
        return {"lost": lost is not None, "lost_s": None if lost is None else round(now - lost, 1),
                "heartbeat_age_s": None if st.heartbeat_at is None else round(now - st.heartbeat_at, 2),
                "reconnects": link.reconnects}

    def mission_json(self) -> dict:
        c = self.current
        return {"version": c.version if c else 0, "items": views.mission_items(c.mission if c else None),
                "path": c.path.tolist() if c else []}

    def mission_geojson(self) -> dict:
        c = self.current
        seq = self.link.status().mission_seq if self.link is not None else 1
        return views.mission_line(c.mission if c else None, seq or 1)

    def track_geojson(self) -> dict:
        with self._lock:
            return views.track_line(list(self.track))

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> "Service":
        """Connect, serve the API, plan and hand over the first mission, start the loop."""
        v = self.cfg.vehicle
        self.link = self._connect_fn(v.connect, v.transport, heartbeat_hz=v.heartbeat_hz, system_id=v.system_id,
                                     component_id=v.component_id, link_timeout_s=v.link_timeout_s,
                                     reconnect_max_s=v.reconnect_max_s, **self._topts)
        self.link.add_listener(self._on_message)
        self.link.add_event_listener(lambda kind, message, **f: self.event(kind, message, **f))
        st = self.link.wait_status(lambda s: s.lat is not None, v.timeout_s)
        home = st.home or self.link.request_home(timeout=min(3.0, v.timeout_s))
        self.home = (home[0], home[1]) if home else (st.lat, st.lon)
        if not home:
            self.event("home-unknown", f"the vehicle reports no home; its position at connect "
                       f"({st.lat:.7f},{st.lon:.7f}) is taken as home (an rtl end returns there)")
        if self.cfg.mission.acceptance_radius_m:  # before the first upload: nothing half-done
            r = set_acceptance_radius(self.link, self.cfg.mission.acceptance_radius_m)
            self.wp_radius_m = r.metres
            self.event("wp-radius", r.describe(), param=r.param, read_back=r.read_back)
        self.version = int(self.store.meta.get("mission_version", 0))
        self.event("start", "resumed from the state folder" if self.store.resumed else "new survey",
                   covered=int(self.tracker.covered.sum()))
        self._start_http_and_watcher()
        self._retry_at = None
        self._attempt = 0
        self._replan("resumed" if self.store.resumed else "initial plan")
        # the loop first: the vehicle sails from here on, and its track must be followed (a fast
        # vehicle had sailed a whole short part, untracked, during the warm-up below)
        self._spawn(self._loop, "control")
        # the first obstacle check may load compiled code (over a second on a busy machine): pay
        # that now, not while the vehicle sails towards the first new obstacle
        self._old_mission_clear(self.free())
        warm_up(self.grid.navigable.shape, sweep=self.cfg.survey.sweep)  # and the replan's kernels
        return self

    def stop(self) -> None:
        """Stop every thread (bounded), flush the state, close the link (idempotent)."""
        self._stop_threads()
        if self.link is not None:
            self.link.close()

    # -- the control loop ---------------------------------------------------------------------

    def _tick(self) -> None:
        st = self.link.status()
        self._follow(st)
        self._add_sonar_contact(self.sonar)
        if not self._dirty:
            self._persist()  # after the replan when an obstacle changed (see _changed)
        if self._link_watch(st):
            return  # lost, or just restored and resynchronised: nothing else this tick
        if self._disarm_watch(st):
            return
        now = time.monotonic()
        c = self.current
        if c is not None and self._active_at is not None and self._active_at >= c.started:
            # ACTIVE since the part's read-back matched: a holding vehicle keeps the state it had
            # (ACTIVE after a brake, COMPLETE at a part's end) until it is resumed, so a COMPLETE
            # after this is this part's end (read on the reader thread: a part can be sailed
            # between two ticks of this loop on a sped-up vehicle)
            c.seen_active = True
        if (self.state == "uploaded" and c is not None and st.armed and st.mode == ArduSubMode.AUTO
                and st.mission_state == mavlink.MISSION_STATE_ACTIVE):
            self._operate = True  # the operator started our mission: from now on we manage it
            self.state = "running"
            self.event("operator-start", f"mission v{c.version} started by the operator; tracking and replanning it")
        if self._dirty:
            self._replan(self._dirty_reason, obstacle_change=True)
            self._persist(force=self._obstacles_unsaved)
        elif self._retry_at is not None and now >= self._retry_at:
            self._replan("retry after failure")
        elif self.state == "running" and c is not None and (
                c.finished or (c.seen_active and st.mission_state == mavlink.MISSION_STATE_COMPLETE
                               and complete_here(c, st, now, self.wp_radius_m + FINISH_MARGIN_M))):
            # the last survey waypoint reached while sailing (whatever end item follows: a
            # NAV_LOITER_UNLIM end never completes on ArduSub), or the part COMPLETE
            self._replan("mission part complete", part_finished=True)

    def _where_words(self) -> str:
        return _where_words_of(self.link, self.link.link_lost())

    # -- the link and the vehicle's own decisions ---------------------------------------------

    def _link_watch(self, st) -> bool:
        """Report a lost link (the transport declares it: no HEARTBEAT for vehicle.link_timeout_s,
        and reconnects) and, once the vehicle is heard again, read back its mode, position and
        mission before anything else: :meth:`_resync`. True while lost or just resynchronised."""
        if self.link.link_lost():
            if self.state != "link-lost":
                self._before_loss = self.state
                self.state = "link-lost"
                self.last_error = (f"link lost: no HEARTBEAT for {self.cfg.vehicle.link_timeout_s:g} s; "
                                   f"reconnecting to {self.cfg.vehicle.connect} (last seen {st.mode_name}, "
                                   f"{'armed' if st.armed else 'disarmed'} at {st.lat},{st.lon})")
            return True
        if self.state == "link-lost":
            self._resync()
            return True
        return False

    def _resync(self) -> None:
        """The link is back: the vehicle's state is read back (a fresh fix, its mode, the mission it
        holds) and compared with ours. A vehicle still armed in AUTO on the mission we gave it
        sails on; anything else (another mission, disarmed, another mode, a restarted vehicle) is
        held and given a new remainder from where it is (:meth:`_replan`)."""
        before = self._before_loss
        t0 = time.monotonic()
        try:
            beats = self.link.status().heartbeats
            st = self.link.wait_status(lambda s: s.heartbeats > beats and s.lat is not None, 5.0)
            on_vehicle = self.link.download()
        except TransportError as err:
            self.last_error = f"after the link came back the vehicle could not be read back: {err}"
            self.event("link-resync-failed", f"{self.last_error}; trying again", result=err.result)
            return  # still "link-lost": the next tick tries again
        c = self.current
        ours = c is not None and not differences(c.mission, on_vehicle)
        sailing = bool(st.armed) and st.mode == ArduSubMode.AUTO
        self.event("link-resync", f"the vehicle read back {time.monotonic() - t0:.1f} s after the link came back: "
                   f"{st.mode_name}, {'armed' if st.armed else 'disarmed'} at {st.lat:.7f},{st.lon:.7f}, "
                   f"mission item {st.mission_seq}; its mission ({len(on_vehicle)} items) "
                   f"{'is' if ours else 'is not'} mission v{c.version if c else 0}",
                   mode=st.mode_name, armed=st.armed, mission_ours=ours)
        self.last_error = ""
        self._armed_seen = bool(st.armed)
        if before == "running" and ours and sailing and not self._dirty:
            self.state = "running"
            self.event("kept", f"the vehicle sailed on mission v{c.version} while the link was lost; kept")
            return
        if not self._operate or before in ("done", "starting"):
            self.state = before
            return
        if not st.armed and (before == "disarmed" or not self.cfg.vehicle.rearm_after_failsafe):
            self.state = "disarmed"
            self.event("vehicle-disarmed", "the vehicle is disarmed after the link loss; arm it to resume"
                       + ("" if before == "disarmed" else " (vehicle.rearm_after_failsafe is false)"))
            return
        self.state = "held"
        self._replan("link restored", obstacle_change=self._dirty)

    def _disarm_watch(self, st) -> bool:
        """An uncommanded disarm (a failsafe: the vehicle's STATUSTEXT says which) is reported as
        what it is, never taken for a part's end; the survey resumes from where the vehicle is,
        armed again after a GCS failsafe (vehicle.rearm_after_failsafe), else once someone arms it.
        True if handled."""
        was, self._armed_seen = self._armed_seen, bool(st.armed)
        if self.state == "disarmed":
            if st.armed:
                self._replan("the vehicle was armed again")
            return True
        if not (was and not st.armed and self._operate and self.state in ("running", "held")):
            return False
        texts = [t for t in self.link.statustexts()[-5:] if t]
        why = "; ".join(texts[-3:]) or "no reason given by the vehicle"
        if self.current is not None:
            self.current.finished = False  # a REACHED burst of the disarm is no end of the part
        gcs = any(GCS_FAILSAFE.search(t) for t in texts)
        if gcs and self.cfg.vehicle.rearm_after_failsafe:
            self.state = "held"
            self._retry_at = time.monotonic() + self.cfg.service.retry_delay_s
            self.event("vehicle-disarmed", f"the vehicle disarmed on its GCS failsafe ({why}); it will be armed "
                       f"again and the survey resumed from where it is in {self.cfg.service.retry_delay_s:g} s "
                       "(vehicle.rearm_after_failsafe)", texts=texts)
        else:
            self.state = "disarmed"
            cause = "on its GCS failsafe" if gcs else "without a command from this service"
            self.event("vehicle-disarmed", f"the vehicle disarmed {cause} ({why}); the survey waits until "
                       "someone arms it (never re-armed unasked: the operator, a leak or the battery may "
                       "have disarmed it)", texts=texts)
        self.last_error = f"the vehicle disarmed by itself: {why}"
        return True

    def _reached_at_last_wp(self, seq, st) -> None:
        """A MISSION_ITEM_REACHED ``seq`` arrived, ``st`` the state reported just before it: the
        current part is finished if it is its end (:func:`~gbnn_mission.service.part.reached_end`)
        and the service is running it."""
        c = self.current
        taken, off = reached_end(c, seq, st, self.wp_radius_m + FINISH_MARGIN_M)
        if off is None:
            return
        if not (taken and self.state == "running"):
            log.info("REACHED %s of mission v%s not taken as its end: state %s, armed %s, mode %s, "
                     "mission state %s, last fix %.1f m from it", seq, c.version, self.state, st.armed,
                     st.mode, st.mission_state, off)
            return
        # the vehicle is at the waypoint (ArduSub reaches within 0.2 m): its track reaches it
        # too, even when the last fixes sampled came before it (a sped-up mock, a busy machine)
        e, n = self.grid.lonlat_to_metres(c.last_wp[2], c.last_wp[1])
        u, v = self.grid.frame.to_grid(e, n)
        with self._lock:
            self.tracker.add(float(u) / self.grid.cell_size, float(v) / self.grid.cell_size)
        c.finished = True
        self._wake.set()

    def _follow(self, st) -> None:
        """Mark the cells the vehicle's track passes over (only while it sails the survey), from
        every fix received since the last tick, in order."""
        with self._lock:
            fixes, self._fixes = self._fixes, []
            cells = iter(fixes_to_cells(self.grid, [f[1:3] for f in fixes if f[4]]))
            for t, lon, lat, z, surveying, vt in fixes:
                if not self.track or tuple(self.track[-1][1:3]) != (lon, lat):
                    self.track.append((t, lon, lat, z))
                    self._track_buf.append((t, lon, lat, z))
                if surveying:
                    self.tracker.add(*next(cells), vt)  # not joined across a telemetry gap
                else:
                    self.tracker.break_track()

    # -- replanning ---------------------------------------------------------------------------

    def _old_mission_clear(self, free: np.ndarray) -> bool:
        """True if only obstacles were added and the rest of the current mission avoids them."""
        c = self.current
        if c is None or self.state != "running" or getattr(self, "_planned_free", None) is None:
            return False
        if np.any(free & ~self._planned_free):
            return False  # cells were freed: they need covering, so a replan is due
        if not route_clear(c.path, free):  # c.path: the route's vertices; every leg in sight
            return False
        st = self.link.status()  # and the mission's own legs from where it is, in metres
        return legs_clear(c.mission, self.grid, self._dynamic_hazards(), here=(st.lat, st.lon),
                          from_seq=st.mission_seq or 1)

    def _plan_rest(self, free: np.ndarray, lat: float, lon: float, horizon: int | None = None):
        with self._lock:
            covered = self.tracker.covered.copy()
        return replan(self.grid, free, covered, lon, lat, options=self.options, home_latlon=self.home,
                      heading_deg=self.link.status().heading_deg, hazards_m=self._hazards,
                      sweep=self.cfg.survey.sweep, max_transit_m=self.cfg.survey.max_transit_m,
                      horizon=horizon)

    def _plan_while_braking(self, free: np.ndarray, horizon: int | None):
        """The plan from where the braking vehicle will stop (handoff.stopping_point), or None if
        it cannot be made from there (the plan from the real stop then reports why)."""
        st = self.link.status()
        if st.lat is None:
            return None
        lat, lon = handoff.stopping_point(st)
        try:
            return self._plan_rest(free, lat, lon, horizon)
        except (MissionError, GeometryError):
            return None

    def _still_clear(self, r, planned_on: np.ndarray) -> bool:
        """True unless cells were blocked since plan ``r`` was made on ``planned_on`` and a leg of
        its route crosses one of them (then it must not be resumed into)."""
        now = self.free()
        if not np.any(planned_on & ~now):
            return True
        return route_clear(r.route.cells, now) and legs_clear(r.missions[0], self.grid, self._dynamic_hazards())

    def _dynamic_hazards(self):
        with self._lock:
            return self.obstacles.dynamic_hazards_m()

    def _starts_at(self, r, lat: float, lon: float) -> bool:
        """True if plan ``r`` is the plan from (lat, lon): that is in the free cell ``r`` starts in
        (the same map and covered cells give the same plan from anywhere in that cell)."""
        return (not r.vehicle_blocked and r.start_cell is not None
                and self.grid.lonlat_to_cell(lon, lat) == tuple(r.start_cell))

    def _replan(self, reason: str, *, obstacle_change: bool = False, part_finished: bool = False) -> None:
        """Plan what is left from where the vehicle is and hand it over (or report ``done``).

        ``part_finished``: the current part's last survey waypoint was reached; the vehicle may be
        sailing its end item (surface, RTL, loiter), which is left to run when nothing is left."""
        with self._lock:
            self._dirty = False
            since = self._changed_at if obstacle_change and self._changed_at is not None else time.monotonic()
            self._changed_at = None
        marks: dict[str, float] = {}  # monotonic times of the hand-over's steps, for the record
        # an obstacle change (or the retry of a failed replan) finds the vehicle stopping or held:
        # plan a horizon ahead, in milliseconds; a finished part and a start plan to the end
        horizon = self.horizon_moves if obstacle_change or self._retry_at is not None else None
        free = self.free()
        if obstacle_change and self._old_mission_clear(free):
            self._planned_free = free
            self.event("kept", f"{reason}: the rest of mission v{self.current.version} is still clear; kept")
            return
        started = self._operate
        self.state = "replanning"
        self._resuming = False
        try:
            st = self.link.status()
            # brake whenever the service runs an armed vehicle, whatever mode the cache says: the
            # mode comes from a 1 Hz HEARTBEAT that still says POSHOLD just after a resume to AUTO
            moving = started and bool(st.armed)
            r = None
            if moving and not part_finished:
                braked_at = handoff.brake(self.link)  # stop first: nothing old is flown after this
                marks["hold"] = time.monotonic()
                r = self._plan_while_braking(free, horizon)  # it brakes anyway: plan meanwhile
                marks["items"] = time.monotonic()
                lat, lon = handoff.wait_stopped(self.link, braked_at=braked_at)  # nothing is written before this
                marks["stopped"] = time.monotonic()
                if r is not None and not self._starts_at(r, lat, lon):
                    r = None  # it stopped in another cell: plan from where it is
            else:
                lat, lon = st.lat, st.lon
            braking_plan = r is not None
            if r is None:
                r = self._plan_rest(free, lat, lon, horizon)
                marks["items"] = time.monotonic()
            if moving and part_finished and not r.done:
                lat, lon = handoff.hold(self.link)  # cells are left: stop the end item, plan from here
                r = self._plan_rest(free, lat, lon, horizon)
                marks["items"] = time.monotonic()
            off = _outside_m(self.grid, lat, lon)
            if r.vehicle_blocked and off > 0:
                self.event("outside-survey", f"the vehicle at {lat:.7f},{lon:.7f} is {off:.0f} m outside the "
                           f"survey (at its dock?); the plan starts with a clear transit to cell {r.start_cell}")
            elif r.vehicle_blocked:
                self.event("inside-obstacle", f"the vehicle at {lat:.7f},{lon:.7f} is not in a navigable cell "
                           f"(inside a clearance or off the grid); the plan leaves towards cell {r.start_cell}")
            if r.done:
                self._retry_at = None
                self.event("done", f"{reason}: nothing reachable is left to cover; "
                           f"{r.unreachable_cells} navigable cells unreachable, "
                           f"coverage {self.status()['coverage_rate']:.1%}", unreachable=r.unreachable_cells)
                self.state = "done"
                return
            if started and not moving and (st.armed or st.mode in (ArduSubMode.AUTO, ArduSubMode.GUIDED)):
                handoff.hold(self.link)  # a stationary vehicle in AUTO or GUIDED is held too
            mission = r.missions[0]
            version = self.version + 1
            t0 = marks["upload"] = time.monotonic()
            first = self.current is None  # the first mission of this run (a start, or a resume)
            if first and (alts := terrain_altitudes(mission)):
                # a terrain-frame mission needs a downward rangefinder in range (docs/seabed.md)
                check_rangefinder(self.link, altitudes_m=alts)
            if started:
                self.link.upload(mission)
                marks["verified"] = time.monotonic()
                if not self._still_clear(r, free):
                    # the map changed during the upload and the new mission crosses it: never
                    # resume into it; the vehicle keeps holding and the loop plans again at once
                    self.state = "held"
                    self.event("resume-withheld", f"{reason}: obstacles changed while mission v{version} was "
                               f"uploaded and it crosses them; the vehicle keeps holding and is replanned",
                               version=version)
                    return
                # from AUTO on the vehicle sails the new mission: its fixes count before the state
                # says so (the mission file below can take a second to write on a busy disk)
                self._resuming = True
                texts = len(self.link.statustexts())
                handoff.resume(self.link, seq=1)
                marks["resumed"] = time.monotonic()
                if first:  # armed in AUTO and sailing towards its first waypoint, or why not
                    ok = confirm_start(self.link, mission, seq=1, texts_since=texts,
                                       timeout=max(30.0, self.cfg.vehicle.timeout_s))
                    self.event("start-confirmed", f"{reason}: {ok.describe()}")
            else:
                self.link.upload(mission)
                marks["verified"] = time.monotonic()
            timing = {f"{k}_s": round(t - since, 4) for k, t in marks.items()}
            self.store.save_mission(version, {"reason": reason, "items": views.mission_items(mission),
                                              "path": r.path.tolist(), "route": r.route.cells.tolist(),
                                              "planning_seconds": r.planning_seconds,
                                              "handoff_seconds": time.monotonic() - t0, "parts": len(r.missions),
                                              "complete": r.complete, "timing": {
                                                  "from": "obstacle accepted" if obstacle_change else "replan start",
                                                  "planned_while_braking": braking_plan, **timing}})
            self.version = version
            lon_end, lat_end = self.grid.cell_to_lonlat(np.asarray(r.path)[-1:])[0]
            c = Part(version, mission, r.route.cells, marks["verified"])
            c.last_wp = last_waypoint(  # the path's end is in this part if it is the last
                mission, (float(lat_end), float(lon_end)) if len(r.missions) == 1 else None)
            self.current = c
            self._planned_free = free
            self.state = "running" if started else "uploaded"
            self._resuming = False
            if started:
                # a short part may have been sailed to its end meanwhile: the REACHEDs since the
                # read-back matched (the vehicle held until then) are this mission's
                for t, seq, st_then in list(self._reached_log):
                    if t >= marks["verified"]:
                        self._reached_at_last_wp(seq, st_then)
            self.last_error, self._retry_at, self._attempt = "", None, 0
            self.event("mission", f"{reason}: mission v{version} verified and "
                       f"{'started' if started else 'uploaded'} ({len(mission)} items, {len(r.path)} cells, "
                       f"{r.remaining_cells} to cover, {r.unreachable_cells} unreachable)", version=version)
        except TransportError as err:
            if self.current is None and err.result in START_REFUSALS:
                self.state = "failed"
                self.last_error = str(err)
                self.event("start-failed", f"{reason}: {err}", result=err.result, call=err.call)
                raise  # serve says why (exit 2), never "started"
            self._attempt += 1
            delay = min(self.cfg.service.retry_delay_s * self._attempt, self.cfg.service.retry_max_s)
            self._retry_at = time.monotonic() + delay
            self.state = "held"
            self.last_error = str(err)
            self.event("handoff-failed", f"{reason}: {err}; {self._where_words()}; retry in {delay:.1f} s",
                       result=err.result, call=err.call)
        except (MissionError, GeometryError) as err:  # rtl with home cut off; the vehicle off too far
            if self.current is None:
                raise  # the first plan: serve says why and uploads nothing
            self._attempt += 1
            delay = min(self.cfg.service.retry_delay_s * self._attempt, self.cfg.service.retry_max_s)
            self._retry_at = time.monotonic() + delay
            self.state = "held"
            self.last_error = str(err)
            self.event("plan-failed", f"{reason}: {err}; the vehicle is left holding (the old mission is "
                       f"not resumed); retry in {delay:.1f} s")


def _where_words_of(link, lost: bool) -> str:
    """What is known of the vehicle after a failed hand-over, in words: never "holding" unless the
    vehicle itself last said so."""
    st = link.status()
    if lost:
        return (f"the link is lost; the vehicle was last reported {st.mode_name}, "
                f"{'armed' if st.armed else 'disarmed'} (it holds only if POSHOLD took)")
    state = f"the vehicle reports {st.mode_name}, {'armed' if st.armed else 'disarmed'}"
    return state + (": it is left holding" if st.mode == ArduSubMode.POSHOLD else "")


def _outside_m(grid, lat: float, lon: float) -> float:
    """How far (lat, lon) is outside the survey area, metres (0 inside)."""
    e, n = grid.lonlat_to_metres(lon, lat)
    return float(grid.area_m.distance(shapely.Point(float(e), float(n))))
