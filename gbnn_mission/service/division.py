"""Sharing the survey among the vehicles that take part, and keeping them apart.

:class:`Division` is the part of :class:`gbnn_mission.service.runner.Service` that divides: at
the start, when a vehicle drops out or comes back, and when a division failed. One vehicle takes
every cell and is replanned as any vehicle is; several share them by
:func:`gbnn_mission.fleet.divide`, each handed its mission in parallel by the same hand-over and
held until it keeps ``fleet.separation_m`` clear of the others (docs/fleet.md).
"""

from __future__ import annotations

import dataclasses
import time
from concurrent.futures import wait as wait_futures

import numpy as np

from gbnn_mission.errors import (
    GeometryError,
    MissionError,
    ParameterError,
    PlanningError,
    TransportError,
)
from gbnn_mission.fleet import divide
from gbnn_mission.fleet.assign import DEFAULT_SEPARATION_CELLS, missions_home
from gbnn_mission.fleet.separation import (
    hold_delay,
    holding_delays,
    items_track,
    resting_track,
    until,
)
from gbnn_mission.mission.duration import descent_time_s
from gbnn_mission.replan.coverage import reachable_cells
from gbnn_mission.replan.entry import start_cell
from gbnn_mission.replan.progress import at_surface, moving

#: a vehicle gone silent is kept clear of for this long after its last HEARTBEAT, plus its rise
#: from its depth: its GCS failsafe (FS_GCS_TIMEOUT, 5 s by default; spec/ardusub.md) stops it
#: once it hears no HEARTBEAT of ours, and we send none to it (vehicle.py drop)
LOST_FAILSAFE_S = 5.0
#: a vehicle no launch delay keeps clear of the others yet holds and is checked again this much
#: later (its own clock, simulated seconds on a sped-up vehicle)
SEPARATION_RETRY_S = 5.0


