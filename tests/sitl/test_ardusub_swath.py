"""The swept water flown on the real ArduSub SITL through ``serve`` (marked ``sitl``, issue 23): the
vehicle's own GLOBAL_POSITION_INT track, grown by half the lane spacing, sweeps at least 0.99 of a
small survey's navigable water (the survey minus its obstacle grown by its clearance)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gbnn_mission.path.swath import swept_share, water_m
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from tests.sitl.conftest import HEARTBEAT_HZ, box_geojson, ll, ne, sim_wait, sitl_tier, wait_for

pytestmark = [*sitl_tier, pytest.mark.timeout(900)]

CELL = 5.0


def test_the_vehicles_own_track_sweeps_the_water_to_the_edges(tmp_path, vehicle, open_link):
    """50 x 60 m at 5 m lanes with a 6 x 8 m rock (2 m clearance) in it, from where the vehicle is."""
    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    n, e = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)
    survey = box_geojson(tmp_path / "small.geojson", n - 3, e - 3, n + 57, e + 47)
    ring = [ll(n + 25, e + 20), ll(n + 25, e + 26), ll(n + 33, e + 26), ll(n + 33, e + 20), ll(n + 25, e + 20)]
    rock = tmp_path / "rock.geojson"
    rock.write_text(json.dumps({"type": "Feature", "properties": {"name": "rock", "buffer_m": 2},
                                "geometry": {"type": "Polygon", "coordinates": [[[lo, la] for la, lo in ring]]}}))
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey), "obstacles": [str(rock)], "cell_size_m": CELL, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "end": "loiter"},
        "vehicle": {"connect": vehicle.url, "transport": "pymavlink", "timeout_s": 30.0, "heartbeat_hz": HEARTBEAT_HZ},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.5},
    })
    service = Service(cfg)
    try:
        t0 = rec.now
        service.start()
        grid = service.grid
        water = water_m(grid)
        planned = [(it.lon, it.lat) for it in service.vehicles[0].current.mission.items[1:] if it.has_position]
        pe, pn = grid.lonlat_to_metres(*np.asarray(planned).T)
        assert service.wait_done(sim_wait(2000)), service.status()
        wait_for(lambda: rec.now > rec.fixes[-1].t - 1, 5, "the last fixes")
        fixes = rec.track(since=t0)
        lon = np.array([f.lon for f in fixes])
        lat = np.array([f.lat for f in fixes])
        fe, fn = grid.lonlat_to_metres(lon, lat)
        flown = swept_share(np.column_stack([fe, fn]), water, CELL)
        plan = swept_share(np.column_stack([pe, pn]), water, CELL)
        print(f"swept share: planned {plan:.4f}, the vehicle's own track {flown:.4f} ({len(fixes)} fixes, "
              f"{service.status().get('coverage_rate')} of the cells)")
        assert plan >= 0.99
        assert flown >= 0.99, f"the vehicle swept {flown:.4f} of the water (the plan {plan:.4f})"
    finally:
        service.stop()
