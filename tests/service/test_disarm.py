"""A vehicle that disarms by itself mid-survey (issue 22): reported for what it is, never taken
for the end of a mission part, and armed again only after its GCS failsafe (the service's own
link's fault); any other disarm (the operator, a leak) waits until someone arms it."""

from __future__ import annotations

import time

import pytest

from gbnn_mission.service.runner import Service
from gbnn_mission.transport import connect
from tests.service.conftest import heartbeat_hz, make_config, wait_until

pytestmark = pytest.mark.slow




def _events(service, kind=None):
    return [e for e in service.store.events(2000) if kind is None or e["kind"] == kind]


def _part_completions_after(service, t: float) -> list:
    return [e for e in _events(service, "mission") if e["t"] >= t and "mission part complete" in e["message"]]


def test_a_gcs_failsafe_is_reported_then_the_vehicle_is_armed_again_and_the_survey_goes_on(tmp_path, survey_file,
                                                                                          mock):
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=5.0))
    try:
        service.start()
        wait_until(lambda: service.status()["coverage_rate"] > 0.2 and mock.armed, 60, "a fifth covered")
        beat = service.vehicles[0].link._send_heartbeat
        service.vehicles[0].link._send_heartbeat = lambda: None  # our heartbeats stop: the vehicle's failsafe fires
        t0 = time.time()
        try:
            wait_until(lambda: not mock.armed, 10, "the GCS failsafe's disarm")
        finally:
            service.vehicles[0].link._send_heartbeat = beat
        ev = wait_until(lambda: _events(service, "vehicle-disarmed"), 5, "the disarm reported")[-1]
        assert "GCS failsafe" in ev["message"] and "armed again" in ev["message"], ev
        assert any("GCS Failsafe" in t for t in ev["texts"]), ev
        assert not _part_completions_after(service, t0), "the disarm's REACHED burst is no part's end"
        assert service.wait_done(90), service.status()
        assert service.status()["coverage_rate"] == 1.0
        assert [e for e in _events(service, "mission") if e["t"] >= ev["t"]], "resumed with a new mission"
    finally:
        service.stop()


def test_any_other_disarm_waits_until_someone_arms_the_vehicle(tmp_path, survey_file, mock):
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=5.0))
    try:
        service.start()
        wait_until(lambda: service.status()["coverage_rate"] > 0.2 and mock.armed, 60, "a fifth covered")
        t0 = time.time()
        with mock._lock:
            mock._disarm("Leak Detected")
        ev = wait_until(lambda: _events(service, "vehicle-disarmed"), 5, "the disarm reported")[-1]
        assert "Leak Detected" in ev["message"] and "waits until someone arms it" in ev["message"], ev
        time.sleep(1.5)  # 75 s of the vehicle's clock: never armed again unasked
        assert not mock.armed and service.status()["state"] == "disarmed"
        assert "Leak Detected" in service.status()["last_error"]
        assert not _part_completions_after(service, t0)
        # the operator (another ground station) arms it: the survey resumes from where it is
        with connect(mock.url, "pymavlink", heartbeat_hz=heartbeat_hz(mock), component_id=190) as qgc:
            qgc.arm()
            wait_until(lambda: service.status()["state"] == "running", 20, "the survey resumed")
        assert service.wait_done(90), service.status()
    finally:
        service.stop()
