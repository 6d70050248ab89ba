"""ObstacleMap keeps each obstacle as its window of cells and the free mask up to date window by
window: after any sequence of puts, replacements and removals it equals the map rebuilt from
scratch (every obstacle rasterised on the whole grid)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from gbnn_mission.errors import ParameterError
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Obstacle, Survey
from gbnn_mission.replan.obstacle_map import ObstacleMap
from gbnn_mission.replan.obstacles import DynamicObstacle

LAT0, LON0 = 47.3977, 8.5456
M_LAT = 111_320.0
M_LON = M_LAT * math.cos(math.radians(LAT0))


def _ll(e: float, n: float) -> tuple[float, float]:
    return (LON0 + e / M_LON, LAT0 + n / M_LAT)


@pytest.fixture(scope="module")
def grid():
    """A 120 m x 80 m survey with a pier (2 m clearance), 5 m cells."""
    area = Polygon([_ll(0, 0), _ll(120, 0), _ll(120, 80), _ll(0, 80)])
    pier = Obstacle(Polygon([_ll(60, 30), _ll(70, 30), _ll(70, 40), _ll(60, 40)]), 2.0, "pier")
    return grid_survey(Survey(area, (pier,), "box"), cell_size=5.0, lane_angle=0)


def _rebuilt(grid, obstacles: dict) -> np.ndarray:
    free = grid.navigable.copy()
    for o in obstacles.values():
        free &= ~grid.blocked_cells(o.geometry, o.clearance_m)
    return free


ops = st.lists(st.tuples(st.sampled_from(["a", "b", "c", "d"]), st.booleans(),
                         st.floats(-10, 130), st.floats(-10, 90), st.floats(0.5, 15), st.floats(0, 4)),
               min_size=1, max_size=12)


@settings(max_examples=40, deadline=None)
@given(ops)
def test_free_is_the_map_rebuilt_from_scratch(grid, steps):
    om = ObstacleMap(grid)
    ref: dict[str, DynamicObstacle] = {}
    for oid, add, e, n, r, clearance in steps:
        if add:
            o = DynamicObstacle(oid, Point(_ll(e, n)).buffer(r / M_LON), clearance, "api")
            om.put(o)
            ref[oid] = o
        else:
            assert om.remove(oid) == (oid in ref)
            ref.pop(oid, None)
        assert np.array_equal(om.free(), _rebuilt(grid, ref))
        assert sorted(om.blocked) == sorted(ref) and len(om) == len(ref)
        for k, o in ref.items():
            assert np.array_equal(om.blocked[k], grid.blocked_cells(o.geometry, o.clearance_m))
    if ref:
        want = shapely.union_all([k.geometry for k in grid.keepouts] + [
            grid.geometry_to_metres(o.geometry).buffer(o.clearance_m) if o.clearance_m else
            grid.geometry_to_metres(o.geometry) for o in ref.values()])
        assert om.hazards_m().symmetric_difference(want).area < 1e-6


def test_free_is_a_copy_and_a_bad_replacement_changes_nothing(grid):
    om = ObstacleMap(grid)
    om.put(DynamicObstacle("boat", Point(_ll(20, 20)), 3.0, "api"))
    free = om.free()
    free[:] = False
    assert om.free().any(), "a caller's change to free() does not reach the map"
    before = om.free()
    with pytest.raises(ParameterError, match="clearance"):
        om.put(DynamicObstacle("boat", Point(_ll(90, 60)), -1.0, "api"))
    assert np.array_equal(om.free(), before) and "boat" in om.items
    assert not om.blocked["boat"].all() and om.blocked["boat"].any()
