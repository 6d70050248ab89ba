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
