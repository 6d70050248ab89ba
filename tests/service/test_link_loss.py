"""A lost link, reported and recovered (issue 22, part 2), on the mock.

- The vehicle's process is killed mid-survey and started again on the same address: the loss is
  in the status and the event log within 5 s, the service reconnects within 10 s of the
  vehicle's return, reads back what the (new) vehicle holds, and the survey goes on to done.
- The link drops for a moment (a relay cut: a radio, a router or a tether) while the vehicle
  sails on: once heard again, its mode, position and mission are read back first, and a vehicle
  still sailing our mission is left to sail it.
"""

from __future__ import annotations

import json
import socket
import time

import pytest

from gbnn_mission.service.runner import Service
from tests.relay import Relay
from tests.service.conftest import GCS_SILENT_WALL_S, HOME, make_config, polygon_feature, wait_until

pytestmark = pytest.mark.slow




def _kinds(service) -> list[str]:
    return [e["kind"] for e in service.store.events(1000)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mock(port: int, speedup: float):
    from sitl.mock_vehicle import MockVehicle
    return MockVehicle(f"tcp://127.0.0.1:{port}", speedup=speedup, home=(*HOME, 0.0),
                       gcs_silent_wall_s=GCS_SILENT_WALL_S).start()


@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_a_vehicle_that_goes_away_is_reported_and_the_survey_goes_on_when_it_is_back(tmp_path, survey_file,
                                                                                   transport):
    port = _free_port()
    mock = _mock(port, 20.0)
    service = Service(make_config(tmp_path, survey_file, mock, transport=transport, speed_m_s=5.0))
    second = None
    try:
        service.start()
        wait_until(lambda: service.status()["coverage_rate"] > 0.3, 60, "a third covered")
        mock.stop()  # the vehicle's process is gone
        t_gone = time.monotonic()
        wait_until(lambda: service.status()["state"] == "link-lost", 5.0, "the loss reported in the status")
        lost_after = time.monotonic() - t_gone
        st = service.status()
        assert "link lost" in st["last_error"] and st["link"]["lost"] is True, st
        assert "link-lost" in _kinds(service)
        covered = st["covered_cells"]
        time.sleep(1.0)
        assert service.status()["state"] == "link-lost"  # and stays so: no false "holding"
        second = _mock(port, 20.0)  # back on the same address (a new process: disarmed, no mission)
        t_back = time.monotonic()
        wait_until(lambda: service.status()["state"] not in ("link-lost",), 10.0, "the reconnect")
        back_after = time.monotonic() - t_back
        kinds = _kinds(service)
        assert "link-restored" in kinds and "link-resync" in kinds, kinds
        resync = [e for e in service.store.events(1000) if e["kind"] == "link-resync"][-1]
        assert resync["mission_ours"] is False, resync  # a new vehicle holds no mission of ours
        assert service.wait_done(90), service.status()
        st = service.status()
        assert st["coverage_rate"] == 1.0 and st["covered_cells"] >= covered
        assert st["link"]["reconnects"] >= 1
        print(f"loss reported after {lost_after:.2f} s, reconnected {back_after:.2f} s after the vehicle's return")
    finally:
        service.stop()
        mock.stop()
        if second is not None:
            second.stop()


@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_a_short_drop_leaves_a_vehicle_sailing_our_mission(tmp_path, survey_file, transport):
    from sitl.mock_vehicle import MockVehicle
    # at speed-up 1 the vehicle's GCS failsafe (5 s) outlasts the drop: it sails on meanwhile
    mock = MockVehicle(speedup=1.0, home=(*HOME, 0.0)).start()
    host, port = mock.url.removeprefix("tcpout://").rsplit(":", 1)
    with Relay((host, int(port))) as relay:
        cfg = make_config(tmp_path, survey_file, mock, transport=transport, speed_m_s=2.0)
        cfg = cfg.model_copy(update={"vehicle": cfg.vehicle.model_copy(update={
            "connect": relay.url, "link_timeout_s": 1.0})})
        service = Service(cfg)
        try:
            service.start()
            wait_until(lambda: service.state == "running" and (service.vehicles[0].link.status().speed_m_s or 0) > 1.5, 30,
                  "under way")
            version = service.vehicles[0].current.version
            relay.cut()
            wait_until(lambda: service.status()["state"] == "link-lost", 3.0, "the loss reported")
            relay.mend()
            wait_until(lambda: service.status()["state"] == "running", 10.0, "the link back")
            assert mock.armed and mock.mode == 3, "the vehicle sailed on in AUTO"
            kinds = _kinds(service)
            assert kinds.index("link-lost") < kinds.index("link-restored") < kinds.index("link-resync")
            resync = [e for e in service.store.events(1000) if e["kind"] == "link-resync"][-1]
            assert resync["mission_ours"] is True and resync["armed"] is True, resync
            assert service.vehicles[0].current.version == version, "kept, not replanned"
            # and the service still manages it: an obstacle ahead is handled as before
            service.add_obstacles(json.dumps(polygon_feature(0, 40, 50, 45, id="wall", buffer_m=1.0)), source="api")
            wait_until(lambda: service.vehicles[0].current.version > version, 20, "a replan after the drop")
        finally:
            service.stop()
            mock.stop()
