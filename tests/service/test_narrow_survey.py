"""A narrow survey cut across by an obstacle whose clearance blocks every cell of a row, with a
strip of water at each side of it (the SITL's ``test_obstacle_ahead_handover_keeps_the_clearance``
case): the far side is unreachable by the planner's cells, and with the remainder judged by the
water (``service.replan_by_water``) the edge stage may sail the blocked cells' water. Each replan's
part must still end in a cell the planner reached: a vehicle holding in a partly-water cell
(beyond a lane's end, beside the obstacle) made every navigable cell count as reachable, and the
survey ended done at 0.45 of its cells on the SITL."""

from __future__ import annotations

import json

import pytest

from gbnn_mission.service.runner import Service
from tests.service.conftest import make_config, polygon_feature
from tests.service.test_runner import FAST_M_S, wait


@pytest.fixture
def narrow_file(tmp_path):
    """30 m x 100 m (3 cells across at 10 m) beside home."""
    f = tmp_path / "narrow.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 95, 25)]}))
    return f


@pytest.mark.parametrize("by_water", [False, True], ids=["by-cells", "by-water"])
def test_a_part_ends_in_a_cell_the_planner_reached(tmp_path, narrow_file, mock, by_water):
    service = Service(make_config(tmp_path, narrow_file, mock, speed_m_s=FAST_M_S, replan_by_water=by_water))
    try:
        service.start()
        wait(lambda: service.status()["coverage_rate"] > 0.2, 60, "a fifth covered")
        # 22 m across, grown by 1 m: every cell of its rows is blocked, 3-4 m of water at each side
        service.add_obstacles(json.dumps({"type": "FeatureCollection", "features": [
            polygon_feature(45, -0, 55, 20, id="reef", buffer_m=1.0)]}), source="api")
        assert service.wait_done(90), service.status()
        st = service.status()
        v = service.vehicles[0]
        lat, lon = v.position()
        x, y = service.grid.lonlat_to_cell(lon, lat)
        free = service.free()
        assert 0 <= x < free.shape[1] and 0 <= y < free.shape[0] and free[y, x], (
            f"the vehicle holds at {lat:.7f},{lon:.7f}, cell {(x, y)}: not a navigable cell")
        assert st["reachable_cells"] < st["navigable_cells"], "the far side is unreachable"
        assert st["coverage_rate"] == 1.0, st
    finally:
        service.stop()
