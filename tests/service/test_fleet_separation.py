"""serve with a fleet: a vehicle replanned on its own (its part done, an obstacle on its mission)
sails its new mission only when that keeps it ``fleet.separation_m`` clear of the other vehicles'
remaining tracks; else it holds for the shortest delay that does (issue 14).

The check on constructed tracks (:func:`hold_delay`, and :meth:`Service._separation_delay`
on vehicles whose status and mission are set by hand, no link), then two mock vehicles where an
obstacle replan of one would cross the other's path at the same time: the service delays it and
no two true positions come closer than the separation while both sail. Every wait is bounded.
"""

from __future__ import annotations

import json
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.fleet.separation import (
    TimedTrack,
    closest_approach,
    hold_delay,
    items_track,
    model_clearance,
)
from gbnn_mission.replan.progress import Part
from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from gbnn_mission.transport.base import VehicleStatus
from tests.service.conftest import HOME, M_LAT, polygon_feature
from tests.service.test_fleet_serve import (
    Recorded,
    dock,
    events,
    fleet_config,
    samples_of,
    wait,
)

SEP = 5.0
#: The mocks' speed-up here (10 before; the other fleet tests run at 25). The service's latencies
#: (a hand-over's, a launch's, the replan's own) are wall time, SPEEDUP times longer on the mocks'
#: clock, and the separation is planned without them (the service's check adds the duration
#: model's error, a few seconds of timing either way; before, both waypoint radii: about a second): with a 15 m separation the mocks came within 14.3 m in 1 run of 3
#: at 50 and within 13.2 m in 1 of 9 at 25 (closest 17.9-18.5 m in the others); 18.1 and 21.1 m
#: at 15, 21.5 m at 10.
SPEEDUP = 15.0


def line(a, b, t1, *, waits=True, stays=False):
    return TimedTrack(np.array([a, b], float), np.array([0.0, t1]), stays=stays, waits=waits)


def item(seq, lat, lon, command=mavlink.MAV_CMD_NAV_WAYPOINT):
    return SimpleNamespace(seq=seq, lat=lat, lon=lon, command=command, has_position=True)


def mission_through(points_ne):
    """A mission (home, then a waypoint per (north, east) metres from HOME)."""
    items = [item(0, *HOME)]
    for k, (n, e) in enumerate(points_ne, start=1):
        items.append(item(k, HOME[0] + n / M_LAT, HOME[1] + e / (M_LAT * math.cos(math.radians(HOME[0])))))
    return SimpleNamespace(items=items)


class Still:
    """A link that only reports a status."""

    def __init__(self, st):
        self.st = st

    def status(self):
        return self.st


def status_at(n, e, *, sailing=False, seq=1, z=-2.0):
    return VehicleStatus(armed=True, mode=ArduSubMode.AUTO if sailing else ArduSubMode.POSHOLD,
                         lat=HOME[0] + n / M_LAT, lon=HOME[1] + e / (M_LAT * math.cos(math.radians(HOME[0]))),
                         z=z, heading_deg=0.0, vn=0.0, ve=0.0, fix_time_s=100.0, mission_seq=seq,
                         mission_total=3, mission_state=mavlink.MISSION_STATE_ACTIVE if sailing else 0)


@pytest.fixture
def two(tmp_path, survey_file):
    """The service with two vehicles (never started: no link, no thread); speed 2 m/s."""
    fake = {"a": SimpleNamespace(url="tcp://127.0.0.1:1", speedup=SPEEDUP),
            "b": SimpleNamespace(url="tcp://127.0.0.1:2", speedup=SPEEDUP)}
    service = Service(fleet_config(tmp_path, survey_file, fake, separation_m=SEP))
    try:
        yield service
    finally:
        service._pool.shutdown()


def test_the_service_delays_a_replan_that_crosses_a_sailing_vehicle_at_the_same_time(two):
    a, b = two.vehicles
    # b sails east along n = 20, from e = 20 through (20, 40) to e = 60 and on; a holds at (0, 40) and
    # is replanned north through (20, 40): the same 20 m to the crossing for both, the same time
    b.link = Still(status_at(20, 20, sailing=True, seq=2))
    b.current = Part(1, mission_through([(20, 0), (20, 20), (20, 60), (20, 100)]), np.zeros((0, 2)), 0.0)
    b.state = "running"
    a.link = Still(status_at(0, 40))
    crossing = mission_through([(0, 40), (40, 40)])
    mine = items_track(two.grid, two.options, (a.link.st.lat, a.link.st.lon), crossing.items[1:], surfaced=False,
                       waits=True)
    theirs, _ = two.remaining_track(b)
    assert closest_approach(mine, theirs)[0] < 1.0
    d = two._separation_delay(a, crossing, "test")
    assert d is not None and d > 0
    assert closest_approach(mine, theirs, delay_a=d)[0] >= SEP
    # longer than the separation alone needs: the duration model's measured error on top, as a
    # shift of either's timing along its track (fleet/separation.py model_clearance)
    assert d > hold_delay(mine, [(theirs, 0.0)], SEP, speed_m_s=2.0)[0]
    assert model_clearance(mine, theirs, SEP, delay_a=d, speed_m_s=2.0)[0] >= 0
    ev = events(two, "separation-delay")
    assert ev and ev[-1]["pair"] == ["a", "b"] and ev[-1]["delay_s"] == d
    # the same new mission once b has passed the crossing (it heads for its last waypoint from e = 70)
    b.link = Still(status_at(20, 70, sailing=True, seq=4))
    assert two._separation_delay(a, crossing, "test") == 0.0
    # a mission that keeps away from b's lane: none
    b.link = Still(status_at(20, 20, sailing=True, seq=2))
    assert two._separation_delay(a, mission_through([(0, 40), (0, 0)]), "test") == 0.0


