"""One vehicle's replan and hand-over, the same for a vehicle alone and for each of a fleet.

:class:`HandOver` is the part of :class:`gbnn_mission.service.runner.Service` that plans what is
left of a vehicle's share from where it is (:func:`~gbnn_mission.replan.remainder.replan`, a horizon
ahead after an obstacle, planned while the vehicle brakes) and hands it over safely: brake first
(an armed vehicle is always braked: the cached mode lags), the full upload verified by read-back
(:mod:`gbnn_mission.transport.handoff`), never resumed into obstacles that came meanwhile
(``resume-withheld``), held for the separation from the other vehicles (:mod:`.division`), the
first start confirmed (:func:`~gbnn_mission.transport.start.confirm_start`), a failure retried
with a back-off, the vehicle left holding.
"""

from __future__ import annotations

import time

import numpy as np
import shapely

from gbnn_mission.errors import GeometryError, MissionError, TransportError
from gbnn_mission.export import views
from gbnn_mission.mission.duration import CROSS_TRACK_M
from gbnn_mission.path.route import route_clear
from gbnn_mission.replan.progress import Part, last_waypoint, legs_clear
from gbnn_mission.replan.remainder import replan
from gbnn_mission.service.division import SEPARATION_RETRY_S
from gbnn_mission.service.vehicle import Vehicle
from gbnn_mission.transport import ArduSubMode, handoff
from gbnn_mission.transport.rangefinder import check_rangefinder, terrain_altitudes
from gbnn_mission.transport.start import confirm_start

#: a first start refused by the vehicle or its rangefinder: serve stops and says why
START_REFUSALS = {"DISARMED", "MODE_CHANGED", "NO_PROGRESS", "NO_RANGEFINDER", "NOT_DOWNWARD", "NO_RANGE",
                  "OUT_OF_RANGE", "NOT_REPORTING"}


