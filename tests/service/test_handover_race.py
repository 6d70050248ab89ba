"""A second obstacle posted while the first one's hand-over is under way (issue 22, part 1).

On the mock at speed-up 1, as an operator would see it: obstacle A is posted on the far
remainder, and while A's hand-over runs (brake, stop, upload, resume) obstacle B is posted 6 m
ahead of the vehicle with a 2 m buffer. The vehicle must never come within B's buffer. Before the
fix the brake for B was skipped whenever the 1 Hz HEARTBEAT still said POSHOLD just after the
resume to AUTO, and the vehicle sailed through B (0.09 m from its centre).

Twenty races in all, ten per transport, B posted at times spread over the hand-over (from the
moment A is accepted to 2.5 s later), each race on a fresh stretch of the survey.
"""

from __future__ import annotations

import json
import math
import time

import pytest
from shapely.geometry import Point

from gbnn_mission.path.route import route_clear
from gbnn_mission.service.runner import Service
from tests.service.conftest import local_en, make_config, offset, wait_until

pytestmark = pytest.mark.slow

RACES = 10
#: B's distance ahead of the vehicle and its buffer (the issue's figures)
AHEAD_M, BUFFER_M = 6.0, 2.0




def _point_feature(e: float, n: float, **props) -> dict:
    lon, lat = offset(n, e)
    return {"type": "Feature", "properties": props, "geometry": {"type": "Point", "coordinates": [lon, lat]}}




def _far_cell_of_the_remainder(service) -> tuple[float, float]:
    """(east, north) of a cell of the current mission's path far ahead of the vehicle."""
    c = service.vehicles[0].current
    lonlat = service.grid.cell_to_lonlat(c.path)
    st = service.vehicles[0].link.status()
    here = local_en(st.lat, st.lon)
    far = max(range(len(lonlat)), key=lambda k: math.dist(here, local_en(lonlat[k][1], lonlat[k][0])))
    return local_en(lonlat[far][1], lonlat[far][0])


def _ahead_in_water(service, mock) -> bool:
    """B's point, AHEAD_M ahead of the vehicle, lies in the survey clear of its edge by B's buffer:
    the vehicle is on a lane, not on a lane end or pass running out to the survey's edge
    (docs/swath.md), where the point ahead would be outside it."""
    st = service.vehicles[0].link.status()
    heading = math.atan2(st.ve, st.vn)
    lat, lon, _ = mock.position
    e, n = service.grid.lonlat_to_metres(lon, lat)
    ahead = Point(float(e) + AHEAD_M * math.sin(heading), float(n) + AHEAD_M * math.cos(heading))
    return service.grid.area_m.buffer(-BUFFER_M - 1.0).covers(ahead)


def _planned_with(service, oid: str) -> bool:
    """True if every leg of the mission being sailed avoids the obstacles known now, ``oid`` among them."""
    return oid in service.obstacles.blocked and route_clear(service.vehicles[0].current.path, service.free())






def _races(tmp_path, survey_file, mock, transport):
    cfg = make_config(tmp_path, survey_file, mock, transport=transport, speed_m_s=1.0, sonar=False)
    service = Service(cfg)
    try:
        service.start()
        for race in range(RACES):
            # the vehicle under way in AUTO, on a lane (not turning), as at any moment of a survey
            wait_until(lambda: service.state == "running" and (service.vehicles[0].link.status().speed_m_s or 0) > 0.8
                  and _ahead_in_water(service, mock), 30, f"race {race}: the vehicle sailing at speed on a lane")
            st = service.vehicles[0].link.status()
            heading = math.atan2(st.ve, st.vn)
            a_e, a_n = _far_cell_of_the_remainder(service)
            version = service.vehicles[0].current.version
            service.add_obstacles(json.dumps(_point_feature(a_e, a_n, id=f"a{race}", buffer_m=1.0)), source="api")
            # B at a moment of A's hand-over: from at once to 2.5 s later (upload and resume included)
            time.sleep(2.5 * race / max(1, RACES - 1))
            lat, lon, _ = mock.position
            e, n = local_en(lat, lon)
            b = Point(e + AHEAD_M * math.sin(heading), n + AHEAD_M * math.cos(heading))
            since = len(mock.track())
            service.add_obstacles(json.dumps(_point_feature(b.x, b.y, id=f"b{race}", buffer_m=BUFFER_M)),
                                  source="api")
            # both changes handled: a mission planned with B is sailed (or the survey is done)
            wait_until(lambda: service.state == "done" or (
                service.vehicles[0].current.version > version and service.state == "running"
                and _planned_with(service, f"b{race}")), 30, f"race {race}: a mission planned with B")
            time.sleep(3.0)  # and sailed a while: the old mission would have reached B by now
            closest = min((b.distance(Point(local_en(p.lat, p.lon))) for p in mock.track()[since:]), default=AHEAD_M)
            assert closest > BUFFER_M, (f"race {race} ({transport}): the vehicle came {closest:.2f} m from B's "
                                        f"centre (buffer {BUFFER_M} m); events: "
                                        f"{[e['message'] for e in service.store.events(12)]}")
            if service.state == "done":
                break
    finally:
        service.stop()


# one class per transport: pytest-xdist's loadscope hands each class to its own worker, so the two
# minute-long runs (speed-up 1) overlap instead of following each other
@pytest.mark.parametrize("mock", [1.0], indirect=True)  # real time: the 1 Hz HEARTBEAT of the issue
class TestPymavlink:
    def test_an_obstacle_posted_during_a_hand_over_is_never_sailed_through(self, tmp_path, big_survey_file, mock):
        _races(tmp_path, big_survey_file, mock, "pymavlink")


@pytest.mark.parametrize("mock", [1.0], indirect=True)
class TestMavsdk:
    def test_an_obstacle_posted_during_a_hand_over_is_never_sailed_through(self, tmp_path, big_survey_file, mock):
        _races(tmp_path, big_survey_file, mock, "mavsdk")
