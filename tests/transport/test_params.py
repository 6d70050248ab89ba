"""Parameters over both transports (against the mock, which answers as ArduSub was measured to),
and the waypoint acceptance radius (WPNAV_RADIUS) built on them."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import ParameterError, TransportError
from gbnn_mission.transport.base import MissionTransport, ParamReading, RawFailure, param_matches
from gbnn_mission.transport.params import check_acceptance_radius, read_acceptance_radius, set_acceptance_radius

REAL32, INT16 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT16


def test_set_param_is_read_back_separately(vehicle, link_factory):
    link = link_factory(vehicle)
    assert link.get_param("WPNAV_RADIUS") == ParamReading("WPNAV_RADIUS", 200.0, REAL32)
    got = link.set_param("WPNAV_RADIUS", 150.4)
    assert got.name == "WPNAV_RADIUS" and got.type == REAL32
    assert got.value == 150.39999389648438  # stored as a float32, as ArduSub does
    assert vehicle.params.get("WPNAV_RADIUS") == got.value
    log = vehicle.params.log
    # the read-back is its own PARAM_REQUEST_READ, after the PARAM_SET (not the SET's echo)
    assert ("PARAM_SET", "WPNAV_RADIUS") in log
    assert ("PARAM_REQUEST_READ", "WPNAV_RADIUS") in log[log.index(("PARAM_SET", "WPNAV_RADIUS")) + 1:]


def test_set_acceptance_radius_reports_what_the_vehicle_holds(vehicle, link_factory):
    link = link_factory(vehicle)
    r = set_acceptance_radius(link, 1.5)
    assert r.describe() == "WPNAV_RADIUS set to 150 cm (1.5 m), read back 150"
    assert r.metres == 1.5 and vehicle.params.wp_radius_m() == 1.5
    assert read_acceptance_radius(link).read_back == 150.0


def test_an_unknown_parameter_times_out_with_the_call_named(vehicle, link_factory, transport):
    # ArduSub sends nothing for a name it lacks: the only answer is a bounded timeout
    # short tries: each is waited out in full (MAVSDK makes 6 of mavsdk_timeout)
    link = link_factory(vehicle, **({"item_timeout": 0.2, "item_retries": 1} if transport == "pymavlink"
                                    else {"mavsdk_timeout": 0.1}))
    t0 = time.monotonic()
    with pytest.raises(TransportError) as e:
        link.get_param("NO_SUCH_PARAM")
    assert e.value.result == "TIMEOUT" and e.value.call == "get_param(NO_SUCH_PARAM)"
    assert "NO_SUCH_PARAM" in str(e.value)
    assert time.monotonic() - t0 < 15


@pytest.mark.parametrize("metres, cm", [(0.05, 5), (1.5, 150), (1.504, 150), (10.0, 1000)])
def test_the_radius_is_whole_centimetres_in_ardupilots_range(metres, cm):
    assert check_acceptance_radius(metres) == cm


@pytest.mark.parametrize("metres", [0.0, 0.04, 10.01, -1.0, math.nan, math.inf])
def test_a_radius_out_of_range_is_refused_before_anything_is_sent(metres, vehicle, link_factory):
    link = link_factory(vehicle)
    with pytest.raises(ParameterError, match="0.05 to 10 m" if math.isfinite(metres) else "give a number"):
        set_acceptance_radius(link, metres)
    assert not [m for m in vehicle.params.log if m[0] == "PARAM_SET"]
    assert vehicle.params.get("WPNAV_RADIUS") == 200.0


@pytest.mark.parametrize("sent, got, ok", [
    (150.0, ParamReading("X", 150.0, REAL32), True),
    (150.4, ParamReading("X", 150.39999389648438, REAL32), True),
    (150.0, ParamReading("X", 150.01, REAL32), False),
    (0.3, ParamReading("X", 0.30000001192092896, REAL32), True),
    (5.0, ParamReading("X", 5.0, INT16), True),
    (5.0, ParamReading("X", 6.0, INT16), False),
])
def test_param_matches_by_type(sent, got, ok):
    assert param_matches(sent, got) is ok


class _Stubborn(MissionTransport):
    """A vehicle that keeps its own value (or answers nothing) whatever is set: only the shared
    set/read-back logic runs."""
    name = "stub"

    def __init__(self, value: float | None):
        super().__init__()
        self.value = value

    def _param_get(self, name):
        if self.value is None:
            raise RawFailure("TIMEOUT", "no PARAM_VALUE")
        return ParamReading(name, self.value, REAL32)

    def _param_set(self, name, value):
        pass

    _send_mission = _fetch_mission = _clear_mission = _send_partial = _send_command_long = None
    _send_heartbeat = _close_link = None


_Stubborn.__abstractmethods__ = frozenset()


def test_a_read_back_that_differs_is_a_mismatch_naming_what_the_vehicle_holds():
    with pytest.raises(TransportError) as e:
        set_acceptance_radius(_Stubborn(200.0), 1.5)
    assert e.value.result == "MISMATCH" and e.value.call == "set_param(WPNAV_RADIUS)"
    assert "reports 200" in str(e.value) and "now holds 200" in str(e.value)


def test_no_radius_parameter_at_all_is_one_clear_error():
    with pytest.raises(TransportError) as e:
        set_acceptance_radius(_Stubborn(None), 1.5)
    assert e.value.call == "set_acceptance_radius" and e.value.result == "TIMEOUT"
    assert "WPNAV_RADIUS: TIMEOUT" in str(e.value) and "WPNAV_RADIUS_M: TIMEOUT" in str(e.value)
    assert "nothing was changed" in str(e.value)
