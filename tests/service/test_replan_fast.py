"""The fast replan after an obstacle change: a horizon of planner moves (the first moves of the
whole replan, the part ending at its last waypoint), planned while the vehicle brakes and used
only if it stops in the cell the plan starts from."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import Point, Polygon

from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.path.route import route_clear
from gbnn_mission.replan.remainder import replan
from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode, handoff
from gbnn_mission.transport.base import VehicleStatus
from tests.checkers import check_mission_seq, check_moves
from tests.service.conftest import make_config, offset, polygon_feature
from tests.service.test_runner import (
    FAST_M_S,
    events,
    local_polygon,
    track_en,
    vehicle_en,
    wait,
)

LAT0, LON0 = -33.85, 151.25
END_ITEMS = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_LOITER_UNLIM)


def _grid(w_m: float, h_m: float, cell: float):
    dlat = h_m / 111_320.0
    dlon = w_m / (111_320.0 * math.cos(math.radians(LAT0)))
    poly = Polygon([(LON0, LAT0), (LON0 + dlon, LAT0), (LON0 + dlon, LAT0 + dlat), (LON0, LAT0 + dlat)])
    return grid_survey(Survey(poly, (), "rect"), cell_size=cell, lane_angle=0)


def _case(w_m, h_m, cell):
    """A survey a third swept, a new obstacle in the rest, the vehicle at the next lane's foot."""
    g = _grid(w_m, h_m, cell)
    h, w = g.navigable.shape
    covered = np.zeros_like(g.navigable)
    covered[:, :w // 3] = True
    free = g.navigable.copy()
    free[h // 3:h // 2, w // 2:w // 2 + 3] = False
    lon, lat = g.cell_to_lonlat([[w // 3, 0]])[0]
    home = tuple(g.cell_to_lonlat([[0, 0]])[0][::-1])
    return g, free, covered, float(lon), float(lat), home


def _replan(case, end="loiter", horizon=None):
    g, free, covered, lon, lat, home = case
    return replan(g, free, covered, lon, lat, options=MissionOptions(depth=3, speed=1.0, end=end),
                  home_latlon=home, heading_deg=0.0, horizon=horizon)


@pytest.mark.parametrize("size", [(200, 100, 10.0), (400, 300, 5.0)], ids=["200-cells", "4800-cells"])
def test_a_horizon_is_the_first_moves_of_the_whole_replan(size):
    case = _case(*size)
    g, free, covered = case[:3]
    full = _replan(case)
    moves = (len(full.path) - 1) // 3
    part = _replan(case, horizon=moves)
    assert full.complete and not part.complete
    assert len(part.path) == moves + 1
    assert np.array_equal(part.path, full.path[:moves + 1]), "the same planner, stopped early"
    assert part.start_cell == full.start_cell == (g.width // 3, 0) and not part.vehicle_blocked
    assert (part.remaining_cells, part.unreachable_cells) == (full.remaining_cells, full.unreachable_cells)
    check_moves(part.path, free)  # never into the new obstacle, no corner cut
    assert route_clear(part.route.cells, free)  # every leg (pulled transits too) in sight
    for m in part.missions:
        check_mission_seq(m)
        assert not any(it.command in END_ITEMS for it in m.items), "a horizon's part has no end item"
    last = part.missions[-1].items[-1]
    lon, lat = g.cell_to_lonlat(part.path[-1:])[0]
    assert last.command == mavlink.MAV_CMD_NAV_WAYPOINT
    assert abs(last.lat - lat) < 2e-7 and abs(last.lon - lon) < 2e-7, "it ends at the path's last cell"
    assert part.missions[-1].meta["continues"] is True


@pytest.mark.parametrize("end", ["surface", "rtl"])
def test_a_horizon_past_the_end_is_the_whole_replan(end):
    case = _case(200, 100, 10.0)
    full = _replan(case, end)
    part = _replan(case, end, horizon=10 * len(full.path))
    assert part.complete
    assert np.array_equal(part.path, full.path)
    assert [m.items for m in part.missions] == [m.items for m in full.missions]
    assert part.missions[-1].items[-1].command == mavlink.MAV_CMD_NAV_LAND
    if end == "rtl":  # the way home is there: the last waypoint before LAND is home
        home = case[5]
        wp = part.missions[-1].items[-2]
        assert abs(wp.lat - home[0]) < 2e-7 and abs(wp.lon - home[1]) < 2e-7


def test_a_short_rtl_horizon_does_not_sail_home_yet():
    case = _case(200, 100, 10.0)
    part = _replan(case, "rtl", horizon=5)
    assert not part.complete and len(part.path) == 6
    home = case[5]
    wps = [it for it in part.missions[0].items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert all(abs(it.lat - home[0]) > 1e-6 or abs(it.lon - home[1]) > 1e-6 for it in wps)
    assert not any(it.command in END_ITEMS for it in part.missions[0].items)


def test_nothing_left_and_walled_off_cells_are_counted_as_the_whole_replan_counts_them():
    g, free, covered, lon, lat, home = _case(200, 100, 10.0)
    walled = free.copy()
    walled[:, g.width // 2] = False  # everything east of the wall is out of reach
    west = walled.copy()
    west[:, g.width // 2:] = False
    for cov in (covered, covered | west):  # then nothing reachable is left
        case = (g, walled, cov, lon, lat, home)
        full, part = _replan(case), _replan(case, horizon=3)
        assert (part.remaining_cells, part.unreachable_cells) == (full.remaining_cells, full.unreachable_cells)
        assert part.unreachable_cells > 0
    assert part.done and len(part.path) == 0 and part.missions == []


def test_stopping_point_is_the_fix_plus_the_braking_run():
    st = VehicleStatus(lat=47.0, lon=8.0, vn=1.0, ve=-0.5)
    lat, lon = handoff.stopping_point(st)
    dn = math.radians(lat - 47.0) * 6371000.0
    de = math.radians(lon - 8.0) * 6371000.0 * math.cos(math.radians(47.0))
    assert dn == pytest.approx(handoff.BRAKE_S, abs=1e-3) and de == pytest.approx(-0.5 * handoff.BRAKE_S, abs=1e-3)
    assert handoff.stopping_point(VehicleStatus(lat=47.0, lon=8.0)) == (47.0, 8.0)  # no speed reported


@pytest.mark.parametrize("native", [True, False], ids=["c", "numba"])
def test_warm_up_loads_the_kernels_a_replan_needs(native):
    """In a fresh process: on numba, the deadlock escape's kernels and string pulling load in
    warm_up; on the C library there is nothing to load, and numba is not imported at all."""
    if native:
        from tests.native.conftest import require_native
        require_native()
    code = """
import json, sys
from gbnn_mission.replan.remainder import warm_up
if "%s" == "c":
    warm_up((100, 100))
    print(json.dumps(["numba" in sys.modules]))
    raise SystemExit(0)
from gbnn_mission.planner import kernels
from gbnn_mission.path import transit_numba
fns = (kernels.escape_dag, kernels.replay, kernels.escape, transit_numba.pull)
before = [len(f.signatures) for f in fns]
warm_up((100, 100))
print(json.dumps([before, [len(f.signatures) for f in fns]]))
""" % ("c" if native else "numba")
    env = {**os.environ, "GBNN_MISSION_NATIVE": "1" if native else "0"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    if native:
        assert got == [False], "warm_up on the C library imported numba"
        return
    before, after = got
    assert before == [0, 0, 0, 0] and all(n >= 1 for n in after), out.stdout


# -- the service, against the mock ---------------------------------------------------------------

class _Sampler:
    """The mock's mode, true position and stored mission, every 5 ms, until stopped."""

    def __init__(self, mock):
        self.mock, self.rows, self._stop = mock, [], threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            lat, lon, _ = self.mock.position
            self.rows.append((self.mock.mode, lat, lon, [(it.x, it.y) for it in self.mock.mission()[1:]]))
            time.sleep(0.005)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(5)

    def stop_and_resume(self):
        """The last sample in POSHOLD and the first in AUTO after it."""
        modes = [r[0] for r in self.rows]
        held = modes.index(ArduSubMode.POSHOLD)
        auto = next(i for i in range(held, len(modes)) if modes[i] == ArduSubMode.AUTO)
        return self.rows[auto - 1], self.rows[auto]


def _post_ahead(service):
    wait(lambda: service.status()["coverage_rate"] > 0.25, 60, "a quarter covered")
    service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [
        polygon_feature(15, 45, 35, 65, id="boat", buffer_m=2.0)]}), source="api")  # across lanes to come
    # the version counts from the read-back; its record is written after the resume
    return wait(lambda: service.store.load_mission(2), 20, "mission v2's record")


def test_a_part_sailed_while_its_record_is_written_still_counts_as_finished(tmp_path, survey_file, mock):
    # a busy disk: the vehicle sails the whole 9-cell part (about 0.4 s here) before the
    # service has written the part's record and made it current; its REACHED must still count
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S), horizon_moves=8)
    real = service.store.save_mission

    def slow_save(version, record):
        if version >= 2:
            time.sleep(1.5)
        return real(version, record)

    service.store.save_mission = slow_save
    try:
        service.start()
        rec = _post_ahead(service)
        assert rec["complete"] is False and len(rec["path"]) == 9
        assert service.wait_done(60), service.status()
        after = [e for e in events(service, "mission") if e.get("version", 0) > 2]
        assert after and "part complete" in after[0]["message"]
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


@pytest.mark.parametrize("mock", [150.0], indirect=True)  # the part in about 0.1 s of wall time
def test_a_part_that_ends_without_a_reached_taken_ends_on_complete(tmp_path, survey_file, mock, monkeypatch):
    # no REACHED of the 9-cell part counts (as if every fix before one came too far from its
    # waypoint): the part, sailed in about 0.1 s of wall time, ends when ArduSub reports it
    # COMPLETE after it was ACTIVE (a rule that wanted 0.3 s of ACTIVE first hung here). The rest
    # ends in a loiter, which never completes: its REACHED counts
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S), horizon_moves=8)
    real = service.vehicles[0].reached
    monkeypatch.setattr(service.vehicles[0], "reached",
                        lambda seq, st: None if getattr(service.vehicles[0].current, "version", 0) == 2 else real(seq, st))
    try:
        service.start()
        rec = _post_ahead(service)
        assert rec["complete"] is False and len(rec["path"]) == 9
        assert service.wait_done(60), service.status()
        after = [e for e in events(service, "mission") if e.get("version", 0) > 2]
        assert after and "part complete" in after[0]["message"]
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


@pytest.mark.slow
def test_the_replan_starts_in_the_cell_the_vehicle_stopped_in(tmp_path, survey_file, mock, monkeypatch):
    predicted = []
    real = handoff.stopping_point
    monkeypatch.setattr(handoff, "stopping_point", lambda st: predicted.append(real(st)) or predicted[-1])
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S))
    try:
        service.start()
        with _Sampler(mock) as s:
            rec = _post_ahead(service)
            time.sleep(0.2)
        stopped, resumed = s.stop_and_resume()
        stop_cell = service.grid.lonlat_to_cell(stopped[2], stopped[1])
        assert tuple(rec["path"][0]) == stop_cell, "the remainder starts where the vehicle is"
        assert resumed[3] == [(it.x, it.y) for it in service.vehicles[0].current.mission.items[1:]], "only v2 ever runs"
        plat, plon = predicted[0]
        assert rec["timing"]["planned_while_braking"] == (service.grid.lonlat_to_cell(plon, plat) == stop_cell)
        t = rec["timing"]
        assert t["from"] == "obstacle accepted"
        assert 0 < t["hold_s"] <= t["stopped_s"] <= t["upload_s"] <= t["verified_s"] <= t["resumed_s"] < 10
        assert t["hold_s"] <= t["items_s"] <= t["upload_s"]
        if t["planned_while_braking"]:
            assert t["items_s"] <= t["stopped_s"]
    finally:
        service.stop()


@pytest.mark.slow
def test_a_plan_made_while_braking_from_another_cell_is_not_used(tmp_path, survey_file, mock, monkeypatch):
    def elsewhere(st):  # a stop predicted 25 m across the lanes from where the vehicle is
        e, n = vehicle_en(mock)
        lon, lat = offset(n, e + 25 if e < 45 else e - 25)
        return lat, lon
    monkeypatch.setattr(handoff, "stopping_point", elsewhere)
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S))
    try:
        service.start()
        with _Sampler(mock) as s:
            rec = _post_ahead(service)
            time.sleep(0.2)
        stopped, _ = s.stop_and_resume()
        assert rec["timing"]["planned_while_braking"] is False
        assert tuple(rec["path"][0]) == service.grid.lonlat_to_cell(stopped[2], stopped[1])
        assert rec["timing"]["stopped_s"] <= rec["timing"]["items_s"] <= rec["timing"]["upload_s"]
    finally:
        service.stop()


@pytest.mark.slow
def test_a_horizon_part_is_followed_by_the_rest_to_full_coverage(tmp_path, survey_file, mock):
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S), horizon_moves=8)
    try:
        service.start()
        assert service.store.load_mission(1)["complete"] is True  # the first plan goes to the end
        rec = _post_ahead(service)
        landed = len(mock.track())
        assert rec["complete"] is False and len(rec["path"]) == 9
        assert rec["items"][-1]["command"] == mavlink.MAV_CMD_NAV_WAYPOINT
        assert service.wait_done(90), service.status()
        after = [e for e in events(service, "mission") if e.get("version", 0) > 2]
        assert after and "part complete" in after[0]["message"], "the rest is planned at the part's end"
        assert service.status()["coverage_rate"] == 1.0
        grown = local_polygon(15, 45, 35, 65, grow=2.0)
        assert not [p for p in track_en(mock, landed) if grown.contains(Point(p))]
    finally:
        service.stop()
