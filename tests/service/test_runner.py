"""The replanning service against the mock ArduSub (sped up). Every wait is bounded."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from sitl.faults import Faults
from tests.service.conftest import inside_clearance, make_config, offset, polygon_feature, sim_sleep

pytestmark = pytest.mark.slow

#: The mission speed (m/s) of the service tests (ArduSub's default is 1 m/s; make_config's 2): the
#: same survey in 2.5 times less of the mock's time and CPU. A faster vehicle brakes farther (0.75 s
#: of its speed) and sails farther while the service reacts, so no check gets easier: the sonar
#: test's vehicle, seen 30 m from the rock, is held 28.3 m from it (measured, two tests at once).
FAST_M_S = 5.0


def wait(pred, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def events(service, kind):
    return [e for e in service.store.events(1000) if e["kind"] == kind]


def local_polygon(n0, e0, n1, e1, grow=0.0):
    """The obstacle box in the mock's local metres (east, north), grown by ``grow``."""
    return Polygon([(e0, n0), (e1, n0), (e1, n1), (e0, n1)]).buffer(grow, join_style=2)


def vehicle_en(mock) -> tuple[float, float]:
    """Where the mock truly is, in its local metres (east, north)."""
    lat, lon, _ = mock.position
    return mock._frame.to_en(lat, lon)


def track_en(mock, since: int = 0):
    return [mock._frame.to_en(p.lat, p.lon) for p in mock.track()[since:]]


@pytest.fixture
def service(tmp_path, survey_file, mock):
    s = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S))
    yield s
    s.stop()


@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_covers_the_survey_and_reports_it(tmp_path, survey_file, mock, transport):
    service = Service(make_config(tmp_path, survey_file, mock, transport=transport, speed_m_s=FAST_M_S))
    try:
        service.start()
        assert events(service, "mission")[0]["version"] == 1
        assert service.wait_done(90), service.status()
        st = service.status()
        assert st["coverage_rate"] == 1.0 and st["covered_cells"] == st["reachable_cells"] == 60
        assert not mock.entered_obstacle()
    finally:
        service.stop()


def test_a_survey_longer_than_the_board_holds_is_flown_part_by_part(tmp_path, survey_file, mock):
    service = Service(make_config(tmp_path, survey_file, mock, max_items=8, speed_m_s=FAST_M_S))  # 5 waypoints a part
    try:
        service.start()
        assert service.store.load_mission(1)["parts"] > 2
        assert len(mock.mission()) <= 8
        assert service.wait_done(90), service.status()
        versions = [e for e in events(service, "mission") if "part complete" in e["message"]]
        assert len(versions) >= 2, "each part is followed by the next one"
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


def test_obstacle_on_the_path_mid_mission(service, mock):
    service.start()
    wait(lambda: service.status()["coverage_rate"] > 0.25, 60, "a quarter covered")
    # an obstacle across the lanes still to come, clearance 2 m
    box = (15, 45, 35, 65)
    t_post = time.monotonic()
    ids = service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [
        polygon_feature(*box, id="boat", buffer_m=2.0)]}), source="api")
    assert ids == ["boat"]
    wait(lambda: any(e.get("version", 0) >= 2 for e in events(service, "mission")), 15, "mission v2")
    latency = time.monotonic() - t_post
    landed = len(mock.track())
    assert latency < 10
    assert service.wait_done(90), service.status()
    grown = local_polygon(*box, grow=2.0)
    inside = [p for p in track_en(mock, landed) if grown.contains(Point(p))]
    assert not inside, f"{len(inside)} track points inside the obstacle's clearance after the replan"
    st = service.status()
    assert st["coverage_rate"] == 1.0 and st["reachable_cells"] < 60


