"""A flood of obstacles while the vehicle sails (issue 22): 2,000 posted in bursts, 5% of them
inside the survey, half of those 6-15 m ahead of the vehicle (what an operator watching it
posts), on the mock at speed-up 1. The vehicle never sails into one: from the moment an
obstacle is accepted (the vehicle then farther than its braking distance from the obstacle's
clearance), the vehicle's true track never enters that clearance. Before the fix a brake was
skipped on a stale POSHOLD after a resume, and the vehicle sailed on through."""

from __future__ import annotations

import json
import math
import random
import time

import pytest
from shapely.geometry import Point

from gbnn_mission.service.runner import Service
from tests.service.conftest import local_en, make_config, offset

pytestmark = pytest.mark.slow

TOTAL, BURST, INSIDE_SHARE = 2000, 50, 0.05
#: how far the vehicle may go on after an obstacle is accepted: its braking (0.8 m from 1 m/s on
#: the SITL) and the stop, plus the distance sailed while the service takes the change (m)
REACT_M = 3.0








@pytest.mark.parametrize("mock", [1.0], indirect=True)
def test_a_flood_of_obstacles_is_never_sailed_into(tmp_path, big_survey_file, mock):
    rng = random.Random(22)
    service = Service(make_config(tmp_path, big_survey_file, mock, speed_m_s=1.0, sonar=False, max_obstacles=TOTAL + 10))
    posted = []  # (obstacle centre (e, n), buffer, track index when accepted, vehicle distance then)
    try:
        service.start()
        time.sleep(1.0)
        for b in range(TOTAL // BURST):
            feats = []
            lat, lon, _ = mock.position
            ve, vn = mock.nav.vel[0], mock.nav.vel[1]
            speed = math.hypot(ve, vn)
            for k in range(BURST):
                inside = rng.random() < INSIDE_SHARE
                if inside and speed > 0.3 and rng.random() < 0.5:  # ahead of the vehicle
                    e0, n0 = local_en(lat, lon)
                    d = rng.uniform(6.0, 15.0)
                    e, n = e0 + d * ve / speed, n0 + d * vn / speed
                elif inside:
                    e, n = rng.uniform(0, 290), rng.uniform(0, 190)
                else:
                    e, n = rng.uniform(400, 4000) * rng.choice((-1, 1)), rng.uniform(400, 4000)
                buf = rng.uniform(1.0, 3.0)
                lon, lat = offset(n, e)
                feats.append(({"type": "Feature", "properties": {"id": f"o{b}-{k}", "buffer_m": buf},
                               "geometry": {"type": "Point", "coordinates": [lon, lat]}}, inside, (e, n), buf))
            service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [f for f, *_ in feats]}),
                                  source="api")
            i = len(mock.track())
            lat, lon, _ = mock.position
            here = Point(local_en(lat, lon))
            posted += [(c, buf, i, here.distance(Point(c)) - buf) for _, inside, c, buf in feats if inside]
            time.sleep(rng.uniform(0.1, 1.5))
            if service.state == "done":
                break
        time.sleep(5.0)  # the last bursts handled and sailed on
        track = [Point(local_en(p.lat, p.lon)) for p in mock.track()]
        hits = []
        for c, buf, i, away in posted:
            if away <= REACT_M:
                continue  # posted on top of the vehicle: no vehicle can stop short of it
            o = Point(c)
            closest = min((o.distance(p) for p in track[i:]), default=math.inf)
            if closest < buf:
                hits.append((c, buf, away, closest))
        kinds = [e["kind"] for e in service.store.events(5000)]
        assert not hits, (f"{len(hits)} of {len(posted)} obstacles inside the survey were sailed into "
                          f"(centre, buffer, distance when posted, closest): {hits[:5]}; "
                          f"errors: {[e['message'] for e in service.store.events(5000) if e['kind'] in ('handoff-failed', 'error')][:3]}")
        assert len(posted) > 50 and "mission" in kinds
        assert mock.armed or service.state == "done"
    finally:
        service.stop()
