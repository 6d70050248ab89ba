"""serve confirms the start (issue 25): the vehicle must stay armed in AUTO and sail towards its
first waypoint; a vehicle that disarms at once (ArduSub's terrain failsafe) stops ``serve`` with
the vehicle's own words, never "started"."""

from __future__ import annotations

import threading
import time

import pytest

from gbnn_mission.errors import TransportError
from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from tests.service.conftest import make_config

pytestmark = pytest.mark.slow


def test_a_start_the_vehicle_does_not_keep_stops_serve_with_its_reason(tmp_path, survey_file, mock):
    stop = threading.Event()

    def failsafe():  # as ArduSub does with a terrain-frame waypoint and the seabed out of range
        while not stop.is_set():
            with mock._lock:
                if mock.armed and mock.mode == ArduSubMode.AUTO:
                    mock._text("Terrain data (rangefinder) not available")
                    mock._disarm("Terrain failsafe recovery timeout!")
                    return
            time.sleep(0.002)

    t = threading.Thread(target=failsafe, daemon=True)
    t.start()
    service = Service(make_config(tmp_path, survey_file, mock))
    try:
        with pytest.raises(TransportError) as e:
            service.start()
        assert e.value.result == "DISARMED" and "did not start" in str(e.value)
        assert "Terrain" in str(e.value), str(e.value)
        kinds = [ev["kind"] for ev in service.store.events(100)]
        assert "start-failed" in kinds and "start-confirmed" not in kinds
        assert service.state == "failed"
    finally:
        stop.set()
        t.join(2)
        service.stop()


def test_a_start_the_vehicle_keeps_is_confirmed(tmp_path, survey_file, mock):
    service = Service(make_config(tmp_path, survey_file, mock))
    try:
        service.start()
        (ev,) = [e for e in service.store.events(100) if e["kind"] == "start-confirmed"]
        assert "armed, mode AUTO" in ev["message"]
        assert service.wait_done(90)
    finally:
        service.stop()
