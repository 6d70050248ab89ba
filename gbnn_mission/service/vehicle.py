"""One vehicle of the service: its link, what it reports, the part it sails and its hand-over
primitives. A single ``[vehicle]`` is a fleet of one: the service (:mod:`.runner`) holds a list
of these and drives each the same way; a vehicle never plans.

Its transport's reader thread hands it every message (:meth:`Vehicle._on_message`: fixes,
MISSION_CURRENT and MISSION_ITEM_REACHED, sonar scans, a failsafe STATUSTEXT; docs/service.md,
"Threads and the control loop"). The link itself is watched by the transport
(``vehicle.link_timeout_s``, reconnects with a back-off up to ``vehicle.reconnect_max_s``).
"""

from __future__ import annotations

import contextlib
import re
import threading
import time
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.export.views import status_position
from gbnn_mission.fleet.report import vehicle_colour
from gbnn_mission.replan.coverage import TrackCoverage
from gbnn_mission.replan.obstacle_map import SonarScans
from gbnn_mission.replan.progress import (
    FINISH_MARGIN_M,
    WPNAV_RADIUS_M,
    Part,
    part_done,
    reached_end,
)
from gbnn_mission.service.config import FleetSection, VehicleSection
from gbnn_mission.transport import ArduSubMode, handoff
from gbnn_mission.transport.params import set_acceptance_radius

#: ArduSub's STATUSTEXTs of its GCS failsafe ("MYGCS: 255, heartbeat lost" on the SITL; the mock
#: says "GCS Failsafe")
GCS_FAILSAFE = re.compile(r"gcs.*(failsafe|heartbeat lost)|heartbeat lost", re.IGNORECASE)


