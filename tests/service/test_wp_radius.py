"""mission.acceptance_radius_m: the service sets WPNAV_RADIUS on the vehicle and reads it back
before its first upload (ArduSub ignores a waypoint's param2), and judges "done at the last
waypoint" with the read-back value. Against the mock."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import ParameterError, TransportError
from gbnn_mission.replan.progress import FINISH_MARGIN_M, WPNAV_RADIUS_M
from gbnn_mission.service.runner import Service
from tests.service.test_runner import events


def _config(tmp_path, survey_file, mock, radius):
    from tests.service.conftest import make_config
    cfg = make_config(tmp_path, survey_file, mock)
    return cfg.model_copy(update={"mission": cfg.mission.model_copy(update={"acceptance_radius_m": radius})})


def test_the_radius_is_set_before_the_first_upload_and_used(tmp_path, survey_file, mock):
    service = Service(_config(tmp_path, survey_file, mock, 3.5))
    try:
        service.start()
        ev = events(service, "wp-radius")
        assert ev and ev[0]["message"] == "WPNAV_RADIUS set to 350 cm (3.5 m), read back 350", ev
        kinds = [e["kind"] for e in service.store.events(1000)]
        assert kinds.index("wp-radius") < kinds.index("mission")
        assert mock.params.get("WPNAV_RADIUS") == 350.0 and service.vehicles[0].wp_radius_m == 3.5
        # param2 stays 0: ArduSub would not store it anyway
        assert all(it.param2 == 0 for it in service.vehicles[0].current.mission.items if it.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    finally:
        service.stop()


def test_without_it_the_vehicles_radius_is_left_alone(tmp_path, survey_file, mock):
    service = Service(_config(tmp_path, survey_file, mock, 0.0))
    try:
        service.start()
        assert not events(service, "wp-radius") and mock.params.log == []
        assert service.vehicles[0].wp_radius_m == WPNAV_RADIUS_M and FINISH_MARGIN_M > 0
    finally:
        service.stop()


def test_a_radius_out_of_range_is_refused_at_once(tmp_path, survey_file, mock):
    with pytest.raises(ParameterError, match="mission.acceptance_radius_m 25 m"):
        Service(_config(tmp_path, survey_file, mock, 25.0))
    assert mock.params.log == []


def test_a_failed_read_back_uploads_nothing(tmp_path, survey_file, mock):
    handle = mock.params.handle

    def clamps(link, key, msg):
        if msg.get_type() == "PARAM_SET":
            msg.param_value = 200.0
        handle(link, key, msg)
    mock.params.handle = clamps
    service = Service(_config(tmp_path, survey_file, mock, 1.5))
    try:
        with pytest.raises(TransportError) as e:
            service.start()
        assert e.value.result == "MISMATCH" and "reports 200" in str(e.value)
        assert len(mock.mission()) == 1  # home only
    finally:
        service.stop()
