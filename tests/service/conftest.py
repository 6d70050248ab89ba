"""Fixtures for the service tests: a small survey beside the mock vehicle's home, the mock, and
a service config pointing at both. Everything listens on 127.0.0.1 and is stopped by the test."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import shapely

from gbnn_mission.service.config import ServiceConfig

HOME = (47.397742, 8.545594)  # the mock's default home (lat, lon)
M_LAT = 111_320.0


def offset(north_m: float, east_m: float) -> tuple[float, float]:
    """(lon, lat) of a point north_m / east_m from HOME."""
    lat = HOME[0] + north_m / M_LAT
    lon = HOME[1] + east_m / (M_LAT * math.cos(math.radians(HOME[0])))
    return (lon, lat)


def rect(n0, e0, n1, e1) -> list:
    ring = [offset(n0, e0), offset(n0, e1), offset(n1, e1), offset(n1, e0), offset(n0, e0)]
    return [[list(p) for p in ring]]


def polygon_feature(n0, e0, n1, e1, **props) -> dict:
    return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": rect(n0, e0, n1, e1)}}


def local_en(lat: float, lon: float) -> tuple[float, float]:
    """(east, north) metres from HOME of (lat, lon): the inverse of :func:`offset`."""
    return (lon - HOME[1]) * M_LAT * math.cos(math.radians(HOME[0])), (lat - HOME[0]) * M_LAT


def wait_until(pred, timeout: float, what: str, *, poll_s: float = 0.02):
    """``pred()``'s first truthy value, polled every ``poll_s`` (bounded by ``timeout`` s)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture
def big_survey_file(tmp_path):
    """300 m x 200 m (600 cells at 10 m): room for many obstacles without walling anything off."""
    f = tmp_path / "big.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 195, 295)]}))
    return f


@pytest.fixture
def survey_file(tmp_path):
    """A 100 m x 60 m survey whose south-west corner is 5 m from home."""
    f = tmp_path / "survey.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 55, 95, name="box")]}))
    return f


#: The mock's speed-up in the service tests. The mock steps its physics and streams in 0.1 s of
#: its own clock at any speed-up and slows down when the machine cannot keep up; the service runs
#: on the vehicle's fixes; the ground stations' heartbeats keep pace (``heartbeat_hz``).
SPEEDUP = 50.0
#: The mock's GCS failsafe also waits this much wall time (MockVehicle gcs_silent_wall_s): its 5 s
#: are 100 ms of wall time at 50, and a heartbeat thread starved that long on a busy machine (four
#: test workers on 2 cores) disarmed a vehicle at the end of a test (test_done, once in 5 runs)
GCS_SILENT_WALL_S = 0.5


@pytest.fixture
def mock(request):
    from sitl.mock_vehicle import MockVehicle
    speedup = getattr(request, "param", SPEEDUP)
    v = MockVehicle(speedup=speedup, home=(*HOME, 0.0), gcs_silent_wall_s=GCS_SILENT_WALL_S)
    v.start()
    yield v
    v.stop()


def heartbeat_hz(mock) -> float:
    """One ground-station heartbeat per simulated second: five in the 5 s GCS failsafe."""
    return max(2.0, mock.speedup)


def sim_sleep(mock, seconds: float, *, timeout: float = 30.0) -> None:
    """Wait until ``seconds`` of the mock's own clock have passed (bounded in wall time)."""
    end_sim, end = mock.sim_time + seconds, time.monotonic() + timeout
    while (left := end_sim - mock.sim_time) > 0:
        assert time.monotonic() < end, f"the mock's clock did not advance {seconds} s within {timeout} s"
        # the wall time that is left at the mock's speed-up (its clock never runs faster; a busy
        # machine slows it): one wake-up or a few, not one every 5 ms
        time.sleep(min(max(left / mock.speedup, 0.002), 0.05))


def make_config(tmp_path, survey_file, mock, *, transport: str = "pymavlink", max_items: int = 655,
                speed_m_s: float = 2.0, **service) -> ServiceConfig:
    """``speed_m_s``: the mission's speed (a DO_CHANGE_SPEED item); the mock sails at it."""
    return ServiceConfig.from_dict({
        "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "speed_m_s": speed_m_s, "max_items": max_items},
        "vehicle": {"connect": mock.url, "transport": transport, "timeout_s": 10.0,
                    "heartbeat_hz": heartbeat_hz(mock)},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.2, **service},
    })


def inside_clearance(service, mocks, oid: str, *, tolerance_m: float = 0.05) -> dict[str, int]:
    """Per mock, how many points of its true track lie inside obstacle ``oid`` grown by its
    clearance (deeper than ``tolerance_m``): the legs are checked exactly against it, so none may.
    (The cells the obstacle blocks may be sailed where they are water: the edge stage finishes the
    water around it, issue 23.)"""
    grown = service.obstacles.grown_m(oid).buffer(-tolerance_m)
    out = {}
    for name, m in mocks.items():
        pts = m.track()
        if pts:
            e, n = service.grid.lonlat_to_metres(np.array([p.lon for p in pts]), np.array([p.lat for p in pts]))
            out[name] = int(shapely.contains_xy(grown, e, n).sum())
    return {k: v for k, v in out.items() if v}
