"""Fixtures: a mock ArduSub on a free 127.0.0.1 port, always stopped, and a transport to it."""

from __future__ import annotations

import contextlib
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport import TRANSPORTS, connect
from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle

SPEEDUP = 10.0
#: Short, bounded waits: the mock re-requests every 0.1 s wall at speed-up 10.
FAST = {"mavsdk": dict(mavsdk_timeout=0.5, command_timeout=0.5, readback_timeout=5.0, heartbeat_hz=10,
                       connect_timeout=5.0),
        "pymavlink": dict(item_timeout=0.3, command_timeout=0.5, readback_timeout=5.0, heartbeat_hz=10,
                          connect_timeout=5.0)}


@pytest.fixture
def vehicle_factory():
    """``make(**kwargs)`` starts a MockVehicle (speed-up 10 unless given); all are stopped after."""
    started = []

    def make(**kwargs):
        kwargs.setdefault("speedup", SPEEDUP)
        # the GCS failsafe's 5 s are 100 ms of wall time at 50x: it waits 0.5 s of wall time too
        # (a heartbeat thread starved on a busy machine; tests/service/conftest.py)
        kwargs.setdefault("gcs_silent_wall_s", 0.5)
        v = MockVehicle(**kwargs).start()
        started.append(v)
        return v

    yield make
    for v in started:
        v.stop()


@pytest.fixture
def vehicle(vehicle_factory):
    return vehicle_factory()


@pytest.fixture(params=TRANSPORTS)
def transport(request):
    return request.param


@pytest.fixture
def link_factory(transport):
    """``open(vehicle, **options)`` connects ``transport`` with short timeouts; closed after."""
    with contextlib.ExitStack() as stack:
        def open_(vehicle, **options):
            opts = {**FAST[transport], **options}
            return stack.enter_context(connect(vehicle.url, transport, **opts))
        yield open_


def survey(n: int, *, z: float = -2.0, spacing_deg: float = 5e-5, mixed: bool = True, name: str = "survey") -> Mission:
    """Home + n-1 items in a grid; ``mixed`` adds the frames and fields ArduSub rewrites on read-back."""
    lat0, lon0, _ = DEFAULT_HOME
    items = [MissionItem.waypoint(0, lat0, lon0, 0.0, frame=mavlink.MAV_FRAME_GLOBAL)]
    for i in range(1, n):
        lat, lon = lat0 + (i % 10) * spacing_deg, lon0 + (i // 10) * spacing_deg
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if i % 2 else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        it = MissionItem.waypoint(i, lat, lon, z - 0.0037 * (i % 3), frame=frame, acceptance_radius=1.5)
        if mixed and i % 7 == 3:
            it = MissionItem(seq=i, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
                             param1=1.0, param2=1.5, param3=-1.0)
        elif mixed and i % 5 == 4:
            it = MissionItem(**{**it.__dict__, "param4": math.nan})
        items.append(it)
    return Mission.from_items(items, name=name)