def test_obstacle_that_moves_away_frees_cells_to_cover(service, mock):
    service.start()
    service.add_obstacles(json.dumps(polygon_feature(0, 20, 20, 40, id="buoy", buffer_m=1.0)), source="api")
    wait(lambda: any(e.get("version", 0) >= 2 for e in events(service, "mission")), 15, "replan around the buoy")
    blocked = service.obstacles.blocked["buoy"].copy()
    wait(lambda: service.status()["coverage_rate"] > 0.6, 90, "the vehicle past the buoy")
    assert not inside_clearance(service, {"v1": mock}, "buoy"), "it sailed inside the buoy's clearance"
    assert service.remove_obstacle("buoy")
    assert service.wait_done(90), service.status()
    assert (service.vehicles[0].tracker.covered & blocked).sum() == blocked.sum(), "freed cells are covered too"
    assert service.status()["coverage_rate"] == 1.0


def test_failed_upload_leaves_the_vehicle_holding_then_retries(service, mock):
    service.start()
    wait(lambda: service.status()["coverage_rate"] > 0.2, 60, "a fifth covered")
    samples = []  # (mode, east/north, stored positions, its clock) of the mock, sampled all along
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            with mock._lock:
                samples.append((mock.mode, vehicle_en(mock), [(it.x, it.y) for it in mock.mission()[1:]],
                                mock.sim_time))
            time.sleep(0.005)

    sampler = threading.Thread(target=sample, daemon=True)
    mock.faults = Faults(error_ack_at=3, once=True)
    n0 = len(samples)
    sampler.start()
    try:
        service.add_obstacles(json.dumps(polygon_feature(30, 60, 50, 80, id="contact")), source="api")
        fail = wait(lambda: events(service, "handoff-failed"), 20, "the failed hand-over")
        assert "MAV_MISSION_ERROR" in fail[0]["message"] and "holding" in fail[0]["message"]
        wait(lambda: any(e.get("version", 0) >= 2 for e in events(service, "mission")), 20, "the retry")
        time.sleep(0.3)
    finally:
        stop.set()
        sampler.join(5)
    v2 = [(it.x, it.y) for it in service.vehicles[0].current.mission.items[1:]]
    modes = [m for m, _, _, _ in samples[n0:]]
    first_hold = modes.index(16)
    resumed = next(i for i in range(first_hold, len(modes)) if modes[i] == 3)
    # once back in AUTO the vehicle holds exactly the verified new mission: nothing mixed ever runs
    assert samples[resumed][2] == v2
    # while it held (after stopping: 3 s of its clock after POSHOLD, four of its braking time
    # constants; the hold lasts over 3.5 s, the stop's 0.5 s calm included, before any upload),
    # it sailed nothing: old, new or mixed. (The middle sample of the hold, taken before, was
    # still braking when a loaded machine starved the sampler.)
    t_hold = samples[first_hold][3]
    settled_at = next(i for i in range(first_hold, resumed) if samples[i][3] >= t_hold + 3.0)
    settled = samples[settled_at][1]
    drift = max(np.hypot(e - settled[0], n - settled[1]) for _, (e, n), _, _ in samples[settled_at:resumed])
    assert drift < 0.5, f"the vehicle moved {drift:.2f} m while held"
    assert service.vehicles[0].current.version == 2
    assert service.wait_done(90)
    assert service.status()["coverage_rate"] == 1.0


def test_vehicle_inside_a_new_clearance_is_led_out(service, mock):
    service.start()
    wait(lambda: service.status()["coverage_rate"] > 0.1, 60, "under way")
    # a box on the vehicle and on the 15 m it sails next (3 s of its time): it is held inside it
    # if the service reacts within those 3 s of the vehicle's clock. That clock runs at wall time
    # from the box's posting until the service has switched it to POSHOLD: at speed-up 50 the 3 s
    # were 60 ms of wall time, too few for a loaded machine (1 run of 10 with three workers)
    speedup = mock.speedup
    with mock._lock:
        e, n = vehicle_en(mock)
        ve, vn, _ = mock.nav.vel
        mock.speedup = 1.0
    speed = float(np.hypot(ve, vn)) or 1.0
    e2, n2 = e + 15 * ve / speed, n + 15 * vn / speed
    box = (min(n, n2) - 1, min(e, e2) - 1, max(n, n2) + 1, max(e, e2) + 1)
    service.add_obstacles(json.dumps(polygon_feature(*box, id="onme", buffer_m=3.0)), source="api")
    held = mock.wait_until(lambda m: m.mode == ArduSubMode.POSHOLD, 10)
    with mock._lock:
        mock.speedup = speedup
    assert held, "the service did not hold the vehicle within 10 s of its clock"
    wait(lambda: events(service, "inside-obstacle"), 20, "the inside-obstacle report")
    assert service.wait_done(90)
    assert service.status()["coverage_rate"] == 1.0


