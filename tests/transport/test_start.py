"""confirm_start: a start is confirmed only when the vehicle stays armed in AUTO and sails towards
its first waypoint; a terrain failsafe, a mode change or no progress is a failed start with the
vehicle's reason (against the mock, which trips the terrain failsafe as the SITL does)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport import ArduSubMode
from gbnn_mission.transport.start import confirm_start, first_target
from sitl.mock_vehicle import DEFAULT_HOME
from tests.transport.conftest import survey, vehicle_factory, link_factory, transport  # noqa: F401


def terrain_mission(altitude: float = 10.0) -> Mission:
    lat0, lon0, _ = DEFAULT_HOME
    items = [MissionItem.waypoint(0, lat0, lon0, 0.0, frame=mavlink.MAV_FRAME_GLOBAL)]
    items += [MissionItem.waypoint(i, lat0 + i * 1e-4, lon0, altitude, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
              for i in (1, 2, 3)]
    return Mission.from_items(items, name="terrain")


def test_a_depth_mission_is_confirmed_sailing(vehicle_factory, link_factory):
    v = vehicle_factory()
    link = link_factory(v)
    on = link.upload(survey(8, mixed=False))
    link.start()
    c = confirm_start(link, on, timeout=10)
    assert c.target_seq == 1 and c.closer_m >= 1.0 and c.after_s >= 4.0
    assert link.status().armed and "current item" in c.describe()


def test_the_terrain_failsafe_is_a_failed_start_with_the_vehicles_reason(vehicle_factory, link_factory):
    v = vehicle_factory()
    link = link_factory(v)
    on = link.upload(terrain_mission())
    mark = len(link.statustexts())
    try:
        link.start()
    except TransportError:
        pass  # the mock may disarm before the start's last acknowledgement: confirm_start says why
    with pytest.raises(TransportError, match="Terrain data \\(rangefinder\\) not available") as err:
        confirm_start(link, on, texts_since=mark, timeout=10)
    assert err.value.result == "DISARMED" and err.value.call == "confirm_start"


def test_leaving_auto_is_a_failed_start(vehicle_factory, link_factory):
    v = vehicle_factory()
    link = link_factory(v)
    on = link.upload(survey(8, mixed=False))
    link.start()
    link.set_mode(ArduSubMode.POSHOLD)
    with pytest.raises(TransportError, match="left AUTO for POSHOLD") as err:
        confirm_start(link, on, timeout=10)
    assert err.value.result == "MODE_CHANGED"


def test_no_progress_within_the_timeout_is_a_failed_start(vehicle_factory, link_factory):
    v = vehicle_factory(speedup=1.0)
    link = link_factory(v)
    on = link.upload(survey(8, mixed=False))
    link.start()
    with pytest.raises(TransportError, match="within 0.5 s of wall time") as err:
        confirm_start(link, on, timeout=0.5)  # 4 s of the vehicle's clock cannot pass at speed-up 1
    assert err.value.result == "NO_PROGRESS"


def test_first_target_skips_items_without_a_position():
    m = survey(8, mixed=True)
    speed = MissionItem(seq=1, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
                        param2=1.0)
    m2 = Mission.from_items([m.items[0], speed, *m.items[1:]], name="s")
    assert first_target(m2).seq == 2
    with pytest.raises(TransportError, match="no waypoint"):
        first_target(Mission.from_items([m.items[0], speed], name="none"))


def test_a_link_lost_while_the_start_is_watched_is_no_start(vehicle_factory, link_factory):
    # the vehicle went silent after the start: nothing says it sails, so it is never "started"
    # (the service retries the hand-over; a fleet's others take its share)
    v = vehicle_factory()
    link = link_factory(v, link_timeout_s=0.5)
    on = link.upload(survey(8, mixed=False))
    link.start()
    v.stop()
    with pytest.raises(TransportError, match="link was lost") as err:
        confirm_start(link, on, timeout=10, lost_grace_s=1.0)
    assert err.value.result == "LINK_LOST" and err.value.call == "confirm_start"
