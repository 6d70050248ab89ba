"""The replanning service: connect, plan, upload, start, then track and replan until done, for
one vehicle (a ``[vehicle]`` table) or a fleet (``[[vehicle]]`` entries). One vehicle is a fleet
of one: every behaviour exists once and runs per vehicle (:class:`~.vehicle.Vehicle`): the start
and the division of the cells (:mod:`.division`), one coverage map of every vehicle's track, a
part's end, the obstacles of the API, the watched folder and every vehicle's sonar (a vehicle
whose mission crosses one is braked and replanned: :mod:`.handover`), a lost link and its
resync, a disarm not commanded, a fleet's dropouts and rejoins. docs/service.md describes each,
docs/fleet.md what only a fleet does.

Threads (all stopped by :meth:`Service.stop`, every wait bounded): the control loop, a pool for
the vehicles' replans and hand-overs, each transport's reader and heartbeat, the HTTP server
(:mod:`.api`) and the folder watcher (:mod:`.watcher`).
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import wait as wait_futures

import numpy as np
import shapely

from gbnn_mission.errors import InputError, TransportError
from gbnn_mission.export import views
from gbnn_mission.fleet.partition import give_freed
from gbnn_mission.fleet.report import vehicle_colour
from gbnn_mission.path.route import route_clear
from gbnn_mission.path.swath import cell_squares
from gbnn_mission.replan.coverage import coverage_counts, reachable_cells
from gbnn_mission.replan.progress import at_surface, legs_clear, moving
from gbnn_mission.replan.remainder import HORIZON_MOVES, warm_up
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.core import ServiceCore
from gbnn_mission.service.division import Division
from gbnn_mission.service.handover import START_REFUSALS, HandOver
from gbnn_mission.service.state import StateStore
from gbnn_mission.service.vehicle import GCS_FAILSAFE, Vehicle
from gbnn_mission.transport import ArduSubMode, connect, differences, handoff

#: how long stop() waits for the vehicles' running jobs (hand-overs) to end, wall seconds
STOP_JOBS_S = 20.0
#: the service's own states; otherwise it is its only vehicle's, or "running" for a fleet
PHASES = ("starting", "dividing", "stalled", "done", "failed")


class Service(ServiceCore, Division, HandOver):
    """One survey on the vehicles of ``cfg`` (module doc). ``start()`` returns once every
    connected vehicle has its first mission (or raises, uploading nothing, if the survey cannot
    be planned, or no vehicle could start). ``horizon_moves``: how far ahead a replan after an
    obstacle change plans (replan.py)."""

    def __init__(self, cfg: ServiceConfig, *, connect_fn=connect, transport_options: dict | None = None,
                 horizon_moves: int = HORIZON_MOVES):
        self._phase: str | None = "starting"
        entries = cfg.vehicles or (cfg.vehicle,)
        fleet = bool(cfg.vehicles)
        super().__init__(cfg, fingerprint_extra=(repr(("fleet", tuple(v.name for v in entries))),) if fleet else ())
        self.horizon_moves = horizon_moves
        shape = self.base_free.shape
        loaded = self.store.load_covered(shape)
        self._restored = np.zeros(shape, bool) if loaded is None else loaded
        self._restored_m = None  # their squares, projected metres (swept_water)
        connect_lock = threading.Lock()  # MAVSDK links are made one at a time (vehicle.py)
        self.vehicles = [
            Vehicle(k, vc, cfg.fleet, grid=self.grid, connect_fn=connect_fn, connect_lock=connect_lock,
                    store=StateStore(cfg.service.state_dir / "vehicles" / (vc.name or f"v{k + 1}"), self.fingerprint)
                    if fleet else self.store, transport_options=dict(transport_options or {}), event=self.event,
                    wake=self._wake.set, sonar=cfg.service.sonar, in_fleet=fleet,
                    acceptance_radius_m=cfg.mission.acceptance_radius_m)
            for k, vc in enumerate(entries)]
        #: which vehicle each cell is assigned to (its index; -1: none)
        self.owner = np.full(shape, -1, np.int16)
        #: (monotonic time, copy of :attr:`owner`) at every change of the shares
        self.owner_history: list[tuple[float, np.ndarray]] = []
        #: every division: reason, vehicles, cells, and seconds from the detection (or start) to
        #: each vehicle's verified read-back
        self.divisions: list[dict] = []
        self._planned_free = self.obstacles.free()
        self._start_error: Exception | None = None
        self._done_reason = "every vehicle's share is covered"
        #: one separation check and start at a time: a vehicle is checked against the others'
        #: missions as they are once theirs have been checked and set
        self._sep_lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=len(self.vehicles) + 2, thread_name_prefix="service")

    @property
    def last_error(self) -> str:
        """The service's own last error, else the first vehicle's."""
        return self._last_error or next((v.last_error for v in getattr(self, "vehicles", ()) if v.last_error), "")

    @last_error.setter
    def last_error(self, value: str) -> None:
        self._last_error = value

    @property
    def state(self) -> str:
        if self._phase is not None or not getattr(self, "vehicles", None):
            return self._phase or "starting"
        return self.vehicles[0].state if len(self.vehicles) == 1 else "running"

    @state.setter
    def state(self, value: str | None) -> None:
        self._phase = value if value in PHASES else None

    def active(self) -> list[Vehicle]:
        """The vehicles that take part now (connected, not dropped out)."""
        return [v for v in self.vehicles if v.dropped is None and v.link is not None]

    # -- what the core asks of a service ------------------------------------------------------

    def covered(self) -> np.ndarray:
        """The cells restored from the state folder and every vehicle's."""
        out = self._restored.copy()
        for v in self.vehicles:
            out |= v.tracker.covered
        return out

    def swept_water(self):
        """The water the vehicles' tracks have swept, and the squares of the cells restored from
        the state folder (their tracks are not kept), in projected metres."""
        if self._restored_m is None:
            self._restored_m = self.grid.frame.geometry_from_grid(cell_squares(self._restored, self.grid.cell_size))
        return shapely.union_all([self._restored_m, *(v.swept_water() for v in self.vehicles)])

    def _coverage_changed(self) -> bool:
        """True if cells were covered since the last call (and forget it); under the lock."""
        changed = any(v.tracker.changed for v in self.vehicles)
        for v in self.vehicles:
            v.tracker.changed = False
        return changed

    def _take_tracks(self):
        """The fixes received since the last call, to append to the track files; under the lock."""
        out = []
        for v in self.vehicles:
            out.append((v.store, v.track_buf))
            v.track_buf = []
        return out

    # -- status and views ---------------------------------------------------------------------

    def reachable(self, free: np.ndarray | None = None) -> np.ndarray:
        """Cells some vehicle that takes part can reach from its cell, plus those covered (every
        navigable cell while one is at its dock or inside a clearance)."""
        free = self.free() if free is None else free
        cells = [self.grid.lonlat_to_cell(p[1], p[0]) for v in self.active() if (p := v.position()) is not None]
        return reachable_cells(free, cells, self.covered())

    def shares(self, free: np.ndarray | None = None, covered: np.ndarray | None = None) -> dict[str, int]:
        """Cells assigned to each vehicle and still to cover."""
        free = self.free() if free is None else free
        covered = self.covered() if covered is None else covered
        left = self.owner[free & ~covered]
        return {v.name: int(np.count_nonzero(left == v.index)) for v in self.vehicles}

    def status(self) -> dict:
        """The survey and every vehicle (``vehicles``: one for a single vehicle; ``vehicle`` and
        ``link``: the first's)."""
        with self._lock:
            free = self.free()
            covered = self.covered()
            shares = self.shares(free, covered)
            total = sum(shares.values())
            vehicles = [v.entry(shares[v.name], total) for v in self.vehicles]
            first = self.vehicles[0]
            st = first.status()
            out = {
                "state": self.state, "mission_version": max((v.version for v in self.vehicles), default=0),
                **coverage_counts(self.grid, free, covered, self.reachable(free)),
                "obstacles": len(self.obstacles),
                "last_error": self.last_error,
                "link": first.link_status(),
                "vehicle": {} if st is None else {**views.status_position(st),
                                                  "last_reached": (first.link.reached() or [None])[-1]},
                "vehicles": vehicles,
            }
        out["events"] = self.store.events(20)  # outside the lock the reader thread needs
        return out

    def mission_json(self) -> dict:
        out = [{"name": v.name, "version": v.current.version if v.current else v.version,
                "items": views.mission_items(v.current.mission if v.current else None),
                "path": v.current.path.tolist() if v.current else []} for v in self.vehicles]
        return {**{k: out[0][k] for k in ("version", "items", "path")}, "vehicles": out}

    def mission_geojson(self) -> dict:
        parts = []
        for v in self.vehicles:
            st = v.status()
            seq = (st.mission_seq if st is not None else 1) or 1
            parts.append(views.tagged(views.mission_line(v.current.mission if v.current else None, seq),
                                      vehicle=v.name, colour=vehicle_colour(v.index)))
        return views.merged(parts)

    def track_geojson(self) -> dict:
        with self._lock:
            return views.merged(views.tagged(views.track_line(list(v.track)), vehicle=v.name,
                                             colour=vehicle_colour(v.index)) for v in self.vehicles)

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> Service:
        """Connect every vehicle, serve the API, divide the survey and hand over the first
        missions, start the loop. A fleet's vehicle that cannot be reached joins when it answers;
        none reachable raises :class:`TransportError`."""
        futures = {v.name: self._pool.submit(v.connect) for v in self.vehicles}
        errors = {}
        for v in self.vehicles:
            try:
                futures[v.name].result()
            except (TransportError, InputError, OSError) as err:
                errors[v.name] = err
        if len(errors) == len(self.vehicles):
            first = next(iter(errors.values()))
            if len(self.vehicles) == 1:
                raise first
            raise TransportError("no vehicle of the fleet answered: " + "; ".join(
                f"{n}: {e}" for n, e in errors.items()), call="connect",
                result=getattr(first, "result", "")) from first
        for v in self.vehicles:
            if v.name in errors:
                v.drop(f"not connected at start: {errors[v.name]}")
                v.say("dropout", f"not connected at start ({errors[v.name]}); it joins when it answers")
        self.event("start", "resumed from the state folder" if self.store.resumed else "new survey",
                   covered=int(self.covered().sum()), vehicles=[v.name for v in self.active()])
        self._start_http_and_watcher()
        # at the surface (on their docks) unless a restarted service finds them at depth
        surface = all(at_surface(v.status()) for v in self.active())
        try:
            self._divide("resumed" if self.store.resumed else "initial plan", since=time.monotonic(),
                         at_surface=surface, first=True)
        except TransportError as err:
            if err.result in START_REFUSALS:
                self.state = "failed"
            raise
        if self.state == "starting":
            self.state = None
        # the loop first: the vehicles sail from here on, and their tracks must be followed
        self._spawn(self._loop, "control")
        # the first obstacle check and replan load compiled code (over a second on a busy
        # machine): pay that now, not while a vehicle sails towards the first new obstacle
        route_clear(np.array([[0, 0], [1, 1]]), np.ones((2, 2), bool))
        warm_up(self.grid.navigable.shape, sweep=self.cfg.survey.sweep)
        return self

    def stop(self) -> None:
        """Stop every thread (bounded), flush the state, close the links (idempotent)."""
        self._stop_threads()
        # the vehicles' jobs end within their transports' own timeouts; waited for, bounded
        wait_futures([v.job for v in self.vehicles if v.job is not None], timeout=STOP_JOBS_S)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._persist(force=True)
        for v in self.vehicles:
            v.close()

    def _submit(self, v: Vehicle, fn, *args, **kw) -> None:
        v.job = self._pool.submit(self._guarded, fn, *args, **kw)

    def _guarded(self, fn, *args, **kw) -> None:
        try:
            fn(*args, **kw)
        except Exception as err:  # a job's failure is reported; the loop goes on
            self._report(err, "service job")
        finally:
            self._wake.set()

    # -- the control loop ---------------------------------------------------------------------

    def _tick(self) -> None:
        for v in self.vehicles:
            v.follow()
        for v in self.active():
            self._add_sonar_contact(v.sonar, v.name if v.in_fleet else "")
        if not self._dirty and not any(v.uploading for v in self.vehicles):
            # after the replans are asked for when an obstacle changed; not while a vehicle's
            # upload runs (its item round trips share the interpreter with the files' writing)
            self._persist()
        now = time.monotonic()
        changed = self._dirty
        if changed:
            self._obstacles_changed()
        out = [(v, cause) for v in self.active() if not v.running_job() and (cause := self._watch(v, now))]
        if changed:
            self._persist(force=self._obstacles_unsaved)
        if out:
            return self._dropouts(out, now)
        back = []
        for v in self.vehicles:
            if v.dropped is not None and v.link is None and not v.running_job() and now >= v.next_connect:
                self._submit(v, self._connect_again, v)  # not connected at start: tried again
            elif v.dropped is not None and v.link is not None and not v.running_job():
                if v.may_rejoin():
                    back.append(v)
                else:
                    self._watch_dropped(v)
        if back:
            for v in back:
                v.rejoin()
                v.say("rejoin", f"back (heard for {self.cfg.fleet.rejoin_s:g} s): it is given a share")
            return self._divide(f"{', '.join(v.name for v in back)} back", since=now)
        if self._retry_at is not None and now >= self._retry_at:
            self._retry_at = None
            return self._divide("retry after failure", since=now)
        active = self.active()
        if self._phase is None and active and all(v.state == "done" and not v.running_job() for v in active):
            self.state = "done"
            st = self.status()
            lost = sum(v.unreachable for v in active)
            self.event("done", f"{self._done_reason}: nothing reachable is left to cover; {lost} navigable cells "
                       f"unreachable, coverage {st['coverage_rate']:.1%} ({st['covered_cells']}/"
                       f"{st['reachable_cells']} cells)", unreachable=lost)

    def _watch(self, v: Vehicle, now: float) -> str | None:
        """One vehicle's turn of the loop (no job of its runs): its link, its disarms, what is
        due. Returns why it drops out of the fleet, or None."""
        st = v.status()
        silent = v.silent_for()
        if silent >= self.cfg.fleet.silent_s and self._can_take_over(v):
            return f"link silent: no HEARTBEAT for {silent:.1f} s (fleet.silent_s {self.cfg.fleet.silent_s:g})"
        if self._link_watch(v, st):
            return None
        cause = self._disarm_watch(v, st)
        if cause is not None:
            return cause or None
        if v.failsafe is not None and v.state in ("running", "waiting", "held", "uploaded"):
            if self._can_take_over(v):
                return f"failsafe: {v.failsafe[1]!r}"
            v.say("vehicle-failsafe", f"the vehicle says {v.failsafe[1]!r}; no other vehicle can take its "
                  "share: it is left to the vehicle's own failsafe action", text=v.failsafe[1])
            v.failsafe = None
        c = v.current
        if v.recheck is not None:
            (why, since), v.recheck = v.recheck, None
            if c is not None and v.state != "done" and not self._mission_clear(v, self.free()):
                v.pending = v.pending or (why, since)
            elif c is not None:
                v.say("kept", f"{why}: mission v{c.version}, handed over meanwhile, is clear of it; kept")
        if v.state == "uploaded" and c is not None and moving(st):
            v.operate = True  # the operator started our mission: from now on we manage it
            v.state = "running"
            v.say("operator-start", f"mission v{c.version} started by the operator; tracking and replanning it")
        if v.pending is not None:
            (why, since), v.pending = v.pending, None
            v.state = "replanning" if v.state != "done" else v.state
            self._submit(v, self._replan_vehicle, v, why, obstacle_change=True, since=since)
        elif v.due():
            self._submit(v, self._start_waiting, v)
        elif v.retry_at is not None and now >= v.retry_at:
            self._submit(v, self._replan_vehicle, v, "retry after failure")
        elif v.part_finished(now):
            v.state = "replanning"
            self._submit(v, self._replan_vehicle, v, "mission part complete", part_finished=True)
        return None

    def _can_take_over(self, v: Vehicle) -> bool:
        """Another vehicle takes part and can be given ``v``'s share (the link up)."""
        return any(o is not v and not o.lost() for o in self.active())

    # -- the link and the vehicle's own decisions ---------------------------------------------

    def _link_watch(self, v: Vehicle, st) -> bool:
        """Report a lost link (as the transport declares it) and, once the vehicle is heard again,
        read it back before anything else (:meth:`_resync`). True while lost or resynchronising."""
        if v.lost():
            if v.state != "link-lost":
                v.before_loss = v.state
                v.state = "link-lost"
                v.last_error = (f"link lost: no HEARTBEAT for {v.cfg.link_timeout_s:g} s; reconnecting to "
                                f"{v.cfg.connect} (last seen {st.mode_name}, {'armed' if st.armed else 'disarmed'} "
                                f"at {st.lat},{st.lon})")
            return True
        if v.state == "link-lost":
            self._submit(v, self._resync, v)
            return True
        return False

    def _resync(self, v: Vehicle) -> None:
        """The link is back: the vehicle's fix, mode and mission are read back. One still armed in
        AUTO on the mission we gave it sails on; anything else (another mission, disarmed, another
        mode, a restarted vehicle) is held and replanned from where it is."""
        before = v.before_loss
        t0 = time.monotonic()
        try:
            beats = v.link.status().heartbeats
            st = v.link.wait_status(lambda s: s.heartbeats > beats and s.lat is not None, 5.0)
            on_vehicle = v.link.download()
        except TransportError as err:
            v.last_error = f"after the link came back the vehicle could not be read back: {err}"
            v.say("link-resync-failed", f"{v.last_error}; trying again", result=err.result)
            return  # still "link-lost": the next tick tries again
        c = v.current
        ours = c is not None and not differences(c.mission, on_vehicle)
        sailing = bool(st.armed) and st.mode == ArduSubMode.AUTO
        v.back_at = time.monotonic()
        v.say("link-resync", f"the vehicle read back {v.back_at - t0:.1f} s after the link came back: "
              f"{st.mode_name}, {'armed' if st.armed else 'disarmed'} at {st.lat:.7f},{st.lon:.7f}, "
              f"mission item {st.mission_seq}; its mission ({len(on_vehicle)} items) "
              f"{'is' if ours else 'is not'} mission v{c.version if c else 0}",
              mode=st.mode_name, armed=st.armed, mission_ours=ours)
        v.last_error = ""
        v.armed_seen = bool(st.armed)
        if before == "running" and ours and sailing and v.pending is None:
            v.state = "running"
            v.say("kept", f"the vehicle sailed on mission v{c.version} while the link was lost; kept")
            return
        if not v.operate or before in ("done", "starting", "idle", "connecting"):
            v.state = before
            return
        if not st.armed and (before == "disarmed" or not v.cfg.rearm_after_failsafe):
            v.state = "disarmed"
            v.say("vehicle-disarmed", "the vehicle is disarmed after the link loss; arm it to resume"
                  + ("" if before == "disarmed" else " (vehicle.rearm_after_failsafe is false)"))
            return
        v.state = "held"
        pending, v.pending = v.pending, None
        self._replan_vehicle(v, "link restored", obstacle_change=pending is not None,
                             since=pending[1] if pending else None)

    def _disarm_watch(self, v: Vehicle, st) -> str | None:
        """An uncommanded disarm is reported with the vehicle's STATUSTEXTs, never taken for a part's
        end (docs/service.md, "A vehicle that disarms by itself"). Returns "" if handled, a dropout
        cause, or None."""
        was, v.armed_seen = v.armed_seen, bool(st.armed)
        if v.state == "disarmed":
            if st.armed:
                self._submit(v, self._replan_vehicle, v, "the vehicle was armed again")
            return ""
        if not (was and not st.armed and v.operate and v.state in ("running", "held", "waiting")):
            return None
        texts = [t for t in v.link.statustexts()[-5:] if t]
        why = "; ".join(texts[-3:]) or "no reason given by the vehicle"
        if v.current is not None:
            v.current.finished = False  # a REACHED burst of the disarm is no end of the part
        gcs = any(GCS_FAILSAFE.search(t) for t in texts)
        v.last_error = f"the vehicle disarmed by itself: {why}"
        if gcs and v.cfg.rearm_after_failsafe:
            v.state = "held"
            v.retry_at = time.monotonic() + self.cfg.service.retry_delay_s
            v.say("vehicle-disarmed", f"the vehicle disarmed on its GCS failsafe ({why}); it will be armed "
                  f"again and the survey resumed from where it is in {self.cfg.service.retry_delay_s:g} s "
                  "(vehicle.rearm_after_failsafe)", texts=texts)
            return ""
        v.state = "disarmed"
        cause = "on its GCS failsafe" if gcs else "without a command from this service"
        others = self._can_take_over(v)
        v.say("vehicle-disarmed", f"the vehicle disarmed {cause} ({why}); "
              + ("its share goes to the others and it rejoins once someone arms it" if others else
                 "the survey waits until someone arms it")
              + " (never re-armed unasked: the operator, a leak or the battery may have disarmed it)", texts=texts)
        return f"disarmed, not by the service ({why})" if others else ""

    def _watch_dropped(self, v: Vehicle) -> None:
        """A vehicle out of the fleet, heard: braked if it still sails (its share was given to the
        others). It rejoins by :meth:`Vehicle.may_rejoin` (the division's hand-over arms it)."""
        st = v.status()
        if v.unheard():  # lost, or silent before the transport says so: nothing to brake
            v.back_at = time.monotonic()  # counted from when it is heard again
            return
        v.link.heartbeats_paused = False  # heard again: our HEARTBEATs keep its GCS failsafe off
        if st.armed and st.mode in (ArduSubMode.AUTO, ArduSubMode.GUIDED):
            self._submit(v, handoff.brake, v.link)

    def _connect_again(self, v: Vehicle) -> None:
        """A vehicle not connected at start is tried again every ``fleet.reconnect_s``."""
        try:
            v.connect()
            v.back_at = time.monotonic()
            v.state = "dropped"
            v.say("reconnected", f"heard on {v.cfg.connect}; it rejoins after fleet.rejoin_s")
        except (TransportError, InputError, OSError) as err:
            v.last_error = f"connect: {err}"
            v.next_connect = time.monotonic() + self.cfg.fleet.reconnect_s

    def _dropouts(self, out, detected: float) -> None:
        """Take the vehicles of ``out`` [(vehicle, cause)] out and divide what is left among the rest."""
        for v, cause in out:
            left = self.shares().get(v.name, 0)
            st = v.status()
            if not v.lost() and st is not None and (st.armed or st.mode == ArduSubMode.AUTO):
                try:  # still sailing its old share on a live link: it must not sail into the others'
                    handoff.brake(v.link)
                except TransportError as err:
                    v.say("error", f"could not switch to POSHOLD after its dropout ({err})")
            v.drop(cause)
            with self._lock:  # no share of its own (the division below records the new shares)
                self.owner[self.owner == v.index] = -1
            v.say("dropout", f"dropped out ({cause}); its {left} cells left are divided among the others",
                  cause=cause, cells=left)
        self._divide(f"{', '.join(v.name for v, _ in out)} dropped out", since=detected)

    # -- obstacles ----------------------------------------------------------------------------

    def _obstacles_changed(self) -> None:
        """Ask for a replan of every vehicle whose remaining mission crosses a new obstacle (one
        being replanned or handed over: once that ends); give freed cells to the nearest share."""
        with self._lock:
            self._dirty = False
            reason = self._dirty_reason
            since = self._changed_at if self._changed_at is not None else time.monotonic()
            self._changed_at = None
        free = self.free()
        grown: set[int] = set()
        freed = free & ~self._planned_free & ~self.covered()
        active = self.active()
        if freed.any() and active:
            grown = self._give_freed(freed, active)
        self._planned_free = free
        for v in active:
            c = v.current
            if v.running_job() or v.state == "replanning":
                v.recheck = v.recheck or (reason, since)
            elif v.index in grown or (c is not None and v.state not in ("done", "disarmed")
                                      and not self._mission_clear(v, free)):
                v.pending = v.pending or (reason, since)  # replanned by the loop (link-lost: once back)
            elif c is not None and v.state != "done":
                v.say("kept", f"{reason}: the rest of mission v{c.version} is still clear; kept")

    def _give_freed(self, freed: np.ndarray, active) -> set[int]:
        """Cells ``freed`` go to the active vehicle whose share is nearest; returns their indices."""
        with self._lock:
            cells = [None if (p := v.position()) is None else self.grid.lonlat_to_cell(p[1], p[0]) for v in active]
            owner = give_freed(self.owner, freed, [v.index for v in active], cells)
            if owner is None:
                return set()
            self.owner[:] = owner  # in place: the owner map is the service's one
            self.owner_history.append((time.monotonic(), self.owner.copy()))
            return {int(k) for k in np.unique(owner[freed]) if k >= 0}

    def _mission_clear(self, v: Vehicle, free: np.ndarray) -> bool:
        """``v``'s mission avoids the obstacles: its route's cells, and its own legs from where it
        is checked exactly in metres (a route finished to the edges sails off the cell centres)."""
        c = v.current
        if not route_clear(c.path, free):
            return False
        st = v.status()
        with self._lock:
            hazards = self.obstacles.dynamic_hazards_m()
        moving_now = st is not None and st.lat is not None and v.state in ("running", "link-lost")
        return legs_clear(c.mission, self.grid, hazards, here=(st.lat, st.lon) if moving_now else None,
                          from_seq=(st.mission_seq or 1) if moving_now else 1)


__all__ = ["Service"]