def test_the_service_holds_a_replan_that_no_delay_keeps_clear_and_reports_it(two):
    a, b = two.vehicles
    b.link = Still(status_at(20, 40))  # b holds at depth on a's new track, for ever as far as we know
    b.state = "held"
    a.link = Still(status_at(0, 40))
    assert two._separation_delay(a, mission_through([(0, 40), (40, 40)]), "test") is None
    ev = events(two, "separation-hold")
    assert ev and ev[-1]["pair"] == ["a", "b"] and ev[-1]["distance_m"] < SEP
    # at rest at the surface b is out of the way
    b.link = Still(status_at(20, 40, z=0.0))
    assert two._separation_delay(a, mission_through([(0, 40), (40, 40)]), "test") == 0.0


# -- two mocks: an obstacle replan that would cross the other's path -------------------------

@pytest.fixture
def pair():
    """Two recorded mocks on their own free 127.0.0.1 ports, docked 0 and 80 m east of HOME."""
    out = {}
    try:
        for k, east in enumerate((0.0, 80.0)):
            out[f"v{k + 1}"] = Recorded(speedup=SPEEDUP, home=dock(east)).start()
        yield out
    finally:
        for m in out.values():
            m.stop()


def closest_while_sailing(service, samples):
    """(distance m, wall time) of the two mocks' closest true positions at the same moment while
    both sailed: armed in AUTO at the survey depth (2 m; the separation's rule: one that rises at
    its end to the surface has left the others' depth, separation.py). The moments are every
    simulation step of either mock (:class:`Recorded`), each with the other's state then (its
    last step before)."""
    a, b = (np.array(samples[v.name], float) for v in service.vehicles)
    t = np.union1d(a[:, 0], b[:, 0])
    ia = np.searchsorted(a[:, 0], t, side="right") - 1
    ib = np.searchsorted(b[:, 0], t, side="right") - 1
    ok = (ia >= 0) & (ib >= 0)
    t, a, b = t[ok], a[ia[ok]], b[ib[ok]]
    both = ((a[:, 4] > 0) & (b[:, 4] > 0) & (a[:, 5] == ArduSubMode.AUTO) & (b[:, 5] == ArduSubMode.AUTO)
            & (np.maximum(a[:, 3], b[:, 3]) < -1.5))
    if not both.any():
        return math.inf, math.nan
    ea, na = service.grid.lonlat_to_metres(a[both, 2], a[both, 1])
    eb, nb = service.grid.lonlat_to_metres(b[both, 2], b[both, 1])
    d = np.hypot(np.asarray(ea) - eb, np.asarray(na) - nb)
    k = int(np.argmin(d))
    return float(d[k]), float(t[both][k])


def about_to_pass(service, sep: float):
    """(R, O) when vehicle O's remaining track comes within ``sep`` of where R, sailing, is now,
    3 to 30 s (their clock) from now: an obstacle replan of R then, from where it holds, would
    have O pass it. None otherwise."""
    for r, o in ((a, b) for a in service.vehicles for b in service.vehicles if a is not b):
        if r.state != "running" or o.state != "running":
            continue
        here, theirs = r.status(), service.remaining_track(o)
        if here is None or theirs is None or here.lat is None:
            continue
        e, n = service.grid.lonlat_to_metres(here.lon, here.lat)
        at = TimedTrack(np.array([[float(e), float(n)]]), np.zeros(1), stays=True, waits=True)
        d, t = closest_approach(at, theirs[0], delay_b=theirs[1])
        if d < sep and 3.0 < t < 30.0:
            return r, o
    return None


@pytest.mark.slow
def test_an_obstacle_replan_that_would_cross_the_other_vehicle_is_delayed(tmp_path, survey_file, pair):
    sep = 15.0
    cfg = fleet_config(tmp_path, survey_file, pair, separation_m=sep)
    # surface: a vehicle done is out of the others' way (loitering at depth it would block them)
    cfg = cfg.model_copy(update={"mission": cfg.mission.model_copy(update={"end": "surface"})})
    service = Service(cfg)
    try:
        service.start()
        r, o = wait(lambda: about_to_pass(service, sep), 60, "one vehicle about to pass where the other is")
        st, c = r.status(), r.current
        ahead = [it for it in c.mission.items[1:] if it.seq > (st.mission_seq or 1) and it.has_position]
        it = ahead[min(1, len(ahead) - 1)]
        n = (it.lat - HOME[0]) * M_LAT
        e = (it.lon - HOME[1]) * M_LAT * np.cos(np.radians(HOME[0]))
        service.add_obstacles(json.dumps(polygon_feature(n - 2, e - 2, n + 2, e + 2, id="buoy", buffer_m=1.0)),
                              source="api")
        wait(lambda: any(e.get("vehicle") == r.name and e.get("version", 0) >= 2
                         for e in events(service, "mission")), 20, f"{r.name} replanned")
        assert service.wait_done(90), service.status()
    finally:
        service.stop()
    held = [e for e in events(service, "separation-hold") + events(service, "separation-delay")
            if e.get("vehicle") == r.name and e.get("pair") == [r.name, o.name]]
    assert held, f"{r.name}'s replan was handed over without a delay"
    assert service.status()["coverage_rate"] == 1.0
    d, t = closest_while_sailing(service, samples_of(pair))
    when = [(round(e["t"] - time.time() + time.monotonic() - t, 2), e["kind"], e.get("vehicle"))
            for e in service.store.events(5000)]  # seconds from the closest approach
    assert d >= sep, f"{when}: the mocks came within {d:.1f} m of each other while both sailed (separation {sep:g} m)"
