"""The one service, for one vehicle (a ``[vehicle]`` table) and for three (``[[vehicle]]``
entries): every behaviour below is the same code per vehicle (issue 24), so every test runs
both ways on the mock. Sonar, an obstacle posted while a vehicle replans, a restart mid-survey,
a lost link, a failed upload and done-detection.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from gbnn_mission.path.route import route_clear
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from sitl.faults import Faults
from tests.relay import Relay
from tests.service.conftest import HOME, M_LAT, inside_clearance, polygon_feature
from tests.service.test_fleet_serve import (
    check_once_each,
    events,
    fleet_files,  # noqa: F401 (a fixture)
    heartbeat_hz,
    samples_of,
    start_mocks,
    wait,
)

pytestmark = pytest.mark.slow

DOCKS_EAST = (0.0, 40.0, 80.0)


@pytest.fixture(params=[1, 3], ids=["one", "three"])
def crew(request):
    """One or three recorded mocks (v1, v2, v3) docked on the survey's south lane."""
    mocks = start_mocks(DOCKS_EAST[:request.param])
    try:
        yield mocks
    finally:
        for m in mocks.values():
            m.stop()


def config(tmp_path, survey, mocks, *, urls: dict | None = None, end: str = "surface", **vehicle) -> ServiceConfig:
    """A single ``[vehicle]`` table for one mock, ``[[vehicle]]`` entries for more."""
    urls = urls or {}
    entries = [{"connect": urls.get(name, m.url), "transport": "pymavlink", "timeout_s": 10.0,
                "heartbeat_hz": heartbeat_hz(m), **vehicle} for name, m in mocks.items()]
    if len(entries) > 1:
        entries = [dict(e, name=name) for e, name in zip(entries, mocks)]
    return ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": 10.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "speed_m_s": 2.0, "end": end},
        "vehicle": entries[0] if len(entries) == 1 else entries,
        # silent_s: a short drop (the link test) is a lost link, not a dropout
        "fleet": {"separation_m": 5.0, "silent_s": 10.0, "rejoin_s": 0.25},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.2},
    })


def mine(service, e) -> bool:
    """An event of the last vehicle (of the only one, with one)."""
    return e.get("vehicle") == service.vehicles[-1].name