def test_obstacle_swallowing_the_rest_is_reported(service, mock):
    service.start()
    wait(lambda: service.status()["coverage_rate"] > 0.2, 60, "under way")
    e, n = vehicle_en(mock)
    # everything east of the vehicle's lane (and a bit) becomes an obstacle
    service.add_obstacles(json.dumps(polygon_feature(-20, e + 6, 80, 120, id="wall", buffer_m=0)), source="api")
    assert service.wait_done(60), service.status()
    done = events(service, "done")[-1]
    assert "nothing reachable" in done["message"]
    assert service.status()["coverage_rate"] == 1.0


def test_sonar_contact_becomes_obstacle_cells_where_it_is(service, mock):
    # at 5 m/s the contact is placed from the fix the vehicle had when the scan came: placed from
    # the fix when the loop read it, it fell a cell off the rock under load (once in four runs)
    from shapely.geometry import LineString

    service.start()
    # a rock the service does not know of, on the lane the first mission sails (east 60 m, from
    # north 0 to 50): without the sonar the vehicle would sail through it
    rock = [offset(23, 58), offset(23, 62), offset(27, 62), offset(27, 58)]
    rock_en = local_polygon(23, 58, 27, 62)
    legs = [mock._frame.to_en(it.lat, it.lon) for it in service.vehicles[0].current.mission.items[1:] if it.x or it.y]
    assert any(LineString([a, b]).intersects(rock_en) for a, b in zip(legs, legs[1:])), "v1 crosses the rock"
    mock.add_obstacle(rock)  # the mock's sonar sees it within 30 m
    wait(lambda: [o for o in service.obstacles.items.values() if o.source == "sonar"], 60, "a sonar obstacle")
    seen_at = len(mock.track())
    rock_cells = service.grid.blocked_cells(Polygon(rock), 0.0)
    sonar = np.zeros_like(rock_cells)
    for oid, m in service.obstacles.blocked.items():
        if service.obstacles.items[oid].source == "sonar":
            sonar |= m
    assert (sonar & rock_cells).any(), "the contact lies on the rock's cells"
    ys, xs = np.nonzero(sonar)
    ry, rx = np.nonzero(rock_cells)
    assert abs(xs.mean() - rx.mean()) <= 1.5 and abs(ys.mean() - ry.mean()) <= 1.5
    done = service.wait_done(80)
    assert not mock.entered_obstacle(), "the vehicle sailed into the rock"
    assert done, service.status()
    after = track_en(mock, seen_at)
    lane = [(e, n) for e, n in after if abs(e - 60) < 5]
    assert any(n < 23 for _, n in lane) and any(n > 27 for _, n in lane), "it sailed the rock's lane on both sides"
    assert max(e for e, _ in after) > 85, "and went on past it to the far lanes"
    assert min(rock_en.distance(Point(p)) for p in after) < 12, "it came close: the rock was really in its way"
    assert service.status()["coverage_rate"] == 1.0


