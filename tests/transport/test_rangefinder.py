"""check_rangefinder against the mock: each way an altitude mission would fail is refused in one
line before anything is uploaded. (Configured and reporting: tests/sitl/test_ardusub_seabed.py,
on the real SITL's rangefinder.)"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.cli import main
from gbnn_mission.errors import TransportError
from gbnn_mission.export.waypoints import render_waypoints
from gbnn_mission.transport.rangefinder import Rangefinder, check_rangefinder, terrain_altitudes
from sitl.params import _Param
from tests.transport.conftest import link_factory, transport, vehicle_factory  # noqa: F401
from tests.transport.test_start import terrain_mission

F = mavlink


def with_rangefinder(v, *, type_=1, orient=25, max_m=30.0, cm=False):
    """Give the mock's parameter table ArduSub's rangefinder parameters (the mock streams no
    DISTANCE_SENSOR: it has no seabed)."""
    t = v.params._table
    t["RNGFND1_TYPE"] = _Param(float(type_), F.MAV_PARAM_TYPE_INT8)
    t["RNGFND1_ORIENT"] = _Param(float(orient), F.MAV_PARAM_TYPE_INT8)
    t["RNGFND1_MIN_CM" if cm else "RNGFND1_MIN"] = _Param(20.0 if cm else 0.2, F.MAV_PARAM_TYPE_REAL32)
    if cm:
        t["RNGFND1_MAX_CM"] = _Param(max_m * 100, F.MAV_PARAM_TYPE_INT16)
    else:
        t["RNGFND1_MAX"] = _Param(max_m, F.MAV_PARAM_TYPE_REAL32)


@pytest.mark.parametrize("setup, alt, result, match", [
    (None, 10, "NO_RANGEFINDER", "has no RNGFND1_TYPE parameter"),
    (dict(type_=0), 10, "NO_RANGEFINDER", "has RNGFND1_TYPE 0"),
    (dict(orient=0), 10, "NOT_DOWNWARD", "RNGFND1_ORIENT is 0, the seabed needs 25"),
    (dict(max_m=30.0), 35, "OUT_OF_RANGE", "altitude 35 m above the seabed is outside the rangefinder's range, 0.2-30 m (RNGFND1_MAX 30)"),
    (dict(max_m=7.0, cm=True), 10, "OUT_OF_RANGE", "0.2-7 m (RNGFND1_MAX_CM 700)"),
    (dict(max_m=30.0), 10, "NOT_REPORTING", "sent no DISTANCE_SENSOR or RANGEFINDER message in 0.5 s"),
])
def test_refusals(vehicle_factory, link_factory, setup, alt, result, match):
    v = vehicle_factory()
    if setup is not None:
        with_rangefinder(v, **setup)
    link = link_factory(v)
    with pytest.raises(TransportError, match=match.replace("(", r"\(").replace(")", r"\)")) as err:
        check_rangefinder(link, altitudes_m=[alt], timeout=0.5)
    assert err.value.result == result


def test_terrain_altitudes_and_describe():
    assert terrain_altitudes(terrain_mission(7.5)) == [7.5, 7.5, 7.5]
    r = Rangefinder(1, 0.2, 30.0, "RNGFND1_MAX", 49.8)
    assert not r.in_range and "out of range" in r.describe()
    assert Rangefinder(1, 0.2, 30.0, "RNGFND1_MAX", 10.0).in_range


def test_upload_refuses_an_altitude_mission_without_a_rangefinder(vehicle_factory, tmp_path, capsys):
    v = vehicle_factory()
    with_rangefinder(v, type_=0)
    f = tmp_path / "alt.waypoints"
    f.write_text(render_waypoints(terrain_mission()))
    assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--start"]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "needs a downward rangefinder" in err and "RNGFND1_TYPE 0" in err and "nothing was uploaded" in err, err
    assert "started" not in out and len(v.mission()) == 1 and not v.armed
