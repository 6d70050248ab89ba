"""The replanning service for a fleet: one survey, one coverage map, one mission per vehicle.

``serve`` with ``[[vehicle]]`` entries in its config runs a :class:`FleetService`. It composes
the single-vehicle service's parts rather than extending :class:`~gbnn_mission.service.runner.Service`:
the same obstacle map, coverage tracking, state folder, HTTP API and replan
(:func:`~gbnn_mission.service.replan.replan`), the same safe hand-over per vehicle
(:mod:`gbnn_mission.transport.handoff`, driven by :class:`~gbnn_mission.service.fleet_vehicle.FleetVehicle`),
and the planning half's :func:`gbnn_mission.fleet.divide` to share the cells out.

- **Start**: connect every vehicle, divide the survey from where they are (each cell in one
  vehicle's share), hand each its mission; a vehicle with a launch delay (the plan's separation)
  starts once its own clock has run that long.
- **Coverage**: one map for the fleet, the union of every vehicle's own tracked cells.
- **A share done** (its last survey waypoint reached): that vehicle's own remaining cells are
  replanned from where it is (``replan`` with every cell outside its share passed as covered),
  or it is ``done``.
- **Obstacles** (API, watched folder, sonar): every vehicle whose remaining mission crosses a new
  obstacle is replanned; cells freed by a removed obstacle go to the share of the vehicle whose
  cells are nearest, and that vehicle is replanned.
- **Dropout** (:mod:`~gbnn_mission.service.fleet_vehicle`: link silent, disarmed outside the
  service's doing, failsafe text): the vehicle is taken out (still in AUTO on a live link, it is
  switched to POSHOLD), every remaining vehicle is held, the cells left (its and theirs) are
  divided again among them from where they hold, and each gets its new mission. The time from
  the detection to the last read-back is recorded (:attr:`FleetService.divisions`).
- **Coming back**: heard again for ``fleet.rejoin_s`` and armable: it is given a share in a new
  division of what is left.

Threads: the control loop (one for the fleet), a pool for the vehicles' hand-overs (in parallel),
each link's reader and heartbeat, a reconnecting thread per silent vehicle, the HTTP server and
the folder watcher; all stopped, bounded, by :meth:`FleetService.stop`.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import wait as wait_futures

import numpy as np
from shapely.geometry import Point

from gbnn_mission.errors import (
    GBNNMissionError,
    GeometryError,
    InputError,
    MissionError,
    ParameterError,
    PlanningError,
    TransportError,
)
from gbnn_mission.fleet import divide
from gbnn_mission.fleet.assign import DEFAULT_SEPARATION_CELLS
from gbnn_mission.fleet.separation import TimedTrack, closest_approach, delay_steps
from gbnn_mission.geo.launch import launch_entry
from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.mission.build import build_mission
from gbnn_mission.mission.duration import descent_time_s
from gbnn_mission.path.route import route_clear
from gbnn_mission.pipeline import return_route
from gbnn_mission.service import obstacles as obs
from gbnn_mission.service import views
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.core import ServiceCore
from gbnn_mission.service.fleet_vehicle import FleetVehicle, moving
from gbnn_mission.service.part import legs_clear
from gbnn_mission.service.replan import NoClearLeg, clear_entry, replan
from gbnn_mission.service.state import StateStore
from gbnn_mission.transport import ArduSubMode, connect, handoff

SAVE_EVERY_S = 0.5
#: a vehicle no launch delay keeps clear of the others yet holds and is checked again this much
#: later (its own clock, simulated seconds on a sped-up vehicle)
SEPARATION_RETRY_S = 5.0
#: above this z (m relative to home) a vehicle is at the surface: out of the others' way when at rest
SURFACE_Z_M = -0.5
#: how long stop() waits for the vehicles' running jobs (hand-overs) to end, wall seconds
STOP_JOBS_S = 20.0
log = logging.getLogger("gbnn_mission.service.fleet")


def hold_delay(track: TimedTrack, others, separation_m: float, *, speed_m_s: float = 1.0,
               max_delay_s: float | None = None, floor_s: float = 0.0):
    """The shortest delay that keeps ``track`` ``separation_m`` clear of every other track.

    ``track`` is a vehicle's new mission timed from now (``waits``: it holds at its first point
    until its delay is over, in the water); ``others`` is [(TimedTrack, delay_s)], the other
    vehicles' remaining tracks from now. The delays tried are
    :func:`~gbnn_mission.fleet.separation.delay_steps` (those of ``divide``), from ``floor_s``,
    up to ``max_delay_s`` (default: a quarter of the track's duration, at least 10 minutes).

    Returns ``(delay_s, closest)``: ``delay_s`` None when no delay tried keeps it clear;
    ``closest`` (index into ``others``, distance m, time s from now) the closest approach with
    that delay (with no delay at all when None), or None when there are no others.

    >>> import numpy as np
    >>> a = TimedTrack(np.array([[0.0, -10], [0, 10]]), np.array([0.0, 20]), stays=False, waits=True)
    >>> b = TimedTrack(np.array([[-10.0, 0], [10, 0]]), np.array([0.0, 20]), stays=False)
    >>> hold_delay(a, [(b, 0.0)], 5.0)[0] > 0
    True
    """
    if max_delay_s is None:
        max_delay_s = max(600.0, 0.25 * track.duration_s)
    steps = delay_steps(separation_m, speed_m_s, max_delay_s)
    steps = np.r_[floor_s, steps[steps > floor_s]]

    def closest(d):
        found = [(k, *closest_approach(track, t, delay_a=float(d), delay_b=float(db)))
                 for k, (t, db) in enumerate(others)]
        return min(found, key=lambda c: c[1], default=None)

    for d in steps:
        c = closest(d)
        if c is None or not c[1] < separation_m:
            return float(d), c
    return None, closest(floor_s)


class FleetService(ServiceCore):
    """One survey on the vehicles of ``cfg.vehicles``. ``start()`` returns once every connected
    vehicle has its first mission (or raises, uploading nothing, if the survey cannot be planned)."""

    def __init__(self, cfg: ServiceConfig, *, connect_fn=connect, transport_options: dict | None = None):
        if not cfg.is_fleet:
            raise InputError(f"{cfg.source or 'config'}: no [[vehicle]] entries; a single [vehicle] table "
                             "is served by gbnn_mission.service.runner.Service")
        names = tuple(v.name for v in cfg.vehicles)
        super().__init__(cfg, fingerprint_extra=(repr(("fleet", names)),))
        m = cfg.mission
        fp = self.fingerprint
        shape = self.base_free.shape
        loaded = self.store.load_covered(shape)
        self._restored = np.zeros(shape, bool) if loaded is None else loaded
        connect_lock = threading.Lock()  # MAVSDK links are made one at a time (fleet_vehicle.py)
        self.vehicles = [FleetVehicle(k, vc, cfg.fleet, grid=self.grid, connect_fn=connect_fn,
                                      transport_options=dict(transport_options or {}), event=self.event,
                                      acceptance_radius_m=m.acceptance_radius_m, connect_lock=connect_lock)
                         for k, vc in enumerate(cfg.vehicles)]
        self.vstores = {v.name: StateStore(cfg.service.state_dir / "vehicles" / v.name, fp) for v in self.vehicles}
        for v in self.vehicles:
            v.version = int(self.vstores[v.name].meta.get("mission_version", 0))
        #: which vehicle each cell is assigned to (its index; -1: none, covered or not navigable)
        self.owner = np.full(shape, -1, np.int16)
        #: (monotonic time, copy of :attr:`owner`) at every change of the shares
        self.owner_history: list[tuple[float, np.ndarray]] = []
        #: every division: reason, vehicles, cells, and seconds from the detection (or start) to
        #: each vehicle's verified read-back
        self.divisions: list[dict] = []
        self._planned_free = self.obstacles.free()
        self._jobs: dict[str, object] = {}
        self._pending: dict[str, str] = {}  # vehicles to replan for an obstacle change, and why
        #: vehicles whose job ran when obstacles changed: their mission is checked once it ends
        self._recheck: dict[str, str] = {}
        #: one separation check and start at a time: a vehicle is checked against the others'
        #: missions as they are once theirs have been checked and set
        self._sep_lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=len(self.vehicles) + 2, thread_name_prefix="fleet")

    # -- the map ------------------------------------------------------------------------------

    def covered(self) -> np.ndarray:
        """The fleet's coverage map: every vehicle's tracked cells, and those restored."""
        out = self._restored.copy()
        for v in self.vehicles:
            out |= v.tracker.covered
        return out

    def _coverage_changed(self) -> bool:
        changed = any(v.tracker.changed for v in self.vehicles)
        for v in self.vehicles:
            v.tracker.changed = False
        return changed

    def _take_tracks(self):
        out = {}
        for v in self.vehicles:
            out[v.name], v.track_buf = v.track_buf, []
        return out

    def _write_tracks(self, tracks) -> None:
        for name, buf in tracks.items():
            self.vstores[name].append_track(buf)

    def active(self) -> list[FleetVehicle]:
        """The vehicles that take part now (connected, not dropped out)."""
        return [v for v in self.vehicles if v.dropped is None and v.link is not None]

    # -- obstacles (the API, the folder watcher; the single-vehicle service's entry points) ----

    # -- events, status and views -------------------------------------------------------------

    def reachable(self, free: np.ndarray | None = None) -> np.ndarray:
        """Cells some vehicle that takes part can reach from its cell, plus those covered."""
        free = self.free() if free is None else free
        reach = np.zeros_like(free)
        found = False
        for v in self.active():
            p = v.position()
            if p is None:
                continue
            x, y = self.grid.lonlat_to_cell(p[1], p[0])
            if 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x]:
                reach |= reachable_mask(free, (x, y))
                found = True
            else:
                found = False
                break  # at its dock or inside a clearance: count every navigable cell
        if not found:
            reach = free.copy()
        return reach | (self.covered() & free)

    def shares(self, free: np.ndarray | None = None, covered: np.ndarray | None = None) -> dict[str, int]:
        """Cells assigned to each vehicle and still to cover."""
        free = self.free() if free is None else free
        covered = self.covered() if covered is None else covered
        left = self.owner[free & ~covered]
        return {v.name: int(np.count_nonzero(left == v.index)) for v in self.vehicles}

    def status(self) -> dict:
        with self._lock:
            free = self.free()
            covered = self.covered()
            reach = self.reachable(free)
            cov = covered & reach
            n = int(reach.sum())
            shares = self.shares(free, covered)
            total = sum(shares.values())
            vehicles = [v.entry(shares[v.name], total) for v in self.vehicles]
            first = next((e for e in vehicles if e.get("lat") is not None), {})
            out = {
                "state": self.state, "mission_version": max((v.version for v in self.vehicles), default=0),
                "covered_cells": int(cov.sum()), "navigable_cells": int(free.sum()), "reachable_cells": n,
                # nothing reachable (obstacles take every cell): the survey's share covered, not 100 %
                "coverage_rate": float(cov.sum() / n) if n else obs.survey_share(self.grid, covered),
                "obstacles": len(self.obstacles), "last_error": self.last_error,
                "vehicle": {k: first.get(k) for k in ("lat", "lon", "z", "heading_deg", "mode", "armed",
                                                      "mission_seq", "mission_state")} if first else {},
                "vehicles": vehicles,
            }
        out["events"] = self.store.events(20)  # outside the lock the reader thread needs
        return out

    def mission_json(self) -> dict:
        out = []
        for v in self.vehicles:
            c = v.current
            out.append({"name": v.name, "version": c.version if c else v.version,
                        "items": views.mission_items(c.mission if c else None),
                        "path": c.path.tolist() if c else []})
        first = out[0] if out else {"version": 0, "items": [], "path": []}
        return {"version": first["version"], "items": first["items"], "path": first["path"], "vehicles": out}

    def mission_geojson(self) -> dict:
        parts = []
        for v in self.vehicles:
            st = v.status()
            seq = (st.mission_seq if st is not None else 1) or 1
            parts.append(views.tagged(views.mission_line(v.current.mission if v.current else None, seq),
                                      vehicle=v.name, colour=views.vehicle_colour(v.index)))
        return views.merged(parts)

    def track_geojson(self) -> dict:
        return views.merged(views.tagged(views.track_line(list(v.track)), vehicle=v.name,
                                         colour=views.vehicle_colour(v.index)) for v in self.vehicles)

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> "FleetService":
        """Connect every vehicle, serve the API, divide the survey and hand over the first
        missions, start the loop. A vehicle that cannot be reached joins when it answers; none
        reachable raises :class:`TransportError`."""
        futures = {v.name: self._pool.submit(v.connect) for v in self.vehicles}
        errors = {}
        for v in self.vehicles:
            try:
                futures[v.name].result()
            except (TransportError, InputError, OSError) as err:
                errors[v.name] = err
        if len(errors) == len(self.vehicles):
            first = next(iter(errors.values()))
            raise TransportError("no vehicle of the fleet answered: " + "; ".join(
                f"{n}: {e}" for n, e in errors.items()), call="connect",
                result=getattr(first, "result", "")) from first
        for v in self.vehicles:
            if v.name in errors:
                v.drop(f"not connected at start: {errors[v.name]}")
                self.event("dropout", f"{v.name}: not connected at start ({errors[v.name]}); it joins "
                           "when it answers", vehicle=v.name)
        self.event("start", "resumed from the state folder" if self.store.resumed else "new survey",
                   covered=int(self._restored.sum()), vehicles=[v.name for v in self.active()])
        self._start_http_and_watcher()
        # at the surface (on their docks) unless a restarted service finds them at depth
        at_surface = all((st := v.status()) is None or st.z is None or st.z > SURFACE_Z_M for v in self.active())
        self._divide("resumed" if self.store.resumed else "initial plan", since=time.monotonic(),
                     at_surface=at_surface, first=True)
        self._spawn(self._loop, "control")  # first: the vehicles sail from here on, tracked
        route_clear(np.array([[0, 0], [1, 1]]), np.ones((2, 2), bool))  # load its compiled code now
        return self

    def stop(self) -> None:
        """Stop every thread (bounded), flush the state, close the links (idempotent)."""
        self._stop_threads()
        # the vehicles' jobs end within their transports' own timeouts; waited for, bounded
        wait_futures([j for j in self._jobs.values() if j is not None], timeout=STOP_JOBS_S)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._persist(force=True)
        for v in self.vehicles:
            v.close()

    # -- the control loop ---------------------------------------------------------------------

    def _tick(self) -> None:
        for v in self.vehicles:
            v.follow()
        if self.cfg.service.sonar:
            self._sonar()
        self._persist()
        now = time.monotonic()
        out = [(v, cause) for v in self.active() if (cause := v.dropout_cause())]
        if out:
            self._dropouts(out, now)
            return
        back = []
        for v in self.vehicles:
            if v.dropped is None:
                continue
            if v.rejoin_ready:
                back.append(v)
            elif v.may_rejoin() and not self._running(v):
                self._submit(v, v.try_arm)
        if back:
            for v in back:
                v.rejoined()
                self.event("rejoin", f"{v.name} is back (heard for {self.cfg.fleet.rejoin_s:g} s, armed): "
                           "it is given a share", vehicle=v.name)
            self._divide(f"{', '.join(v.name for v in back)} back", since=now)
            return
        if self._retry_at is not None and now >= self._retry_at:
            self._retry_at = None
            self._divide("retry after failure", since=now)
            return
        if self._dirty:
            self._obstacles_changed()
        for v in self.active():
            if self._running(v):
                continue
            if v.name in self._recheck:
                why = self._recheck.pop(v.name)
                c = v.current
                if c is not None and v.state != "done" and not self._mission_clear(v, self.free()):
                    self._pending.setdefault(v.name, why)
                elif c is not None:
                    self.event("kept", f"{why}: {v.name}'s mission v{c.version}, handed over meanwhile, is "
                               "clear of it; kept", vehicle=v.name)
            if v.name in self._pending:
                v.state = "replanning"
                self._submit(v, self._replan_vehicle, v, self._pending.pop(v.name), False)
            elif v.due():
                self._submit(v, self._start_waiting, v)
            elif v.part_finished():
                v.state = "replanning"
                self._submit(v, self._replan_vehicle, v, "share part complete", True)
            elif v.state == "held" and now >= getattr(v, "retry_at", 0.0):
                v.state = "replanning"
                self._submit(v, self._replan_vehicle, v, "retry after failure", False)
        if self.state == "running" and self.active() and all(
                v.state == "done" and not self._running(v) for v in self.active()):
            self.state = "done"
            st = self.status()
            self.event("done", f"every vehicle's share is covered; coverage {st['coverage_rate']:.1%} "
                       f"({st['covered_cells']}/{st['reachable_cells']} cells)")

    def _sonar(self) -> None:
        """Every vehicle's sonar contacts become obstacles, as the single vehicle's do: the
        vehicles whose missions cross one are replanned (before, a fleet ignored the sonar)."""
        for v in self.active():
            self._add_sonar_contact(v.sonar, v.name)

    def _running(self, v: FleetVehicle) -> bool:
        job = self._jobs.get(v.name)
        return job is not None and not job.done()

    def _submit(self, v: FleetVehicle, fn, *args) -> None:
        self._jobs[v.name] = self._pool.submit(self._guarded, fn, *args)

    def _guarded(self, fn, *args) -> None:
        try:
            fn(*args)
        except Exception as err:  # a job's failure is reported; the loop goes on
            if not isinstance(err, GBNNMissionError):
                log.exception("fleet job")
            self.last_error = f"{type(err).__name__}: {err}"
            self.event("error", self.last_error)

    def _start_waiting(self, v: FleetVehicle) -> None:
        """A waiting vehicle's delay is over: check its separation from the others as they are now
        (:meth:`_separation_delay`) and start it, or let it wait longer."""
        with v.busy, self._sep_lock:
            if v.state != "waiting" or v.dropped is not None or v.current is None:
                return
            try:
                d = self._separation_delay(v, v.current.mission, "launch")
                if d is None or d > 0:
                    v.wait_for(d, retry_s=SEPARATION_RETRY_S)
                    return
                v.start_now()
                self.event("launch", f"{v.name}: launch delay over, mission v{v.version} started", vehicle=v.name)
            except TransportError as err:
                self._failed(v, "launch", err)

    # -- separation between vehicles, mid-survey ----------------------------------------------

    def separation_m(self) -> float:
        s = self.cfg.fleet.separation_m
        return DEFAULT_SEPARATION_CELLS * self.grid.cell_size if s is None else float(s)

    def _track(self, here, items, *, surfaced: bool, waits: bool) -> TimedTrack:
        """From (lat, lon) ``here`` through the positioned ``items``, timed by the duration model
        (a vehicle at the surface descends on its first leg), as ``divide`` times its plans."""
        lat = [here[0]] + [it.lat for it in items if it.has_position]
        lon = [here[1]] + [it.lon for it in items if it.has_position]
        e, n = self.grid.lonlat_to_metres(np.array(lon), np.array(lat))
        pts = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
        keep = np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 0.01] if len(pts) > 1 else np.ones(1, bool)
        depth = -self.options.z if surfaced and self.options.altitude is None else None
        tr = TimedTrack.from_points(pts[keep], speed_m_s=self.options.speed, depth_m=depth,
                                    stays=self.options.end == "loiter", waits=waits)
        if tr.stays or self.options.altitude is not None:
            return tr
        # it leaves the others' depth at its end, but not at once: it is counted there while it
        # rises (taken as long as the descent; two mocks' ends 14.1 m apart came within 14.3 m
        # of each other when this was not counted, at a 15 m separation)
        up = descent_time_s(-self.options.z)
        return TimedTrack(np.vstack([tr.points, tr.points[-1:]]), np.r_[tr.times, tr.times[-1] + up],
                          stays=False, waits=waits)

    def remaining_track(self, v: FleetVehicle):
        """(TimedTrack from now, delay s) of what ``v`` still sails, or None when it is out of
        the others' way (at rest at the surface, or not heard). Sailing: from where it is through
        its mission's items from the one it heads for; waiting: holding where it is (counted
        when in the water) until its launch, then its mission from item 1; otherwise at rest
        where it is, for ever."""
        # a vehicle gone silent: where it was last heard, sailing what it sailed then
        st, c = v.lost_share if v.dropped is not None and v.lost_share else (v.status(), v.current)
        if st is None or st.lat is None:
            return None
        here = (st.lat, st.lon)
        surfaced = st.z is not None and st.z > SURFACE_Z_M
        if v.state == "waiting" and c is not None:
            delay = max(0.0, (v.resume_at or 0.0) - (st.fix_time_s or 0.0))
            return self._track(here, c.mission.items[1:], surfaced=surfaced, waits=not surfaced), delay
        if moving(st) and c is not None:
            seq = st.mission_seq or 1
            return self._track(here, [it for it in c.mission.items[1:] if it.seq >= seq], surfaced=False,
                               waits=True), 0.0
        if surfaced:
            return None
        e, n = self.grid.lonlat_to_metres(here[1], here[0])
        return TimedTrack(np.array([[float(e), float(n)]]), np.zeros(1), stays=True, waits=True), 0.0

    def _separation_delay(self, v: FleetVehicle, mission, reason: str) -> float | None:
        """The shortest delay (s of ``v``'s clock from now) for which ``v``, holding where it is
        until then and then sailing ``mission`` from item 1, stays ``fleet.separation_m`` (plus
        both vehicles' waypoint radii) clear of every other active vehicle's remaining track
        (:func:`hold_delay`); None when no delay up to the bound does (event ``separation-hold``;
        it keeps holding and is checked again)."""
        st = v.status()
        surfaced = st.z is not None and st.z > SURFACE_Z_M
        mine = self._track((st.lat, st.lon), mission.items[1:], surfaced=surfaced, waits=not surfaced)
        others = [(o, tr) for o in self._maybe_sailing() if o is not v and (tr := self.remaining_track(o)) is not None]
        # the tracks are the waypoint polylines; ArduSub turns for the next waypoint within its
        # waypoint radius of one, so each vehicle may be that far off its polyline: checked with
        # both radii added (at 15 m without them two mocks came within 14.3-14.9 m, 4 runs in 5)
        sep = self.separation_m() + v.wp_radius_m + max((o.wp_radius_m for o, _ in others), default=0.0)
        d, c = hold_delay(mine, [tr for _, tr in others], sep, speed_m_s=self.options.speed or 1.0)
        if d is None:
            o = others[c[0]][0]
            self.event("separation-hold", f"{reason}: {v.name}'s new mission would come within {c[1]:.1f} m of "
                       f"{o.name} (separation {self.separation_m():g} m and both waypoint radii: {sep:g} m) "
                       f"{c[2]:.0f} s from now, and no delay keeps it clear yet: it holds, checked again in "
                       f"{SEPARATION_RETRY_S:g} s", vehicle=v.name,
                       pair=[v.name, o.name], distance_m=c[1], time_s=c[2])
        elif d > 0:
            o = others[hold_delay(mine, [tr for _, tr in others], sep, speed_m_s=self.options.speed or 1.0,
                                  max_delay_s=0.0)[1][0]][0]
            self.event("separation-delay", f"{reason}: {v.name} holds {d:.0f} s before it sails its new mission "
                       f"(else within {sep:g} m of {o.name})", vehicle=v.name, delay_s=d, pair=[v.name, o.name])
        return d

    def _mission_clear(self, v: FleetVehicle, free: np.ndarray) -> bool:
        """``v``'s mission avoids the obstacles: its route's cells, and its own legs from where it
        is checked exactly in metres (a route finished to the edges sails off the cell centres)."""
        c = v.current
        if not route_clear(c.path, free):
            return False
        st = v.status()
        with self._lock:
            hazards = self.obstacles.dynamic_hazards_m()
        return legs_clear(c.mission, self.grid, hazards, here=None if st is None else (st.lat, st.lon),
                          from_seq=(st.mission_seq if st is not None else 1) or 1)

    def _maybe_sailing(self) -> list[FleetVehicle]:
        """The vehicles to keep clear of: those taking part, and those dropped out on a silent
        link (they may still be sailing their old share where they were last heard)."""
        return [o for o in self.vehicles if (o.dropped is None and o.link is not None)
                or (o.dropped is not None and o.dropped.startswith("link silent") and o.lost_share)]

    # -- dropping out -------------------------------------------------------------------------

    def _dropouts(self, out, detected: float) -> None:
        """Take the vehicles of ``out`` [(vehicle, cause)] out and divide what is left among the rest."""
        for v, cause in out:
            left = self.shares().get(v.name, 0)
            st = v.status()
            if not cause.startswith("link silent") and st is not None and (st.armed or st.mode == ArduSubMode.AUTO):
                try:  # still sailing its old share on a live link: it must not sail into the others'
                    handoff.brake(v.link)
                except TransportError as err:
                    self.event("error", f"{v.name}: could not switch to POSHOLD after its dropout ({err})")
            v.drop(cause)
            with self._lock:
                self.owner[self.owner == v.index] = -1
            self.event("dropout", f"{v.name} dropped out ({cause}); its {left} cells left are divided among "
                       f"the others", vehicle=v.name, cause=cause, cells=left)
        self._divide(f"{', '.join(v.name for v, _ in out)} dropped out", since=detected)

    # -- dividing -----------------------------------------------------------------------------

    def _start_cell(self, free: np.ndarray, hazards, v: FleetVehicle, lat: float, lon: float):
        """Where vehicle ``v`` at (lat, lon) enters the grid: its cell when free, else a clear
        transit from its dock (outside the survey) or out of a clearance (replan's rules)."""
        x, y = self.grid.lonlat_to_cell(lon, lat)
        if 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x]:
            return (int(x), int(y))
        e, n = (float(c) for c in self.grid.lonlat_to_metres(lon, lat))
        if not self.grid.area_m.covers(Point(e, n)):
            return launch_entry(self.grid, lat, lon, free=free, keepout_m=hazards,
                                max_transit_m=self.cfg.survey.max_transit_m, what=f"vehicle {v.name} at",
                                limit="survey.max_transit_m").cell
        cell = clear_entry(self.grid, free, e, n, hazards)
        if cell is None and free.any():  # never the nearest cell across a hazard: it holds (replan.py)
            raise NoClearLeg(f"no clear first leg from vehicle {v.name} at {lat:.7f},{lon:.7f}: every straight leg "
                             "to the nearest navigable cells crosses a grown obstacle; it keeps holding")
        return cell

    def _divide(self, reason: str, *, since: float, at_surface: bool = False, first: bool = False) -> None:
        """Hold every vehicle that takes part, divide the cells left among them from where they
        hold (:func:`gbnn_mission.fleet.divide`), and hand each its mission, in parallel.

        ``first``: the start-up division; a planning error then propagates (``serve`` says why
        and nothing is uploaded). Later ones are reported and retried, the vehicles holding."""
        vehicles = self.active()
        if not vehicles:
            self.state = "stalled"
            self.event("stalled", f"{reason}: no vehicle takes part; the cells left wait for one to come back")
            return
        locks = [v.busy for v in vehicles]
        for lk in locks:
            lk.acquire()
        self.state = "dividing"
        self._pending.clear()  # every vehicle gets a new plan of the map as it is now
        record = {"reason": reason, "vehicles": [v.name for v in vehicles], "verified_s": {}}
        try:
            held = list(self._pool.map(self._hold_for_division, vehicles))
            keep = [(v, p) for v, p in zip(vehicles, held) if p is not None]
            if not keep:
                raise TransportError(f"{reason}: no vehicle could be held for the division", call="hold",
                                     result="NOT_STOPPED")
            vehicles = [v for v, _ in keep]
            record["vehicles"] = [v.name for v in vehicles]
            record["held_s"] = time.monotonic() - since
            for v in vehicles:
                v.follow()  # the last fixes before the plan
            free = self.free()
            covered = self.covered() & free
            hazards = self._hazards()
            starts = [self._start_cell(free, hazards, v, lat, lon) for v, (lat, lon) in keep]
            reach = np.zeros_like(free)
            for c in starts:
                reach |= reachable_mask(free, c)
            total = int(np.count_nonzero(reach & ~covered))
            record["cells"] = total
            if total == 0:
                with self._lock:
                    self.owner[:] = -1
                    self.owner_history.append((time.monotonic(), self.owner.copy()))
                for v in vehicles:
                    v.state = "done"
                self.state = "running"
                self.event("divided", f"{reason}: nothing reachable is left to cover", **record)
                self.divisions.append(record)
                return
            take = min(len(vehicles), total)  # fewer cells than vehicles: the first take them
            fp = divide(self.grid, starts[:take], launch_latlons=[p for _, p in keep[:take]], options=self.options,
                        free=free, covered=covered, method=self.cfg.fleet.method,
                        separation_m=self.cfg.fleet.separation_m, at_surface=at_surface,
                        sweep=self.cfg.survey.sweep, rounds=self.cfg.fleet.rounds,
                        # the shares through the cell centres: with the edges finished (issue 23) two
                        # vehicles' passes met at a share's border and a launch was held for ever
                        edges=None)
            record["planned_s"] = time.monotonic() - since
            record["unswept"], record["swept_twice"] = fp.unswept, fp.swept_twice
            if fp.closest is not None and np.isfinite(fp.closest.distance_m):
                record["min_separation_m"] = fp.closest.distance_m
            if not at_surface:
                fp = self._check_holding(fp, [v.name for v in vehicles], record)
            with self._lock:
                self.owner[:] = -1
                for v, vp in zip(vehicles, fp.vehicles):
                    self.owner[vp.part] = v.index
                self.owner_history.append((time.monotonic(), self.owner.copy()))
            self._planned_free = free
            jobs = [self._pool.submit(self._give, v, vp, reason) for v, vp in zip(vehicles, fp.vehicles)]
            for v in vehicles[take:]:
                v.state = "done"
            pending = set(jobs)
            while pending:  # a vehicle resumed sails while the others' hand-overs run: follow it
                _, pending = wait_futures(pending, timeout=0.05)
                for v in self.vehicles:
                    v.follow()
            for v, job in zip(vehicles, jobs):
                t = job.result()
                if t is not None:
                    record["verified_s"][v.name] = round(t - since, 4)
            if len(record["verified_s"]) == len(jobs):
                record["all_verified_s"] = max(record["verified_s"].values(), default=0.0)
            record["makespan_s"] = max(((vp.delay_s or 0.0) + vp.duration_s for vp in fp.vehicles), default=0.0)
            record["delays_s"] = {v.name: vp.delay_s for v, vp in zip(vehicles, fp.vehicles)}
            self.divisions.append(record)
            self.state = "running"
            self.event("divided", f"{reason}: {total} cells among {', '.join(record['vehicles'][:take])}; "
                       f"every new mission verified {record.get('all_verified_s', float('nan')):.2f} s after "
                       "the detection" if "all_verified_s" in record else f"{reason}: not every hand-over "
                       "succeeded (retried)", **record)
        except (MissionError, GeometryError, PlanningError, ParameterError, TransportError) as err:
            if first:
                raise
            self.state = "held"
            self.last_error = str(err)
            self._retry_at = time.monotonic() + self.cfg.service.retry_delay_s
            self.event("plan-failed", f"{reason}: {err}; the vehicles are left holding; retry in "
                       f"{self.cfg.service.retry_delay_s:g} s")
        finally:
            for lk in locks:
                lk.release()

    def _check_holding(self, fp, names, record: dict):
        """``divide`` plans a re-division with each vehicle holding where it is until its launch
        delay is over; check that again, the waits counted, and where two come within the
        separation, give the later one the shortest longer delay that keeps it clear
        (:func:`hold_delay`, the single replans' rule). Returns ``fp`` with those delays; a
        vehicle no delay keeps clear gets None (it holds and is checked again at its launch,
        event ``separation-hold``)."""
        sep = fp.separation_m
        tracks = [dataclasses.replace(vp.track, waits=True) for vp in fp.vehicles]
        delays: list[float | None] = [vp.delay_s for vp in fp.vehicles]
        for k in sorted(range(len(tracks)), key=lambda i: delays[i]):
            others = [(tracks[j], delays[j]) for j in range(len(tracks)) if j != k and delays[j] is not None]
            idx = [j for j in range(len(tracks)) if j != k and delays[j] is not None]
            d, c = hold_delay(tracks[k], others, sep, speed_m_s=self.options.speed or 1.0, floor_s=delays[k])
            if d == delays[k]:
                continue
            if d is None:
                record["holding_separation_m"] = c[1]
                self.event("separation-hold", f"{record['reason']}: {names[k]} would come within {c[1]:.1f} m "
                           f"of {names[idx[c[0]]]} (separation {sep:g} m) at {c[2]:.0f} s with any launch delay; "
                           "it holds, checked again at its launch", vehicle=names[k],
                           pair=[names[k], names[idx[c[0]]]], distance_m=c[1], time_s=c[2])
            else:
                self.event("separation-delay", f"{record['reason']}: {names[k]}'s launch delay {delays[k]:.0f} s -> "
                           f"{d:.0f} s, to stay {sep:g} m clear of the others while it holds", vehicle=names[k],
                           delay_s=d)
            delays[k] = d
        if delays == [vp.delay_s for vp in fp.vehicles]:
            return fp
        return dataclasses.replace(fp, vehicles=tuple(dataclasses.replace(vp, delay_s=d)
                                                      for vp, d in zip(fp.vehicles, delays)))

    def _missions(self, v: FleetVehicle, vp):
        """``vp``'s missions, with ``end = "rtl"`` rebuilt to return to ``v``'s dock (``divide``
        plans from each vehicle's position and takes that as its launch point)."""
        missions = vp.plan.missions
        if self.options.end != "rtl" or v.home is None or tuple(v.home) == tuple(vp.launch_latlon):
            return missions
        cells = vp.plan.route.cells
        back = return_route(self.grid, vp.plan.result.free, tuple(int(c) for c in cells[-1]), v.home)
        # the track the plan sails (its route finished to the water's edges, ending at the route's
        # last cell with an rtl end), not the route's cells alone
        track = vp.plan.track if vp.plan.track is not None else cells
        return tuple(build_mission(track, self.grid, self.options, launch_latlon=v.home, return_cells=back))

    def _hold_for_division(self, v: FleetVehicle):
        """Hold ``v``; (lat, lon) where it holds, or None (it could not be stopped: it drops out)."""
        try:
            return v.hold()
        except TransportError as err:
            v.drop(f"could not be held for a division: {err}")
            self.event("dropout", f"{v.name} could not be held ({err}); it is left out", vehicle=v.name)
            return None

    def _give(self, v: FleetVehicle, vp, reason: str) -> float | None:
        """Hand vehicle ``v`` its plan ``vp`` (a :class:`~gbnn_mission.fleet.VehiclePlan`)."""
        path = vp.plan.result.path
        if len(path) <= 1 or not vp.plan.missions:
            v.state = "done"
            return time.monotonic()
        try:
            missions = self._missions(v, vp)
        except MissionError as err:
            v.state = "held"
            v.last_error = str(err)
            v.retry_at = time.monotonic() + self.cfg.service.retry_delay_s
            self.event("plan-failed", f"{reason}: {v.name}: {err}; left holding, retried", vehicle=v.name)
            return None
        end_lon, end_lat = self.grid.cell_to_lonlat(np.asarray(path)[-1:])[0]
        version = v.version + 1
        try:
            t = v.give(missions[0], version=version, path_cells=vp.plan.route.cells,
                       path_end_latlon=(float(end_lat), float(end_lon)) if len(missions) == 1 else None,
                       delay_s=vp.delay_s, delay_fn=(lambda: None) if vp.delay_s is None else None)
        except TransportError as err:
            self._kept_version(v, version, reason, err)
            self._failed(v, reason, err)
            return None
        self.vstores[v.name].save_mission(version, {
            "reason": reason, "items": views.mission_items(missions[0]), "path": np.asarray(path).tolist(),
            "route": vp.plan.route.cells.tolist(), "parts": len(missions), "cells": int(vp.part.sum()),
            "launch_delay_s": vp.delay_s})
        waiting = f"waiting {vp.delay_s:.0f} s to launch" if vp.delay_s is not None else "holding (separation)"
        self.event("mission", f"{reason}: {v.name} mission v{version} verified and "
                   f"{waiting if v.state == 'waiting' else v.state} "
                   f"({len(missions[0])} items, {int(vp.part.sum())} cells)", vehicle=v.name, version=version)
        return t

    def _kept_version(self, v: FleetVehicle, version: int | None, reason: str, err: TransportError) -> None:
        """A hand-over failed after its read-back matched (in the resume): the vehicle holds
        mission ``version`` and ``v.version`` says so; the state folder says so too, or a restarted
        service would number its next mission ``version`` again."""
        if version is not None and v.version == version:
            self.vstores[v.name].save_mission(version, {"reason": reason, "resumed": False, "error": str(err),
                                                        "items": views.mission_items(v.current.mission)
                                                        if v.current is not None else []})

    def _failed(self, v: FleetVehicle, reason: str, err: TransportError) -> None:
        if v.dropped is not None:
            return
        v.state = "held"
        v.last_error = str(err)
        v.retry_at = time.monotonic() + self.cfg.service.retry_delay_s
        self.event("handoff-failed", f"{reason}: {v.name}: {err}; left holding, retried", vehicle=v.name,
                   result=err.result, call=err.call)

    # -- one vehicle's replan -----------------------------------------------------------------

    def _replan_vehicle(self, v: FleetVehicle, reason: str, part_finished: bool = False) -> None:
        """Plan what is left of ``v``'s share from where it is and hand it over (or ``done``):
        the single-vehicle service's :func:`replan`, every cell outside the share passed as covered.
        Once uploaded it sails only when that keeps it ``fleet.separation_m`` clear of the other
        vehicles' remaining tracks, else it holds for the shortest delay that does
        (:meth:`_separation_delay`; state ``waiting``, checked again at its launch)."""
        with v.busy:
            if v.dropped is not None:
                return
            version = None  # the version being handed over, once planned
            try:
                st = v.status()
                free = self.free()
                with self._lock:
                    mine = self.owner == v.index
                covered = self.covered() | ~mine
                if part_finished and not np.any(mine & free & ~covered):
                    v.state = "done"
                    self.event("vehicle-done", f"{reason}: {v.name} has covered its share", vehicle=v.name)
                    return
                lat, lon = v.hold()
                r = replan(self.grid, free, covered & free, lon, lat, options=self.options, home_latlon=v.home,
                           heading_deg=st.heading_deg, hazards_m=self._hazards(), sweep=self.cfg.survey.sweep,
                           max_transit_m=self.cfg.survey.max_transit_m)
                if r.done or not r.missions:
                    v.state = "done"
                    self.event("vehicle-done", f"{reason}: {v.name}: nothing of its share is left to reach "
                               f"({r.unreachable_cells} unreachable)", vehicle=v.name)
                    return
                version = v.version + 1
                end_lon, end_lat = self.grid.cell_to_lonlat(np.asarray(r.path)[-1:])[0]
                with self._sep_lock:  # checked once uploaded, against the others as they are then
                    v.give(r.missions[0], version=version, path_cells=r.route.cells,
                           path_end_latlon=(float(end_lat), float(end_lon)) if len(r.missions) == 1 else None,
                           delay_fn=lambda: self._separation_delay(v, r.missions[0], reason))
                self.vstores[v.name].save_mission(version, {
                    "reason": reason, "items": views.mission_items(r.missions[0]), "path": r.path.tolist(),
                    "route": r.route.cells.tolist(), "parts": len(r.missions),
                    "planning_seconds": r.planning_seconds})
                v.last_error = ""
                self.event("mission", f"{reason}: {v.name} mission v{version} verified and {v.state} "
                           f"({len(r.missions[0])} items, {r.remaining_cells} cells of its share left)",
                           vehicle=v.name, version=version)
            except TransportError as err:
                self._kept_version(v, version, reason, err)
                self._failed(v, reason, err)
            except (MissionError, GeometryError) as err:
                v.state = "held"
                v.last_error = str(err)
                v.retry_at = time.monotonic() + self.cfg.service.retry_delay_s
                self.event("plan-failed", f"{reason}: {v.name}: {err}; left holding, retried", vehicle=v.name)

    # -- obstacles ----------------------------------------------------------------------------

    def _obstacles_changed(self) -> None:
        """Replan every vehicle whose remaining mission crosses a new obstacle, and give cells
        freed by a removed one to the vehicle whose share is nearest."""
        with self._lock:
            self._dirty = False
            reason = self._dirty_reason
        free = self.free()
        covered = self.covered()
        grown: set[int] = set()
        freed = free & ~self._planned_free & ~covered
        active = self.active()
        if freed.any() and active:
            with self._lock:
                mask = np.isin(self.owner, [v.index for v in active])
                if not mask.any():
                    pos = [v.position() for v in active]
                    mask = np.zeros_like(free)
                    ref = [self.grid.lonlat_to_cell(p[1], p[0]) for p in pos if p is not None]
                    for (x, y), v in zip(ref, active):
                        if 0 <= x < free.shape[1] and 0 <= y < free.shape[0]:
                            self.owner[y, x] = v.index
                            mask[y, x] = True
                if mask.any():
                    from scipy.ndimage import distance_transform_edt
                    _, (iy, ix) = distance_transform_edt(~mask, return_indices=True)
                    ys, xs = np.nonzero(freed)
                    self.owner[ys, xs] = self.owner[iy[ys, xs], ix[ys, xs]]
                    grown = {int(k) for k in np.unique(self.owner[ys, xs]) if k >= 0}
                    self.owner_history.append((time.monotonic(), self.owner.copy()))
        self._planned_free = free
        for v in active:
            c = v.current
            if self._running(v) or v.state == "replanning":
                # its new mission is being planned on the old map or handed over: checked against
                # this change once its job ends (before, it was "kept" unchecked and never looked at)
                self._recheck[v.name] = reason
            elif v.index in grown or (c is not None and v.state in ("running", "waiting", "held", "uploaded")
                                      and not self._mission_clear(v, free)):
                self._pending[v.name] = reason  # replanned by the loop once no job of its runs
            elif c is not None:
                self.event("kept", f"{reason}: the rest of {v.name}'s mission v{c.version} is clear; kept",
                           vehicle=v.name)


__all__ = ["FleetService"]
