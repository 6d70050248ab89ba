"""A replan's remainder is the water not yet swept by the vehicle's own track (issue 23): an
obstacle posted mid-survey replans the rest, and at the end the vehicle's true track, grown by half
the lane spacing, sweeps the navigable water (the survey minus the obstacle grown by its clearance)
to its edges, the lanes it left mid-way included (``service.replan_by_water``, the default)."""

from __future__ import annotations

import json

import numpy as np

from gbnn_mission.path.swath import swept_share, water_m
from gbnn_mission.service.runner import Service
from tests.service.conftest import make_config, polygon_feature
from tests.service.test_runner import FAST_M_S, events, wait


def _share(service, mock) -> float:
    grid = service.grid
    pts = np.array([(p.lon, p.lat) for p in mock.track()])
    e, n = grid.lonlat_to_metres(pts[:, 0], pts[:, 1])
    return swept_share(np.column_stack([e, n]), water_m(grid, hazards=service._hazards()), grid.cell_size)


def test_after_an_obstacle_replan_the_vehicles_track_sweeps_the_water_to_its_edges(tmp_path, survey_file, mock):
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=FAST_M_S))
    try:
        service.start()
        wait(lambda: service.status()["coverage_rate"] > 0.3, 60, "a third covered")
        service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [
            polygon_feature(15, 45, 35, 65, id="boat", buffer_m=2.0)]}), source="api")
        wait(lambda: any(e.get("version", 0) >= 2 for e in events(service, "mission")), 15, "mission v2")
        assert service.wait_done(90), service.status()
        share = _share(service, mock)
        print(f"swept share of the vehicle's own track: {share:.4f}")
        assert share >= 0.99, f"the vehicle's track swept {share:.4f} of the water"
    finally:
        service.stop()