def test_upload_only_then_the_operator_starts_it(tmp_path, survey_file, mock):
    cfg = make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S)
    cfg = cfg.model_copy(update={"vehicle": cfg.vehicle.model_copy(update={"start": False})})
    s = Service(cfg)
    try:
        s.start()
        assert s.state == "uploaded" and not mock.armed
        sim_sleep(mock, 10.0)  # the vehicle's 10 s: nothing sails before the operator starts it
        assert s.status()["covered_cells"] == 0
        s.vehicles[0].link.start()  # what an operator does from a ground station
        wait(lambda: events(s, "operator-start"), 10, "the service noticing the start")
        s.add_obstacles(json.dumps(polygon_feature(20, 40, 40, 60, id="late")), source="api")
        wait(lambda: any(e.get("version", 0) >= 2 for e in events(s, "mission")), 20, "the replan")
        assert s.wait_done(90)
        assert s.status()["coverage_rate"] == 1.0
    finally:
        s.stop()


def test_a_replan_that_cannot_be_planned_leaves_the_vehicle_holding(service, mock, monkeypatch):
    """A planning error mid-mission (e.g. --end rtl with home cut off by a new obstacle) is
    reported and retried; the vehicle holds and the old mission is not resumed."""
    import gbnn_mission.service.handover as runner
    from gbnn_mission.errors import MissionError
    service.start()
    wait(lambda: service.status()["coverage_rate"] > 0.2, 60, "a fifth covered")

    def cannot(*a, **k):
        raise MissionError("--end rtl: home is not in straight, clear sight of any navigable cell")
    monkeypatch.setattr(runner, "replan", cannot)
    service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [
        polygon_feature(15, 45, 35, 65, id="boat", buffer_m=2.0)]}), source="api")
    wait(lambda: events(service, "plan-failed"), 15, "the plan-failed event")
    assert service.status()["state"] == "held" and "home" in service.last_error
    wait(lambda: mock.mode == ArduSubMode.POSHOLD, 5, "the vehicle in POSHOLD")
    lat0, lon0, _ = mock.position
    sim_sleep(mock, 20.0)  # 20 s of the mock's time: it would sail 100 m in AUTO at 5 m/s
    lat1, lon1, _ = mock.position
    moved = np.hypot((lat1 - lat0) * 111_320.0, (lon1 - lon0) * 111_320.0 * np.cos(np.radians(lat0)))
    assert mock.mode == ArduSubMode.POSHOLD and moved < 1.0, f"it held ({moved:.2f} m)"


def test_a_sonar_scan_is_placed_from_the_fix_the_vehicle_had_when_it_came(tmp_path, survey_file):
    """The loop may read a scan late (a busy machine, a fast vehicle): the contact is placed from
    the vehicle's state when the scan arrived, not from where it is when the loop runs."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from gbnn_mission.transport.base import VehicleStatus

    class Link:  # what the reader thread sees: the state at each message
        st = None

        def status(self):
            return self.st

    class NoVehicle:
        url, speedup = "tcpout://127.0.0.1:9", 50.0

    service = Service(make_config(tmp_path, survey_file, NoVehicle()))
    service.vehicles[0].link = Link()

    def at(north, east):
        lon, lat = offset(north, east)
        return VehicleStatus(lat=lat, lon=lon, heading_deg=0.0)
    # one contact 10 m north (earth frame), the rest nothing within range
    scan = {"frame": mavlink.MAV_FRAME_GLOBAL, "angle_offset": 0.0, "increment": 5, "increment_f": 5.0,
            "min_distance": 10, "max_distance": 3000, "distances": [1000] + [3001] * 71}
    service.vehicles[0].link.st = at(10, 30)
    service.vehicles[0]._on_message("OBSTACLE_DISTANCE", scan)
    service.vehicles[0].link.st = at(30, 30)  # 20 m on when the loop reads the scan
    service._add_sonar_contact(service.vehicles[0].sonar)
    (o,) = [o for o in service.obstacles.items.values() if o.source == "sonar"]
    c = o.geometry.centroid
    e, n = service.grid.lonlat_to_metres(*offset(20, 30))
    ge, gn = service.grid.lonlat_to_metres(c.x, c.y)
    assert np.hypot(float(ge - e), float(gn - n)) < 0.5, "the contact lies 10 m north of the fix at the scan"