def obstacle_on(service, cell, oid: str) -> str:
    """A 4 m square (clearance 1 m) on ``cell``, as the API takes it."""
    lon, lat = service.grid.cell_to_lonlat([cell])[0]
    n, e = (lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LAT * np.cos(np.radians(HOME[0]))
    return json.dumps(polygon_feature(n - 2, e - 2, n + 2, e + 2, id=oid, buffer_m=1.0))


def far_cell(service, index: int):
    """The easternmost cell of vehicle ``index``'s share, in the middle of its lane."""
    ys, xs = np.nonzero((service.owner == index) & service.free())
    x = int(xs.max())
    return x, int(np.median(ys[xs == x]))


def test_the_sonar_alone_sees_a_rock_on_a_lane_and_it_is_sailed_around(tmp_path, fleet_files, crew):  # noqa: F811
    service = Service(config(tmp_path, fleet_files, crew))
    try:
        service.start()
        v, m = service.vehicles[-1], crew[service.vehicles[-1].name]
        # a rock on the middle of its longest north-south leg, 4 m square, that nobody posts
        legs = [m._frame.to_en(it.lat, it.lon) for it in v.current.mission.items[1:] if it.x or it.y]
        a, b = max(zip(legs, legs[1:]), key=lambda ab: abs(ab[1][1] - ab[0][1]))
        e, n = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        rock_en = Polygon([(e - 2, n - 2), (e + 2, n - 2), (e + 2, n + 2), (e - 2, n + 2)])
        assert LineString([a, b]).intersects(rock_en)
        rock = [(HOME[1] + x / (M_LAT * np.cos(np.radians(HOME[0]))), HOME[0] + y / M_LAT)
                for x, y in rock_en.exterior.coords[:-1]]
        for mock in crew.values():
            mock.add_obstacle(rock)
        wait(lambda: [o for o in service.obstacles.items.values() if o.source == "sonar"], 60, "a sonar obstacle")
        assert service.wait_done(120), service.status()
        for name, mock in crew.items():
            assert not mock.entered_obstacle(), f"{name} sailed into the rock"
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


def test_an_obstacle_posted_while_a_vehicle_replans_is_checked_against_its_new_mission(
        tmp_path, fleet_files, crew, monkeypatch):  # noqa: F811
    from gbnn_mission.service import handover as runner

    service = Service(config(tmp_path, fleet_files, crew))
    trap, posted = {}, {}
    real = runner.replan

    def replan_then_post(*args, **kwargs):
        r = real(*args, **kwargs)
        if trap and not posted and r.route is not None and len(r.route.cells) > 4:
            cell = tuple(int(c) for c in r.route.cells[len(r.route.cells) // 2])
            service.add_obstacles(obstacle_on(service, cell, "late"), source="api")  # on its new route
            posted["cell"] = cell
        return r

    monkeypatch.setattr(runner, "replan", replan_then_post)
    try:
        service.start()
        v = service.vehicles[-1]
        trap["on"] = True
        service.add_obstacles(obstacle_on(service, far_cell(service, v.index), "first"), source="api")
        wait(lambda: posted, 20, "the obstacle posted during the replan")
        wait(lambda: v.current is not None and v.state in ("running", "done")
             and route_clear(v.current.path, service.free()), 30, "its mission clear of the late obstacle")
        assert service.wait_done(120), service.status()
        assert not inside_clearance(service, crew, "late"), "a vehicle sailed inside the late obstacle's clearance"
        for mock in crew.values():
            assert not mock.entered_obstacle()
    finally:
        service.stop()


def test_a_service_restarted_mid_survey_resumes_from_its_state_folder(tmp_path, fleet_files, crew):  # noqa: F811
    cfg = config(tmp_path, fleet_files, crew)
    first = Service(cfg)
    try:
        first.start()
        wait(lambda: first.status()["coverage_rate"] > 0.3, 90, "30% covered")
    finally:
        first.stop()  # the vehicles go on (then disarm: the GCS failsafe); the state is flushed
    kept = first.covered()
    versions = {v.name: v.version for v in first.vehicles}
    again = Service(cfg)
    try:
        assert again.store.resumed and (again.covered() == kept).all(), "every covered cell reloaded"
        again.start()
        restarted = events(again, "start")[-1]
        assert restarted["message"] == "resumed from the state folder"
        assert not (again.owner[kept] >= 0).any(), "no covered cell is given out again"
        wait(lambda: all(v.version > versions[v.name] for v in again.vehicles), 30, "every vehicle's next mission")
        first_after = {}
        for e in events(again, "mission"):
            if e["t"] >= restarted["t"]:
                first_after.setdefault(e["vehicle"], e["version"])
        assert first_after == {name: n + 1 for name, n in versions.items()}, "mission versions go on"
        assert again.wait_done(150), again.status()
        assert again.status()["coverage_rate"] == 1.0
    finally:
        again.stop()


def test_a_lost_link_is_reported_for_its_vehicle_and_the_survey_goes_on(tmp_path, fleet_files, crew):  # noqa: F811
    host, port = crew["v1"].url.removeprefix("tcpout://").rsplit(":", 1)
    with Relay((host, int(port))) as relay:
        service = Service(config(tmp_path, fleet_files, crew, urls={"v1": relay.url}, link_timeout_s=1.0))
        try:
            service.start()
            wait(lambda: service.status()["coverage_rate"] > 0.2, 90, "a fifth covered")
            relay.cut()
            entry = wait(lambda: [e for e in service.status()["vehicles"] if e["name"] == "v1"
                                  and e["state"] == "link-lost" and e["link"]["lost"]], 5, "v1's loss reported")[0]
            assert "link lost" in entry["last_error"], entry
            if len(crew) == 1:
                assert service.status()["state"] == "link-lost" and service.status()["link"]["lost"] is True
            else:
                others = [e for e in service.status()["vehicles"] if e["name"] != "v1"]
                assert not any(e["link"]["lost"] for e in others), others
            time.sleep(0.5)
            relay.mend()
            wait(lambda: service.vehicles[0].state not in ("link-lost",), 15, "v1 back")
            kinds = [e["kind"] for e in service.store.events(5000) if e.get("vehicle") == "v1"]
            assert kinds.index("link-lost") < kinds.index("link-restored") < kinds.index("link-resync"), kinds
            assert not events(service, "dropout"), "a short drop is no dropout"
            assert service.wait_done(150), service.status()
            assert service.status()["coverage_rate"] == 1.0
        finally:
            service.stop()


def test_a_failed_upload_leaves_the_vehicle_holding_and_is_retried(tmp_path, fleet_files, crew):  # noqa: F811
    service = Service(config(tmp_path, fleet_files, crew))
    try:
        service.start()
        v = service.vehicles[-1]
        wait(lambda: v.state == "running" and v.status().armed, 30, "the vehicle under way")
        crew[v.name].faults = Faults(error_ack_at=3, once=True)
        service.add_obstacles(obstacle_on(service, far_cell(service, v.index), "contact"), source="api")
        fail = wait(lambda: [e for e in events(service, "handoff-failed") if mine(service, e)], 20,
                    "the failed hand-over")[0]
        assert "MAV_MISSION_ERROR" in fail["message"] and "holding" in fail["message"], fail
        wait(lambda: [e for e in events(service, "mission") if mine(service, e) and e.get("version", 0) >= 2], 20,
             "the retry")
        assert service.wait_done(120), service.status()
        assert service.status()["coverage_rate"] == 1.0
        assert not inside_clearance(service, crew, "contact"), "a vehicle sailed inside the contact's clearance"
    finally:
        service.stop()


def test_done_comes_once_every_vehicle_has_covered_its_share(tmp_path, fleet_files, crew):  # noqa: F811
    service = Service(config(tmp_path, fleet_files, crew))
    try:
        service.start()
        assert service.wait_done(150), service.status()
        time.sleep(0.5)  # nothing after done: no second "done", no new mission
        done = events(service, "done")
        assert len(done) == 1 and "nothing reachable is left to cover" in done[0]["message"], done
        finished = events(service, "vehicle-done")
        assert {e["vehicle"] for e in finished} == set(crew), finished
        assert all(e["t"] <= done[0]["t"] for e in finished)
        st = service.status()
        assert st["state"] == "done" and st["coverage_rate"] == 1.0
        assert [e["state"] for e in st["vehicles"]] == ["done"] * len(crew)
    finally:
        service.stop()
    check_once_each(service, samples_of(crew))