class Vehicle:
    """One vehicle (``index`` from 0 in the config's order). ``event(kind, message, **fields)``
    records an event; ``wake()`` wakes the service's loop; ``store`` keeps its missions and track;
    ``in_fleet``: its events name it."""

    def __init__(self, index: int, cfg: VehicleSection, fleet: FleetSection, *, grid, store, connect_fn,
                 transport_options: dict, event, wake, sonar: bool, in_fleet: bool,
                 acceptance_radius_m: float = 0.0, connect_lock=None):
        self.index, self.cfg, self.fleet, self.grid, self.store = index, cfg, fleet, grid, store
        self.name = cfg.name or f"v{index + 1}"
        self.in_fleet = in_fleet
        self._connect_fn, self._topts, self._event, self._wake = connect_fn, dict(transport_options), event, wake
        self._use_sonar = sonar
        self.acceptance_radius_m = acceptance_radius_m
        #: held while a MAVSDK link is made: its native ``Mavsdk()`` crashed the process
        #: (segmentation fault) when three were made at once on three threads
        self._connect_lock = connect_lock if connect_lock is not None else threading.Lock()
        self.link = None
        self.home: tuple[float, float] | None = cfg.dock_latlon
        self.wp_radius_m = WPNAV_RADIUS_M
        #: the cells its fixes passed over while it sailed its parts (tracker) and the water it
        #: swept (swept): its own, so two vehicles' fixes are never joined
        self.coverage = TrackCoverage(grid)
        self.tracker, self.swept = self.coverage.tracker, self.coverage.swept
        self.track: list[tuple] = [tuple(p) for p in store.load_track()]
        self.track_buf: list[tuple] = []
        self.sonar = SonarScans()
        self.current: Part | None = None
        self.version = int(store.meta.get("mission_version", 0))
        self.state = "connecting"
        self.last_error = ""
        #: a failed hand-over's next try (monotonic) and how many failed in a row (the back-off)
        self.retry_at: float | None = None
        self.attempts = 0
        #: True once the service starts missions itself (vehicle.start) or the operator started one
        self.operate = cfg.start
        #: the state when the link was lost, and whether it was seen armed at the last tick
        self.before_loss = "running"
        self.armed_seen = False
        #: why it dropped out of the fleet (None while it takes part), when, and what it was last
        #: seen doing (status, part): a vehicle gone silent may still sail it
        self.dropped: str | None = None
        self.dropped_at = 0.0
        self.lost_share: tuple | None = None
        #: (monotonic) when the link was last restored and read back
        self.back_at = 0.0
        #: the vehicle clock (s) at which a waiting vehicle starts its mission (a launch delay)
        self.resume_at: float | None = None
        #: obstacle changes to act on once no job of its runs: (reason, since) to replan for, and
        #: to check its new mission against (the change came while it was planned or handed over)
        self.pending: tuple[str, float] | None = None
        self.recheck: tuple[str, float] | None = None
        self.job = None
        #: held by whoever hands it a mission or re-divides (one at a time per vehicle)
        self.busy = threading.Lock()
        self.resuming = False  # a hand-over is under way: in AUTO it sails the new mission
        self.uploading = False  # its mission upload and read-back run
        self._tlock = threading.Lock()  # the tracker and its fixes: the loop's and the reader's
        #: every fix since the loop last followed, in order: (wall time, lon, lat, z, surveying,
        #: vehicle time); wall time None for a reached last waypoint (it covers; no fix of the track)
        self._fixes: list[tuple] = []
        #: (monotonic, seq, state just before) of the latest MISSION_ITEM_REACHEDs
        self.reached_log: deque = deque(maxlen=64)
        #: (monotonic) when the latest MISSION_CURRENT saying ACTIVE came
        self.active_at: float | None = None
        #: (monotonic, text) of the latest failsafe STATUSTEXT (fleet.failsafe_texts)
        self.failsafe: tuple[float, str] | None = None
        self._armed_at: float | None = None  # armed since (monotonic), while it is out
        #: (monotonic) the next try of a vehicle not connected at start
        self.next_connect = 0.0
        #: its first start in this run was confirmed (transport/start.py confirm_start)
        self.confirmed = False
        #: navigable cells its last replan found it could not reach
        self.unreachable = 0
        #: its last replan planned every cell left (no horizon)
        self.plan_complete = False

    def say(self, kind: str, message: str, **fields) -> None:
        """An event of this vehicle (named in the message in a fleet; ``vehicle`` always)."""
        self._event(kind, f"{self.name}: {message}" if self.in_fleet else message, vehicle=self.name, **fields)

    # -- the link -----------------------------------------------------------------------------

    def connect(self) -> None:
        """Connect (bounded by the transport's own timeouts), wait for a fix, set the acceptance
        radius, learn home. Raises :class:`TransportError` / :class:`InputError`."""
        v = self.cfg
        # a fleet's fleet.reconnect_s caps every vehicle's back-off (its key from before the
        # transport reconnected by itself)
        reconnect_max_s = min(v.reconnect_max_s, self.fleet.reconnect_s) if self.in_fleet else v.reconnect_max_s
        with self._connect_lock if v.transport == "mavsdk" else contextlib.nullcontext():
            link = self._connect_fn(v.connect, v.transport, heartbeat_hz=v.heartbeat_hz, system_id=v.system_id,
                                    component_id=v.component_id, link_timeout_s=v.link_timeout_s,
                                    reconnect_max_s=reconnect_max_s, **self._topts)
        try:
            st = link.wait_status(lambda s: s.lat is not None, v.timeout_s)
            if self.acceptance_radius_m:  # before the first upload: nothing half-done
                r = set_acceptance_radius(link, self.acceptance_radius_m)
                self.wp_radius_m = r.metres
                self.say("wp-radius", r.describe(), param=r.param, read_back=r.read_back)
            home = st.home or (None if self.home else link.request_home(timeout=min(3.0, v.timeout_s)))
        except TransportError:
            link.close()
            raise
        link.add_listener(self._on_message)
        link.add_event_listener(lambda kind, message, **f: self.say(kind, message, **f))
        self.link = link
        self.state = "idle"
        if self.home is None:
            self.home = (home[0], home[1]) if home else (st.lat, st.lon)
            if not home:
                self.say("home-unknown", f"the vehicle reports no home; its position at connect "
                         f"({st.lat:.7f},{st.lon:.7f}) is taken as home (an rtl end returns there)")

    def status(self):
        return self.link.status() if self.link is not None else None

    def position(self) -> tuple[float, float] | None:
        st = self.status()
        return None if st is None or st.lat is None else (st.lat, st.lon)

    def lost(self) -> bool:
        return self.link is not None and self.link.link_lost()

    def unheard(self) -> bool:
        """Lost (the transport says so, after ``vehicle.link_timeout_s``) or silent for
        ``fleet.silent_s``, which may be the shorter: a vehicle that dropped out silent is not
        heard again until a HEARTBEAT comes."""
        return self.lost() or self.silent_for() >= self.fleet.silent_s

    def silent_for(self) -> float:
        """Wall seconds since its last HEARTBEAT (0 before the first)."""
        st = self.status()
        if st is None or st.heartbeat_at is None:
            return 0.0
        return time.monotonic() - st.heartbeat_at

    def close(self) -> None:
        if self.link is not None:
            self.link.close()

    def _on_message(self, name: str, f: dict) -> None:
        """The transport's reader thread."""
        now = time.monotonic()
        if name == "GLOBAL_POSITION_INT":
            # every fix is kept, with whether the vehicle sailed its part then (the state reported
            # just before it): the coverage misses none however late the loop runs (a sped-up
            # vehicle sails metres between two ticks; a lane's end cut short is a cell left out)
            st = self.status()
            surveying = (self.dropped is None and (self.state == "running" or self.resuming)
                         and st is not None and bool(st.armed) and st.mode == ArduSubMode.AUTO)
            with self._tlock:
                self._fixes.append((time.time(), f["lon"] / 1e7, f["lat"] / 1e7, f["relative_alt"] / 1000,
                                    surveying, f["time_boot_ms"] / 1000))
            self._wake()
        elif name == "OBSTACLE_DISTANCE":
            if self._use_sonar and self.dropped is None:
                self.sonar.take(f, self.status())
                self._wake()
        elif name == "MISSION_CURRENT":
            if f.get("mission_state") == mavlink.MISSION_STATE_ACTIVE:
                self.active_at = now
        elif name == "MISSION_ITEM_REACHED":
            # judged with the state reported just before it: a disarmed ArduSub in AUTO reports
            # every remaining item at once, far from them
            st = self.status()
            self.reached_log.append((now, f.get("seq"), st))
            self.reached(f.get("seq"), st)
        elif name == "STATUSTEXT":
            text = f.get("text", "")
            text = text.decode(errors="replace") if isinstance(text, (bytes, bytearray)) else str(text)
            text = text.rstrip("\x00")
            if any(p.lower() in text.lower() for p in self.fleet.failsafe_texts) and not GCS_FAILSAFE.search(text):
                self.failsafe = (now, text)

    def reached(self, seq, st) -> None:
        """A MISSION_ITEM_REACHED ``seq`` (``st``: the state just before it): the part is finished
        if it is its end (:func:`~gbnn_mission.replan.progress.reached_end`) while it runs."""
        c = self.current
        taken, _ = reached_end(c, seq, st, self.wp_radius_m + FINISH_MARGIN_M)
        if not taken or not (self.state == "running" or self.resuming):
            return
        # it is at the waypoint (ArduSub reaches within 0.2 m): its track reaches it too, even
        # when the last fix sampled came before it (a sped-up vehicle, a busy machine)
        with self._tlock:
            self._fixes.append((None, c.last_wp[2], c.last_wp[1], None, True, None))
        c.finished = True
        self._wake()

    def replay_reached(self, since: float) -> None:
        """A short part may have been sailed to its end before it was made current: the REACHEDs
        since its read-back matched (the vehicle held until then) are its own."""
        for t, seq, st in list(self.reached_log):
            if t >= since:
                self.reached(seq, st)

    # -- coverage -----------------------------------------------------------------------------

    def follow(self) -> None:
        """Mark the cells its fixes pass over while it sails its part, from every fix received
        since the last call, in order; the track gets every fix."""
        st = self.status()
        with self._tlock:
            fixes, self._fixes = self._fixes, []
            if st is None or st.lat is None or self.dropped:
                self.coverage.break_track()
            for t, lon, lat, z, _, _ in fixes:
                if t is not None and (not self.track or tuple(self.track[-1][1:3]) != (lon, lat)):
                    self.track.append((t, lon, lat, z))
                    self.track_buf.append((t, lon, lat, z))
            self.coverage.follow([(lon, lat, surveying and not self.dropped, vt)
                                  for _, lon, lat, _, surveying, vt in fixes])

    def part_finished(self, now: float) -> bool:
        """Its part's last survey waypoint reached while sailing, or the part COMPLETE here."""
        st, c = self.status(), self.current
        return (self.state == "running" and c is not None and st is not None
                and part_done(c, st, now, self.wp_radius_m + FINISH_MARGIN_M, active_at=self.active_at))

    # -- hand-over primitives -----------------------------------------------------------------

    def hold(self) -> tuple[float, float]:
        """Stop an armed vehicle (or one in AUTO/GUIDED: disarmed in AUTO ArduSub still steps
        through its items) and return where it holds; one disarmed at its dock is left as it is.
        Never decided from the cached mode alone: just after a resume to AUTO the 1 Hz HEARTBEAT
        still says POSHOLD (issue 22), so an armed vehicle is always braked."""
        st = self.link.status()
        if st.armed or st.mode in (ArduSubMode.AUTO, ArduSubMode.GUIDED):
            return handoff.hold(self.link)
        return st.lat, st.lon

    def wait_for(self, delay_s: float | None, *, retry_s: float) -> None:
        """Hold (state ``waiting``) and start after ``delay_s`` of its own clock; None: ``retry_s``
        later the service checks again whether it may start."""
        st = self.link.status()
        self.resume_at = (st.fix_time_s or 0.0) + (retry_s if delay_s is None else delay_s)
        self.state = "waiting"

    def due(self) -> bool:
        """A waiting vehicle whose launch delay is over (by its own clock)."""
        st = self.status()
        return (self.state == "waiting" and self.resume_at is not None and st is not None
                and st.fix_time_s is not None and st.fix_time_s >= self.resume_at)

    def running_job(self) -> bool:
        return self.job is not None and not self.job.done()

    # -- dropping out of a fleet and coming back ----------------------------------------------

    def drop(self, cause: str) -> None:
        """Take it out of the fleet: it keeps no share (the service re-divides)."""
        self.lost_share = (self.status(), self.current)
        self.dropped, self.dropped_at = cause, time.monotonic()
        self.state = "dropped"
        self.current = None
        self.resume_at = None
        self.pending = self.recheck = None
        self.failsafe = None
        self._armed_at = None
        if cause.startswith("link silent") and self.link is not None:
            # it may hear us while we do not hear it: without our HEARTBEATs its GCS failsafe
            # (FS_GCS_ENABLE) stops it, and the others may take its cells (division.py)
            self.link.heartbeats_paused = True
            if not self.link.pauses_heartbeats:
                self.say("heartbeats-not-paused", f"its {self.link.name} link still sends HEARTBEATs: if it "
                         "hears us while we do not hear it, its GCS failsafe stays off and it may sail on "
                         "(use pymavlink for a fleet: docs/fleet.md)")
        with self._tlock:
            self.coverage.break_track()

    def swept_water(self):
        """The water its track has swept (projected metres)."""
        with self._tlock:
            return self.swept.swept

    def may_rejoin(self) -> bool:
        """A vehicle that dropped out may take a share again: heard, with no failsafe text, and
        armed (disarmed: only one out for its link) for ``fleet.rejoin_s``; a vehicle a leak or
        the battery disarmed is never armed unasked (docs/fleet.md, "Dropping out and rejoining")."""
        if self.dropped is None or self.link is None or self.running_job() or self.unheard():
            return False
        now = time.monotonic()
        if not self.status().armed:
            self._armed_at = None
            if not (self.dropped.startswith("not connected")
                    or (self.dropped.startswith("link silent") and self.cfg.rearm_after_failsafe)):
                return False
        elif self._armed_at is None:
            self._armed_at = now  # armed (or still armed) from here: counted for rejoin_s too
        since = max(self.dropped_at, self.back_at, self._armed_at or 0.0,
                    self.failsafe[0] if self.failsafe else 0.0)
        return now - since >= self.fleet.rejoin_s

    def rejoin(self) -> None:
        if self.link is not None:
            self.link.heartbeats_paused = False
        self.dropped = None
        self.lost_share = None
        self.state = "idle"

    def entry(self, share_cells: int, share_of: int) -> dict:
        """This vehicle in ``status()["vehicles"]``: name, colour, position, state, mission version,
        share (cells assigned and still to cover, and as a fraction of ``share_of``) and its link."""
        st = self.status()
        pos = {} if st is None else status_position(st)
        return {"name": self.name, "colour": vehicle_colour(self.index), "state": self.state,
                "mission_version": self.current.version if self.current else self.version,
                "share_cells": share_cells, "share": share_cells / share_of if share_of else 0.0,
                "swept_cells": int(self.tracker.covered.sum()), "dropped": self.dropped,
                "last_error": self.last_error, **pos, "link": self.link_status()}

    def link_status(self) -> dict:
        """The link as the operator needs it: lost or not, for how long, since the last HEARTBEAT."""
        link = self.link
        if link is None:
            return {"lost": None, "lost_s": None, "heartbeat_age_s": None, "reconnects": 0}
        st, now = link.status(), time.monotonic()
        lost = link.lost_since
        return {"lost": lost is not None, "lost_s": None if lost is None else round(now - lost, 1),
                "heartbeat_age_s": None if st.heartbeat_at is None else round(now - st.heartbeat_at, 2),
                "reconnects": link.reconnects}

    def where_words(self) -> str:
        """What is known of it after a failed hand-over (:func:`handoff.where_words`)."""
        return handoff.where_words(self.link.status(), lost=self.lost())