class Division:
    """Dividing and separation (module doc); mixed into the service."""

    # -- dividing -----------------------------------------------------------------------------

    def _divide(self, reason: str, *, since: float, at_surface: bool = False, first: bool = False) -> None:
        """Hold every vehicle that takes part, divide the cells left among them from where they
        hold, and hand each its mission. ``first``: the start-up division, whose planning error
        propagates (nothing is uploaded); a later one's is reported and retried, the vehicles holding."""
        vehicles = self.active()
        if not vehicles:
            self.state = "stalled"
            self.event("stalled", f"{reason}: no vehicle takes part; the cells left wait for one to come back")
            return
        if len(vehicles) == 1:
            return self._divide_one(vehicles[0], reason, since=since, first=first)
        locks = [v.busy for v in vehicles]
        for lk in locks:
            lk.acquire()
        self.state = "dividing"
        for v in vehicles:
            v.pending = v.recheck = None  # every vehicle gets a new plan of the map as it is now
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
            starts = [start_cell(self.grid, free, hazards, lat, lon, max_transit_m=self.cfg.survey.max_transit_m,
                                 name=v.name) for v, (lat, lon) in keep]
            total = int(np.count_nonzero(reachable_cells(free, starts, covered) & ~covered))  # starts are free
            record["cells"] = total
            if total == 0:
                self._set_owner(lambda o: o.fill(-1))
                for v in vehicles:
                    v.state = "done"
                self.state = None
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

            def assign(owner):
                owner.fill(-1)
                for v, vp in zip(vehicles, fp.vehicles):
                    owner[vp.part & ~covered] = v.index  # a share is the cells left
            self._set_owner(assign)
            self._planned_free = free
            jobs = [self._pool.submit(self._give, v, vp, reason, free, first) for v, vp in zip(vehicles, fp.vehicles)]
            for v in vehicles[take:]:
                v.state = "done"
            pending = set(jobs)
            while pending:  # a vehicle resumed sails while the others' hand-overs run: follow it
                _, pending = wait_futures(pending, timeout=0.05)
                for v in self.vehicles:
                    v.follow()
            record["verified_s"] = {v.name: round(t - since, 4) for v, job in zip(vehicles, jobs)
                                    if (t := job.result()) is not None}
            if len(record["verified_s"]) == len(jobs):
                record["all_verified_s"] = max(record["verified_s"].values(), default=0.0)
            record["makespan_s"] = max(((vp.delay_s or 0.0) + vp.duration_s for vp in fp.vehicles), default=0.0)
            record["delays_s"] = {v.name: vp.delay_s for v, vp in zip(vehicles, fp.vehicles)}
            self.divisions.append(record)
            self.state = None
            self.event("divided", f"{reason}: {total} cells among {', '.join(record['vehicles'][:take])}; "
                       f"every new mission verified {record.get('all_verified_s', float('nan')):.2f} s after "
                       "the detection" if "all_verified_s" in record else f"{reason}: not every hand-over "
                       "succeeded (retried)", **record)
        except (MissionError, GeometryError, PlanningError, ParameterError, TransportError) as err:
            if first:
                raise
            self.state = None
            self.last_error = str(err)
            self._retry_at = time.monotonic() + self.cfg.service.retry_delay_s
            for v in vehicles:
                v.state = "held"
            self.event("plan-failed", f"{reason}: {err}; the vehicles are left holding; retry in "
                       f"{self.cfg.service.retry_delay_s:g} s")
        finally:
            for lk in locks:
                lk.release()
        failed = [v for v in self.vehicles if v.dropped and v.dropped.startswith("start failed")
                  and v.dropped_at >= since]
        if first and failed:  # a vehicle that could not start: the others take its cells
            if not self.active():
                raise self._start_error
            self._divide(f"{', '.join(v.name for v in failed)} could not start", since=time.monotonic())

    def _divide_one(self, v, reason: str, *, since: float, first: bool) -> None:
        """The only vehicle that takes part takes every cell, replanned as any vehicle is."""
        free = self.free()
        left = free & ~self.covered()

        def assign(owner):  # as a division does: the cells left, none covered
            owner.fill(-1)
            owner[left] = v.index
        self._set_owner(assign)
        self._planned_free = free
        v.pending = v.recheck = None

        def run():
            t = self._replan_vehicle(v, reason, first=first, since=since)
            rec = {"reason": reason, "vehicles": [v.name], "cells": int(left.sum()),
                   # a whole plan (no horizon) sweeps every cell it can reach: none left unswept
                   "unswept": 0 if t is not None and v.plan_complete else None,
                   "verified_s": {} if t is None else {v.name: round(t - since, 4)}}
            if t is not None:
                rec["all_verified_s"] = rec["verified_s"][v.name]
            self.divisions.append(rec)
        if first:
            run()
        else:
            self._submit(v, run)

    def _set_owner(self, change) -> None:
        with self._lock:
            change(self.owner)
            self.owner_history.append((time.monotonic(), self.owner.copy()))

    def _check_holding(self, fp, names, record: dict):
        """``fp``'s launch delays checked again with each vehicle's hold where it is counted
        (:func:`holding_delays`); a vehicle no delay keeps clear gets None (it holds and is
        checked again at its launch, event ``separation-hold``)."""
        sep = fp.separation_m
        delays, changes = holding_delays([vp.track for vp in fp.vehicles], [vp.delay_s for vp in fp.vehicles], sep,
                                         speed_m_s=self.options.speed or 1.0)
        for k, before, d, other, c in changes:
            if d is None:
                record["holding_separation_m"] = c[1]
                self.event("separation-hold", f"{record['reason']}: {names[k]} would come within {c[1]:.1f} m "
                           f"of {names[other]} (separation {sep:g} m) at {c[2]:.0f} s with any launch delay; "
                           "it holds, checked again at its launch", vehicle=names[k],
                           pair=[names[k], names[other]], distance_m=c[1], time_s=c[2])
            else:
                self.event("separation-delay", f"{record['reason']}: {names[k]}'s launch delay {before:.0f} s -> "
                           f"{d:.0f} s, to stay {sep:g} m clear of the others while it holds", vehicle=names[k],
                           delay_s=d)
        if not changes:
            return fp
        return dataclasses.replace(fp, vehicles=tuple(dataclasses.replace(vp, delay_s=d)
                                                      for vp, d in zip(fp.vehicles, delays)))

    def _hold_for_division(self, v):
        """Hold ``v``; (lat, lon) where it holds, or None (it could not be stopped: it drops out)."""
        try:
            return v.hold()
        except TransportError as err:
            v.drop(f"could not be held for a division: {err}")
            v.say("dropout", f"could not be held ({err}); it is left out")
            return None

    def _give(self, v, vp, reason: str, planned_on: np.ndarray, first: bool) -> float | None:
        """Hand vehicle ``v`` its share's plan ``vp`` (a :class:`~gbnn_mission.fleet.VehiclePlan`)
        by the one hand-over (:meth:`Service._hand_over`); the monotonic time of its read-back."""
        path = vp.plan.result.path
        if not vp.plan.missions or not len(path):
            # nothing to sail (a share of one cell is sailed: holding off its centre covers nothing)
            v.state = "done"
            return time.monotonic()
        marks: dict[str, float] = {}
        try:
            missions = missions_home(self.grid, vp, self.options, v.home)
            self._hand_over(v, missions, route_cells=vp.plan.route.cells, path=np.asarray(path), reason=reason,
                            planned_on=planned_on, marks=marks, delay=vp.delay_s, since=marks.get("upload"),
                            record={"cells": int(vp.part.sum()), "launch_delay_s": vp.delay_s})
            return marks.get("verified")
        except TransportError as err:
            self._hand_over_failed(v, reason, err, first=first)
        except MissionError as err:
            self._plan_failed(v, reason, err)
        return None

    # -- separation between vehicles, mid-survey ----------------------------------------------

    def separation_m(self) -> float:
        s = self.cfg.fleet.separation_m
        return DEFAULT_SEPARATION_CELLS * self.grid.cell_size if s is None else float(s)

    def remaining_track(self, v):
        """(TimedTrack from now, delay s) of what ``v`` still sails (on, or after its launch
        delay), or None when it is out of the others' way (at rest at the surface, or not heard).
        A vehicle gone silent sails what it sailed when last heard, for :data:`LOST_FAILSAFE_S`
        and its rise after its last HEARTBEAT (docs/fleet.md, "Separation")."""
        lost = v.dropped is not None and v.lost_share
        st, c = v.lost_share if lost else (v.status(), v.current)
        if st is None or st.lat is None:
            return None
        if lost:  # as far as its failsafe lets it sail, from its last fix
            left = LOST_FAILSAFE_S + descent_time_s(max(0.0, -(st.z or 0.0)))
            left -= time.monotonic() - (st.heartbeat_at or v.dropped_at)
            got = self._remaining(v, st, c)
            return None if got is None or left <= 0 else (until(got[0], left + got[1]), got[1])
        return self._remaining(v, st, c)

    def _remaining(self, v, st, c):
        here = (st.lat, st.lon)
        surfaced = at_surface(st)
        if v.state == "waiting" and c is not None:
            delay = max(0.0, (v.resume_at or 0.0) - (st.fix_time_s or 0.0))
            return items_track(self.grid, self.options, here, c.mission.items[1:], surfaced=surfaced,
                               waits=not surfaced), delay
        if moving(st) and c is not None:
            seq = st.mission_seq or 1
            return items_track(self.grid, self.options, here, [it for it in c.mission.items[1:] if it.seq >= seq],
                               surfaced=False, waits=True), 0.0
        return None if surfaced else (resting_track(self.grid, here), 0.0)

    def _others(self, v) -> list:
        """The vehicles ``v`` must keep clear of: those taking part, and those dropped out on a
        silent link (they may still be sailing their old share where they were last heard)."""
        return [o for o in self.vehicles if o is not v and ((o.dropped is None and o.link is not None)
                or (o.dropped is not None and o.dropped.startswith("link silent") and o.lost_share))]

    def _separation_delay(self, v, mission, reason: str) -> float | None:
        """The shortest delay (s of ``v``'s clock from now) for which ``v``, holding where it is
        until then and then sailing ``mission`` from item 1, stays ``fleet.separation_m`` and the
        duration model's error clear of every other vehicle's remaining track (:func:`hold_delay`);
        None when no delay does (event ``separation-hold``: it holds, checked again)."""
        others = [(o, tr) for o in self._others(v) if (tr := self.remaining_track(o)) is not None]
        if not others:
            return 0.0
        st = v.status()
        surfaced = at_surface(st)
        mine = items_track(self.grid, self.options, (st.lat, st.lon), mission.items[1:], surfaced=surfaced,
                           waits=not surfaced)
        # the tracks are the model's timing of the waypoint polylines; ArduSub keeps to the
        # polyline (0.7 m at most on the SITL) but not to the model's pace along it: the margin is
        # the model's error along a track while they move, measured on the SITL (docs/fleet.md)
        sep, tracks = self.separation_m(), [tr for _, tr in others]
        d, c = hold_delay(mine, tracks, sep, speed_m_s=self.options.speed or 1.0, model_error=True)
        if d is None:
            o = others[c[0]][0]
            v.say("separation-hold", f"{reason}: its new mission would come within {c[1]:.1f} m of {o.name} "
                  f"(separation {sep:g} m and the duration model's error: {c[3]:.1f} m) {c[2]:.0f} s from "
                  f"now, and no delay keeps it clear yet: it holds, checked again in {SEPARATION_RETRY_S:g} s",
                  pair=[v.name, o.name], distance_m=c[1], time_s=c[2])
        elif d > 0:
            c = hold_delay(mine, tracks, sep, speed_m_s=self.options.speed or 1.0, max_delay_s=0.0,
                           model_error=True)[1]
            v.say("separation-delay", f"{reason}: it holds {d:.0f} s before it sails its new mission "
                  f"(else within {c[3]:.1f} m of {others[c[0]][0].name})", delay_s=d,
                  pair=[v.name, others[c[0]][0].name])
        return d
