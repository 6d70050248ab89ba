"""replan/progress.py: a mission part's end, and its legs checked in metres against new obstacles."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Point

from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.replan.progress import Part, complete_here, legs_clear, reached_end
from gbnn_mission.transport import ArduSubMode
from gbnn_mission.transport.base import VehicleStatus

LAT0, LON0 = 47.0, 8.0
M = 111_320.0


class _Grid:
    """lonlat_to_metres of an equirectangular frame at (LAT0, LON0)."""

    def lonlat_to_metres(self, lon, lat):
        return (np.asarray(lon) - LON0) * M * math.cos(math.radians(LAT0)), (np.asarray(lat) - LAT0) * M


def _ll(e, n):
    return LAT0 + n / M, LON0 + e / (M * math.cos(math.radians(LAT0)))


def _mission(points_en):
    items = [MissionItem.waypoint(0, LAT0, LON0, 0.0, frame=0)]
    items += [MissionItem.waypoint(k + 1, *_ll(e, n), -2.0) for k, (e, n) in enumerate(points_en)]
    return Mission.from_items(items)


def test_an_obstacle_on_a_pass_off_the_cell_centres_is_seen_by_the_legs():
    # a lane, then a pass along the edge 4 m beside it: an obstacle posted on the pass touches
    # no cell centre of the route, only the mission's own legs
    mission = _mission([(5, 0), (5, 50), (1, 50), (1, 0)])
    on_pass = Point(1, 25).buffer(1.0)
    assert not legs_clear(mission, _Grid(), on_pass)
    assert legs_clear(mission, _Grid(), Point(20, 25).buffer(1.0))
    # legs already sailed do not count: from item 4 (the pass's last leg) on, from where it is
    assert legs_clear(mission, _Grid(), Point(5, 25).buffer(1.0), here=_ll(1, 10), from_seq=4)
    assert legs_clear(mission, _Grid(), Point(5, 25).buffer(1.0).difference(Point(5, 25).buffer(2.0)))  # empty


def test_the_end_of_a_part_needs_an_armed_vehicle_at_its_last_waypoint():
    mission = _mission([(0, 0), (0, 30)])
    lat, lon = _ll(0, 30)
    part = Part(1, mission, np.zeros((0, 2)), 0.0, last_wp=(2, lat, lon))
    at = VehicleStatus(armed=True, mode=ArduSubMode.AUTO, lat=lat, lon=lon, mission_state=3)
    assert reached_end(part, 2, at, 4.0) == (True, 0.0)
    far = at.with_fields({"lat": _ll(0, 10)[0]})
    assert reached_end(part, 2, far, 4.0)[0] is False
    disarmed = at.with_fields({"armed": False})
    assert reached_end(part, 2, disarmed, 4.0)[0] is False  # a failsafe's burst of REACHEDs
    assert reached_end(part, 1, at, 4.0) == (False, None)
    assert complete_here(part, at, 0.0, 4.0) and not complete_here(part, disarmed, 0.0, 4.0)
    assert not complete_here(part, far, 10.0, 4.0) and complete_here(part, far, 12.5, 4.0)  # 2 s away


def test_a_part_is_done_at_its_end_or_complete_there_after_an_active_since_its_read_back():
    from gbnn_mission.replan.progress import part_done
    mission = _mission([(0, 0), (0, 30)])
    lat, lon = _ll(0, 30)
    complete = VehicleStatus(armed=True, mode=ArduSubMode.AUTO, lat=lat, lon=lon, mission_state=5)
    part = Part(1, mission, np.zeros((0, 2)), 10.0, last_wp=(2, lat, lon))
    # a COMPLETE the vehicle still held from before the read-back (at 10 s) is not this part's
    assert not part_done(part, complete, 11.0, 4.0, active_at=None)
    assert not part_done(part, complete, 11.0, 4.0, active_at=9.0)
    assert part_done(part, complete, 11.0, 4.0, active_at=10.5) and part.seen_active
    sailing = complete.with_fields({"mission_state": 3})
    assert not part_done(part, sailing, 11.0, 4.0, active_at=10.5)
    part.finished = True  # its last waypoint reached while sailing
    assert part_done(part, sailing, 11.0, 4.0, active_at=None)
