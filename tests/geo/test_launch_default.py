"""geo/launch.py default_launch: the first navigable cell in lane order, as plan_survey's launch
point when none is given."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import GeometryError
from gbnn_mission.geo.launch import default_launch
from tests.geo.test_launch import grid, rect


def _lane_order_first(nav):
    xs, ys = np.nonzero(nav.T)   # x-major: first lane, lowest cell
    return int(xs[0]), int(ys[0])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.01, 1.0))
def test_the_first_cell_of_the_first_lane(seed, density):
    from gbnn_mission.geo.survey import Obstacle
    g = grid(Obstacle(rect(30, 20, 60, 70), clearance_m=0.0, label="rock"))
    nav = g.navigable & (np.random.default_rng(seed).random(g.navigable.shape) < density)
    if not nav.any():
        nav[-1, -1] = True
    cell, (lat, lon) = default_launch(replace(g, navigable=nav))
    assert cell == _lane_order_first(nav)
    want_lon, want_lat = g.cell_to_lonlat([cell])[0]
    assert (lat, lon) == (float(want_lat), float(want_lon)) and type(lat) is float


def test_no_navigable_cell_is_refused():
    g = grid()
    with pytest.raises(GeometryError, match="no navigable cell"):
        default_launch(replace(g, navigable=np.zeros_like(g.navigable)))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0, 180), st.sampled_from([0.7, 2.0, 5.0]), st.floats(0.0, 1.0),
       st.sampled_from([1, 7, 512]))
def test_nearest_first_is_the_stable_sort_of_every_cell(seed, angle, cell, density, batch):
    """The windowed search lists the cells in the order of a stable sort of every cell's
    distance (the code it replaced), from points inside, outside and far from the survey."""
    from gbnn_mission.geo.gridding import grid_survey
    from gbnn_mission.geo.launch import _nearest_first
    from tests.geo.test_launch import survey
    g = grid_survey(survey(), cell_size=cell, lane_angle=angle)
    rng = np.random.default_rng(seed)
    mask = g.navigable & (rng.random(g.navigable.shape) < density)
    ys, xs = np.nonzero(mask)
    cells = np.column_stack([xs, ys])
    minx, miny, maxx, maxy = g.area_m.bounds
    for e, n in ((rng.uniform(minx, maxx), rng.uniform(miny, maxy)), (minx - rng.uniform(0, 300), maxy),
                 tuple(g.cell_to_metres(cells[:1])[0]) if len(cells) else (minx, miny)):
        centres = g.cell_to_metres(cells)
        want = np.argsort(np.hypot(centres[:, 0] - e, centres[:, 1] - n), kind="stable")
        got = list(_nearest_first(g, mask, e, n, batch))
        assert all(0 < len(c) <= batch for c, _ in got)
        flat = np.concatenate([c for c, _ in got]) if got else np.zeros((0, 2), int)
        assert np.array_equal(flat, cells[want])
        if got:
            assert np.array_equal(np.concatenate([m for _, m in got]), centres[want])
