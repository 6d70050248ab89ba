""""Done" on a real vehicle: a part is finished when the vehicle reaches its last survey waypoint
while sailing (MISSION_ITEM_REACHED of that seq, armed, AUTO, mission active, its last fix near
the waypoint), whatever end item follows. A NAV_LOITER_UNLIM end never completes on ArduSub
(spec/ardusub.md), so waiting for MISSION_STATE_COMPLETE would wait forever. Against the mock."""

from __future__ import annotations

import json
import signal
import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from gbnn_mission.transport.base import VehicleStatus
from tests.service.conftest import heartbeat_hz, make_config, polygon_feature
from tests.service.test_runner import FAST_M_S, events, wait

pytestmark = pytest.mark.slow


@pytest.fixture
def small_survey(tmp_path):
    """A 40 m x 20 m box beside home: 4 x 2 cells of 10 m, a short mission."""
    f = tmp_path / "small.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 35, 15)]}))
    return f


def config(tmp_path, survey, mock, end, **kw):
    cfg = make_config(tmp_path, survey, mock, speed_m_s=FAST_M_S, **kw)
    return cfg.model_copy(update={"mission": cfg.mission.model_copy(update={"end": end})})


@pytest.mark.parametrize("end", ["loiter", "surface", "rtl"])
def test_done_after_the_last_survey_waypoint_whatever_the_end(tmp_path, small_survey, mock, end):
    service = Service(config(tmp_path, small_survey, mock, end))
    try:
        service.start()
        last_wp = service.vehicles[0].current.last_wp[0]
        items = service.vehicles[0].current.mission.items
        assert items[-1].command == {"loiter": mavlink.MAV_CMD_NAV_LOITER_UNLIM, "surface": mavlink.MAV_CMD_NAV_LAND,
                                     "rtl": mavlink.MAV_CMD_NAV_LAND}[end]
        if end == "rtl":  # the way home is waypoints after the last survey waypoint, then LAND at home
            assert items[last_wp + 1].command == mavlink.MAV_CMD_NAV_WAYPOINT and last_wp + 2 < len(items)
        else:
            assert last_wp == len(items) - 2
        assert service.wait_done(60), service.status()
        st = service.status()
        assert st["coverage_rate"] == 1.0
        assert last_wp in mock.reached
        # the end item is left to run: the service did not hold the vehicle
        assert mock.mode == ArduSubMode.AUTO and mock.armed
        if end == "loiter":
            assert mock.mission_state == mavlink.MISSION_STATE_ACTIVE, "the loiter never completes"
            assert mock.current_seq == last_wp + 1
        if end == "rtl":  # done at the last survey waypoint: the way home was left to run
            assert mock.current_seq > last_wp
    finally:
        service.stop()


def test_serve_exit_when_done_exits_with_a_loiter_end(tmp_path, small_survey, mock, capsys):
    """``serve --exit-when-done`` returns at done (run in this process: what is tested is the
    command's loop and its report, not a process; test_restart kills a real one)."""
    toml = tmp_path / "service.toml"
    toml.write_text(f"""
[survey]
file = "{small_survey}"
cell_size_m = 10.0
lane_angle = 0.0
[mission]
depth_m = 2.0
speed_m_s = {FAST_M_S}
end = "loiter"
[vehicle]
connect = "{mock.url}"
transport = "pymavlink"
heartbeat_hz = {heartbeat_hz(mock)}
[service]
state_dir = "{tmp_path / 'state'}"
port = 0
""")
    from gbnn_mission.cli import main
    sigterm = signal.getsignal(signal.SIGTERM)  # serve sets its own: put pytest's back
    try:
        code = main(["serve", "--config", str(toml), "--exit-when-done"])
    finally:
        signal.signal(signal.SIGTERM, sigterm)
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "gbnn-mission serve: done, coverage 100.0%" in out, out
    done = [json.loads(line) for line in (tmp_path / "state" / "events.jsonl").read_text().splitlines()
            if '"done"' in line]
    assert done and done[0]["message"].startswith("mission part complete"), done
    items = json.loads((tmp_path / "state" / "missions" / "v1.json").read_text())["items"]
    assert items[-1]["command"] == mavlink.MAV_CMD_NAV_LOITER_UNLIM
    assert len(items) - 2 in mock.reached, "the last survey waypoint was reached"


def test_a_disarmed_burst_of_reached_is_not_done(tmp_path, survey_file, mock):
    """Disarmed in AUTO, ArduSub reports every remaining item REACHED at once, far from them: the
    last survey waypoint's REACHED then must not count."""
    service = Service(config(tmp_path, survey_file, mock, "loiter"))
    try:
        service.start()
        last_wp = service.vehicles[0].current.last_wp[0]
        wait(lambda: mock.current_seq >= 3, 30, "the vehicle under way")
        service.vehicles[0].link.disarm()
        wait(lambda: last_wp in mock.reached, 10, "the burst of REACHED")
        time.sleep(0.5)  # several control-loop ticks
        assert not service.vehicles[0].current.finished
        assert service.state != "done"
        assert not events(service, "done")
    finally:
        service.stop()


@pytest.mark.parametrize("change, finished", [
    ({}, True),
    ({"armed": False}, False),
    ({"mode": ArduSubMode.POSHOLD}, False),
    ({"mission_state": mavlink.MISSION_STATE_NOT_STARTED}, False),
    ({"lat_offset_m": 6.0}, False),
    ({"lat_offset_m": 3.0}, True),  # within WPNAV_RADIUS plus one fix of travel
    ({"seq_offset": -1}, False),
])
def test_what_counts_as_reaching_the_last_waypoint(tmp_path, survey_file, mock, change, finished):
    service = Service(config(tmp_path, survey_file, mock, "loiter"))
    try:
        service.start()
        c = service.vehicles[0].current
        seq, lat, lon = c.last_wp
        change = dict(change)
        lat += change.pop("lat_offset_m", 0.0) / 111_320.0
        seq += change.pop("seq_offset", 0)
        st = replace(VehicleStatus(armed=True, mode=ArduSubMode.AUTO, lat=lat, lon=lon,
                                   mission_state=mavlink.MISSION_STATE_ACTIVE), **change)
        service.vehicles[0].reached(seq, st)
        assert c.finished is finished
    finally:
        service.stop()
