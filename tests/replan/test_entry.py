"""replan/entry.py: where a vehicle enters the grid for a division."""

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.launch import launch_entry
from gbnn_mission.geo.survey import Survey
from gbnn_mission.replan.entry import start_cell
from gbnn_mission.replan.remainder import NoClearLeg
from tests.conftest import EXAMPLES


@pytest.fixture(scope="module")
def grid():
    return grid_survey(Survey.from_file(EXAMPLES / "harbour.survey.geojson"), cell_size=5)


def _latlon(grid, e, n):
    lon, lat = grid.metres_to_lonlat(e, n)
    return float(lat), float(lon)


def _middle(grid):
    ys, xs = np.nonzero(grid.navigable)
    k = len(xs) // 2
    return int(xs[k]), int(ys[k])


def test_a_vehicle_on_a_free_cell_enters_by_it(grid):
    x, y = _middle(grid)
    lon, lat = grid.cell_to_lonlat(np.array([[x, y]]))[0]
    assert start_cell(grid, grid.navigable, None, lat, lon, max_transit_m=1000.0, name="v1") == (x, y)


def test_a_vehicle_at_its_dock_enters_by_its_transit(grid):
    b = grid.area_m.bounds
    lat, lon = _latlon(grid, b[0] - 20.0, (b[1] + b[3]) / 2)
    got = start_cell(grid, grid.navigable, None, lat, lon, max_transit_m=1000.0, name="v1")
    assert got == launch_entry(grid, lat, lon, free=grid.navigable, max_transit_m=1000.0).cell


def test_a_vehicle_inside_a_clearance_leaves_by_a_clear_leg_or_holds(grid):
    x, y = _middle(grid)
    e, n = grid.cell_to_metres(np.array([[x, y]]))[0]
    s = grid.cell_size
    inside = Point(e, n).buffer(0.6 * s)  # the clearance the vehicle is in
    wall = shapely.box(e + 1.5 * s, n - 3 * s, e + 2 * s, n + 3 * s)  # and another beside it
    free = grid.navigable.copy()
    free[y, x] = False
    lat, lon = _latlon(grid, e, n)
    cell = start_cell(grid, free, inside.union(wall), lat, lon, max_transit_m=1000.0, name="v1")
    assert free[cell[1], cell[0]]
    assert not wall.intersects(LineString([(e, n), grid.cell_to_metres(np.array([cell]))[0]]))
    # inside a ring of obstacles, the cells within it blocked: every leg out crosses the ring
    ring = Point(e, n).buffer(3 * s).difference(Point(e, n).buffer(2 * s))
    with pytest.raises(NoClearLeg, match="vehicle v1"):
        start_cell(grid, free & ~_cells_within(grid, 3 * s, e, n), inside.union(ring), lat, lon,
                   max_transit_m=1000.0, name="v1")



def _cells_within(grid, r, e, n):
    """The cells whose centres are within ``r`` of (e, n)."""
    ys, xs = np.nonzero(np.ones(grid.navigable.shape, bool))
    c = grid.cell_to_metres(np.column_stack([xs, ys]))
    out = np.zeros(grid.navigable.shape, bool)
    out[ys, xs] = np.hypot(c[:, 0] - e, c[:, 1] - n) <= r
    return out