class HandOver:
    """Replanning one vehicle and handing its mission over (module doc); mixed into the service."""


    def _plan_rest(self, v: Vehicle, free: np.ndarray, lat: float, lon: float, horizon: int | None):
        with self._lock:
            mine = self.owner == v.index
            others = (self.owner >= 0) & ~mine
            sensed = self.obstacles.sensed()
        # the remainder is the water not yet swept (the fleet's tracks, and the cells a restarted
        # service restored), within the water of every cell not another vehicle's nor a sonar
        # contact's (issue 23)
        # ArduSub strays up to CROSS_TRACK_M off its legs: the edge stage keeps that much farther
        # off the grown obstacles, whose cells it may now sail
        water = {} if not self.cfg.service.replan_by_water else {
            "keep_off_m": CROSS_TRACK_M, "swept_m": self.swept_water(),
            "edge_water": self.grid.navigable & ~others & ~sensed}
        return replan(self.grid, free, (self.covered() | ~mine) & free, lon, lat, options=self.options,
                      home_latlon=v.home, heading_deg=v.link.status().heading_deg, hazards_m=self._hazards,
                      sweep=self.cfg.survey.sweep, max_transit_m=self.cfg.survey.max_transit_m, horizon=horizon,
                      **water)

    def _plan_while_braking(self, v: Vehicle, free: np.ndarray, horizon: int | None):
        """The plan from where the braking vehicle will stop (handoff.stopping_point), or None if
        it cannot be made from there (the plan from the real stop then reports why)."""
        st = v.link.status()
        if st.lat is None:
            return None
        lat, lon = handoff.stopping_point(st)
        try:
            return self._plan_rest(v, free, lat, lon, horizon)
        except (MissionError, GeometryError):
            return None

    def _replan_vehicle(self, v: Vehicle, reason: str, *, obstacle_change: bool = False,
                        part_finished: bool = False, first: bool = False, since: float | None = None):
        """Plan what is left of ``v``'s share from where it is and hand it over (or ``done``);
        returns the monotonic time its read-back matched, or None.

        ``part_finished``: the part's last survey waypoint was reached; the vehicle may be sailing
        its end item (surface, RTL, loiter), which is left to run when nothing is left.
        ``first``: the start's plan; a plan or start failure then propagates (serve says why)."""
        with v.busy:
            if v.dropped is not None:
                return None
            since = time.monotonic() if since is None else since
            marks: dict[str, float] = {}  # monotonic times of the hand-over's steps, for the record
            # an obstacle change (or a retry) finds the vehicle stopping or held: plan a horizon
            # ahead, in milliseconds; a finished part and a start plan to the end
            horizon = self.horizon_moves if obstacle_change or v.retry_at is not None else None
            free = self.free()
            started = v.operate
            prior = v.state
            v.state = "replanning"
            try:
                st = v.link.status()
                # brake whenever the service runs an armed vehicle, whatever mode the cache says: the
                # mode comes from a 1 Hz HEARTBEAT that still says POSHOLD just after a resume to AUTO
                brake = started and bool(st.armed) and not (part_finished or prior == "done")
                r = None
                if brake:
                    braked_at = handoff.brake(v.link)  # stop first: nothing old is flown after this
                    marks["hold"] = time.monotonic()
                    r = self._plan_while_braking(v, free, horizon)  # it brakes anyway: plan meanwhile
                    marks["items"] = time.monotonic()
                    lat, lon = handoff.wait_stopped(v.link, braked_at=braked_at)  # nothing written before
                    marks["stopped"] = time.monotonic()
                    if r is not None and not self._starts_at(r, lat, lon):
                        r = None  # it stopped in another cell: plan from where it is
                else:
                    lat, lon = st.lat, st.lon
                braking_plan = r is not None
                if r is None:
                    r = self._plan_rest(v, free, lat, lon, horizon)
                    marks["items"] = time.monotonic()
                if started and st.armed and not brake and not r.done:
                    lat, lon = handoff.hold(v.link)  # cells are left: stop the end item, plan from here
                    r = self._plan_rest(v, free, lat, lon, horizon)
                    marks["items"] = time.monotonic()
                self._where_event(v, r, lat, lon)
                v.unreachable, v.plan_complete = r.unreachable_cells, r.complete
                if r.done or not r.missions:
                    v.retry_at, v.attempts = None, 0
                    v.say("vehicle-done", f"{reason}: nothing reachable of its share is left to cover; "
                          f"{r.unreachable_cells} navigable cells unreachable", unreachable=r.unreachable_cells)
                    v.state = "done"
                    self._done_reason = reason
                    return None
                if started and not st.armed and st.mode in (ArduSubMode.AUTO, ArduSubMode.GUIDED):
                    handoff.hold(v.link)  # a stationary vehicle in AUTO or GUIDED is held too
                self._hand_over(v, r.missions, route_cells=r.route.cells, path=np.asarray(r.path), reason=reason,
                                planned_on=free, marks=marks, delay="check", since=since, record={
                                    "planning_seconds": r.planning_seconds, "complete": r.complete,
                                    "remaining_cells": r.remaining_cells}, timing={
                                    "from": "obstacle accepted" if obstacle_change else "replan start",
                                    "planned_while_braking": braking_plan})
                v.retry_at, v.attempts = None, 0
                return marks.get("verified")
            except TransportError as err:
                self._hand_over_failed(v, reason, err, first=first)
            except (MissionError, GeometryError) as err:  # rtl with home cut off; the vehicle off too far
                if first:
                    raise  # the first plan: serve says why and uploads nothing
                self._plan_failed(v, reason, err)
            return None

    def _where_event(self, v: Vehicle, r, lat: float, lon: float) -> None:
        e, n = self.grid.lonlat_to_metres(lon, lat)
        off = float(self.grid.area_m.distance(shapely.Point(float(e), float(n))))
        if r.vehicle_blocked and off > 0:
            v.say("outside-survey", f"the vehicle at {lat:.7f},{lon:.7f} is {off:.0f} m outside the survey (at "
                  f"its dock?); the plan starts with a clear transit to cell {r.start_cell}")
        elif r.vehicle_blocked:
            v.say("inside-obstacle", f"the vehicle at {lat:.7f},{lon:.7f} is not in a navigable cell (inside a "
                  f"clearance or off the grid); the plan leaves towards cell {r.start_cell}")

    def _starts_at(self, r, lat: float, lon: float) -> bool:
        """True if plan ``r`` is the plan from (lat, lon): that is in the free cell ``r`` starts in
        (the same map and covered cells give the same plan from anywhere in that cell)."""
        return (not r.vehicle_blocked and r.start_cell is not None
                and self.grid.lonlat_to_cell(lon, lat) == tuple(r.start_cell))

    def _still_clear(self, route_cells, mission, planned_on: np.ndarray) -> bool:
        """True unless cells were blocked since a plan was made on ``planned_on`` and a leg of it
        crosses one of them (then it must not be resumed into)."""
        now = self.free()
        if not np.any(planned_on & ~now):
            return True
        with self._lock:
            hazards = self.obstacles.dynamic_hazards_m()
        return route_clear(route_cells, now) and legs_clear(mission, self.grid, hazards)

    def _hand_over(self, v: Vehicle, missions, *, route_cells, path, reason: str, planned_on, marks: dict,
                   delay, since: float | None, record: dict, timing: dict | None = None) -> None:
        """Hand ``missions[0]`` over to ``v``: full upload verified by read-back, then, unless
        obstacles that came meanwhile cross it (``resume-withheld``), start it at item 1 now,
        after ``delay`` s of its clock (None: held for the separation, checked again), or after
        the separation check's delay (``"check"``). Raises :class:`TransportError`."""
        mission = missions[0]
        if v.current is None and (alts := terrain_altitudes(mission)):
            # a terrain-frame mission needs a downward rangefinder in range (docs/seabed.md)
            check_rangefinder(v.link, altitudes_m=alts)
        version = v.version + 1
        t0 = marks["upload"] = time.monotonic()
        v.uploading = True  # the loop saves no state file meanwhile (runner.py _tick)
        try:
            v.link.upload(mission)
        finally:
            v.uploading = False
        marks["verified"] = time.monotonic()
        # from here the vehicle holds mission `version`: a failure after this keeps the number
        end = None
        if len(missions) == 1:  # the path's end is in this part if it is the last
            lon_end, lat_end = self.grid.cell_to_lonlat(path[-1:])[0]
            end = (float(lat_end), float(lon_end))
        v.current = Part(version, mission, np.asarray(route_cells), marks["verified"], last_waypoint(mission, end))
        v.version = version
        words = "uploaded"
        if not v.operate:
            v.state = "uploaded"
        elif not self._still_clear(route_cells, mission, planned_on):
            # the map changed during the upload and the new mission crosses it: never resume into
            # it; the vehicle keeps holding and the loop plans again at once
            v.state = "held"
            v.pending = (reason, time.monotonic())
            words = "withheld"
            v.say("resume-withheld", f"{reason}: obstacles changed while mission v{version} was uploaded and "
                  "it crosses them; the vehicle keeps holding and is replanned", version=version)
        else:
            try:
                with self._sep_lock:  # checked once uploaded, against the others as they are then
                    d = self._separation_delay(v, mission, reason) if delay == "check" else delay
                    if d is None or d > 0:
                        v.wait_for(d, retry_s=SEPARATION_RETRY_S)
                        words = f"waiting {d:.0f} s to launch" if d is not None else "holding (separation)"
                    else:
                        self._resume(v, reason, marks)
                        words = "started"
            except TransportError as err:
                # the vehicle holds mission `version`: the state folder says so, or a restarted
                # service would number its next mission `version` again
                v.store.save_mission(version, {"reason": reason, "resumed": False, "error": str(err),
                                               "items": views.mission_items(mission)})
                raise
        timing = {**(timing or {}), **({f"{k}_s": round(t - since, 4) for k, t in marks.items()}
                                       if since is not None else {})}
        v.store.save_mission(version, {"reason": reason, "items": views.mission_items(mission),
                                       "path": path.tolist(), "route": np.asarray(route_cells).tolist(),
                                       "handoff_seconds": time.monotonic() - t0, "parts": len(missions),
                                       "resumed": words == "started", **record, "timing": timing})
        if self._phase == "done":
            self.state = None  # a vehicle has a mission again: the service is no longer done
        v.last_error = ""
        if words == "started":
            v.replay_reached(marks["verified"])
        v.say("mission", f"{reason}: mission v{version} verified and {words} ({len(mission)} items, "
              f"{len(path)} cells)", version=version)

    def _resume(self, v: Vehicle, reason: str, marks: dict) -> None:
        """Resume at item 1 (arming a vehicle at its dock first); its first start in this run is
        confirmed (armed in AUTO and sailing towards its first waypoint), or raises why not."""
        texts = len(v.link.statustexts())
        v.resuming = True  # from AUTO on it sails the new mission: its fixes count at once
        try:
            handoff.resume(v.link, seq=1)
            v.state = "running"
        finally:
            v.resuming = False
        v.resume_at = None
        marks["resumed"] = time.monotonic()
        if not v.confirmed:
            ok = confirm_start(v.link, v.current.mission, seq=1, texts_since=texts,
                               timeout=max(30.0, v.cfg.timeout_s))
            v.confirmed = True
            v.say("start-confirmed", f"{reason}: {ok.describe()}")

    def _start_waiting(self, v: Vehicle) -> None:
        """A waiting vehicle's delay is over: check its separation from the others as they are now
        and start it, or let it wait longer."""
        with v.busy, self._sep_lock:
            if v.state != "waiting" or v.dropped is not None or v.current is None:
                return
            try:
                d = self._separation_delay(v, v.current.mission, "launch")
                if d is None or d > 0:
                    v.wait_for(d, retry_s=SEPARATION_RETRY_S)
                    return
                self._resume(v, "launch", {})
                v.say("launch", f"launch delay over, mission v{v.version} started")
            except TransportError as err:
                self._hand_over_failed(v, "launch", err, first=not v.confirmed)

    def _hand_over_failed(self, v: Vehicle, reason: str, err: TransportError, *, first: bool) -> None:
        """A hand-over failed: a first start refused is the start's failure (serve exits 2; a
        fleet's other vehicles take its cells); anything else is retried with a back-off, the
        vehicle left holding (or as its link last said)."""
        if first and err.result in START_REFUSALS:
            v.state = "failed"
            v.last_error = str(err)
            v.say("start-failed", f"{reason}: {err}", result=err.result, call=err.call)
            self._start_error = err
            if len(self.active()) == 1:
                raise err  # no other vehicle to take its cells
            v.drop(f"start failed: {err}")
            return
        if v.dropped is not None:
            return
        delay = self._back_off(v, err)
        v.say("handoff-failed", f"{reason}: {err}; {v.where_words()}; retry in {delay:.1f} s",
              result=err.result, call=err.call)

    def _plan_failed(self, v: Vehicle, reason: str, err: Exception) -> None:
        delay = self._back_off(v, err)
        v.say("plan-failed", f"{reason}: {err}; the vehicle is left holding (the old mission is not resumed); "
              f"retry in {delay:.1f} s")

    def _back_off(self, v: Vehicle, err: Exception) -> float:
        """One more failed attempt: ``v`` holds and is retried after a delay growing with each
        (``service.retry_delay_s`` times the attempts, at most ``retry_max_s``); returns it."""
        v.attempts += 1
        delay = min(self.cfg.service.retry_delay_s * v.attempts, self.cfg.service.retry_max_s)
        v.retry_at = time.monotonic() + delay
        v.state = "held"
        v.last_error = str(err)
        return delay
