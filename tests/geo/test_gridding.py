"""Gridding: navigable cells, lane frame, transforms, and the refusals."""

import math

import numpy as np
import pytest
import shapely
from pyproj import Transformer
from shapely.geometry import Point, Polygon, box

from gbnn_mission.errors import GeometryError, ParameterError
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Obstacle, Survey
from tests.conftest import EXAMPLES


def rect_survey(w_m=200.0, h_m=80.0, lon0=8.55, lat0=47.3, epsg=32632, obstacles=()):
    """A w x h metre rectangle (east x north) built in UTM and returned in lon/lat."""
    to_m = Transformer.from_crs(4326, epsg, always_xy=True)
    to_ll = Transformer.from_crs(epsg, 4326, always_xy=True)
    e, n = to_m.transform(lon0, lat0)
    ring = [to_ll.transform(e + x, n + y) for x, y in [(0, 0), (w_m, 0), (w_m, h_m), (0, h_m)]]
    obs = tuple(Obstacle(shapely.transform(g, lambda c: np.column_stack(
        to_ll.transform(c[:, 0] + e, c[:, 1] + n))), clear, f"o{i}") for i, (g, clear) in enumerate(obstacles))
    return Survey(Polygon(ring), obs, "rect")


@pytest.fixture(scope="module")
def harbour_grid():
    s = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                         obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    return grid_survey(s, cell_size=5)


def test_every_navigable_cell_obeys_the_rule(harbour_grid):
    g = harbour_grid
    assert g.epsg == 32755  # Hobart: southern hemisphere zone
    ys, xs = np.nonzero(g.navigable)
    centres = g.cell_to_metres(np.column_stack([xs, ys]))
    assert shapely.contains_xy(g.area_m, centres[:, 0], centres[:, 1]).all()
    s = g.cell_size
    squares = [g.frame.geometry_from_grid(box(x * s, y * s, (x + 1) * s, (y + 1) * s))
               for x, y in zip(xs, ys)]
    keep = g.keepout_union_m()
    assert not any(keep.intersects(q) for q in squares)
    # and the cells left out near an obstacle really touch it (nothing dropped for no reason)
    fy, fx = np.nonzero(~g.navigable)
    fc = g.cell_to_metres(np.column_stack([fx, fy]))
    inside = shapely.contains_xy(g.area_m.buffer(-1.0), fc[:, 0], fc[:, 1])
    for x, y in zip(fx[inside], fy[inside]):
        q = g.frame.geometry_from_grid(box(x * s, y * s, (x + 1) * s, (y + 1) * s))
        assert keep.intersects(q) or not g.area_m.buffer(-0.05).covers(q.centroid), (x, y)


def test_lanes_run_along_y_on_the_long_axis():
    g = grid_survey(rect_survey(200, 80), cell_size=4)
    assert g.lane_angle_deg == pytest.approx(90.0, abs=0.5)  # lanes east-west
    assert g.height == 50 and g.width == 20                   # y along the 200 m side
    g0 = grid_survey(rect_survey(200, 80), cell_size=4, lane_angle=0)
    assert (g0.width, g0.height) == (50, 20)
    assert g.navigable.sum() == 50 * 20


def test_transforms_round_trip(harbour_grid):
    g = harbour_grid
    cells = np.array([[0, 0], [3, 7], [g.width - 1, g.height - 1]])
    ll = g.cell_to_lonlat(cells)
    back = [g.lonlat_to_cell(lon, lat) for lon, lat in ll]
    assert back == [tuple(c) for c in cells.tolist()]
    e, n = g.lonlat_to_metres(ll[:, 0], ll[:, 1])
    assert np.allclose(np.column_stack([e, n]), g.cell_to_metres(cells), atol=1e-6)


def test_blocked_cells_for_a_new_obstacle(harbour_grid):
    g = harbour_grid
    lon, lat = g.cell_to_lonlat([[10, 20]])[0]
    mask = g.blocked_cells(Point(lon, lat), 6.0)
    ys, xs = np.nonzero(mask)
    assert (10, 20) in set(zip(xs.tolist(), ys.tolist()))
    assert 9 <= mask.sum() <= 25  # a 6 m circle on 5 m cells touches a 3x3 to 5x5 block
    with pytest.raises(ParameterError):
        g.blocked_cells(Point(lon, lat), -1)


@pytest.mark.parametrize("size", [0, -4, math.nan, math.inf])
def test_bad_cell_size(size):
    with pytest.raises(ParameterError, match="--cell-size"):
        grid_survey(rect_survey(), cell_size=size)


def test_too_many_cells_is_refused_with_a_suggestion():
    with pytest.raises(ParameterError, match=r"1000 x 2500 grid \(2,500,000 cells\).*use --cell-size 0.13 or larger"):
        grid_survey(rect_survey(200, 80), cell_size=0.08, max_cells=1_000_000)


def test_empty_after_obstacles():
    big = (box(-10, -10, 210, 90), 0.0)
    with pytest.raises(GeometryError, match="empty once the obstacles are grown"):
        grid_survey(rect_survey(obstacles=[big]), cell_size=4)
    with pytest.raises(GeometryError, match="no cell of 100 m fits"):
        grid_survey(rect_survey(obstacles=[(Point(50, 40), 5.0), (Point(150, 40), 5.0)]),
                    cell_size=100, lane_angle=0)


def test_bad_lane_angle():
    with pytest.raises(ParameterError, match="--lane-angle 'north'"):
        grid_survey(rect_survey(), cell_size=4, lane_angle="north")
    assert grid_survey(rect_survey(), cell_size=4, lane_angle="30").lane_angle_deg == 30.0
