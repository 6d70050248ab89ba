"""Line of sight and string pulling (gbnn_mission/path/transit.py)."""

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.grid.moves import geodesic_path
from gbnn_mission.path.transit import in_sight, pull_path


def test_in_sight_open_water_and_a_blocking_cell():
    free = np.ones((5, 7), bool)
    assert in_sight(free, 0, 0, 6, 4)
    free[2, 3] = False  # the centre of the straight leg (0,0)->(6,4) passes through (3, 2)
    assert not in_sight(free, 0, 0, 6, 4)
    assert in_sight(free, 0, 0, 6, 0) and in_sight(free, 0, 4, 6, 4)


def test_a_leg_through_a_corner_touches_the_cells_there():
    free = np.ones((4, 4), bool)
    free[1, 0] = False  # the leg (0,0)->(1,1) passes the corner shared with (0,1) and (1,0)
    assert not in_sight(free, 0, 0, 1, 1)
    assert not in_sight(free, 0, 0, 2, 2)
    assert in_sight(free, 1, 1, 3, 3)


def test_off_the_map_is_not_in_sight():
    free = np.ones((3, 3), bool)
    assert not in_sight(free, 0, 0, 3, 0)


def _touched(a, b, blocked_squares) -> bool:
    leg = shapely.LineString([(a[0] + 0.5, a[1] + 0.5), (b[0] + 0.5, b[1] + 0.5)])
    return bool(blocked_squares is not None and leg.intersects(blocked_squares))


@st.composite
def fields(draw):
    w, h = draw(st.integers(4, 30)), draw(st.integers(4, 30))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    free = rng.random((h, w)) >= draw(st.floats(0.0, 0.4))
    cells = np.argwhere(free)
    if len(cells) < 2:
        free[:] = True
        cells = np.argwhere(free)
    i, j = draw(st.integers(0, len(cells) - 1)), draw(st.integers(0, len(cells) - 1))
    return free, (int(cells[i][1]), int(cells[i][0])), (int(cells[j][1]), int(cells[j][0]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fields())
def test_pulled_transits_never_cut_an_obstacle_or_leave_the_map(case):
    """A random obstacle field, a shortest 8-neighbour path between two random cells: every pulled
    leg stays clear of every blocked square (closed squares, exact geometry) and of the map edge."""
    free, a, b = case
    target = np.zeros_like(free)
    target[b[1], b[0]] = True
    path = geodesic_path(free, a, target)
    if path is None or len(path) < 2:
        return
    cells = np.array(path)
    keep = pull_path(free, cells)
    assert keep[0] == 0 and keep[-1] == len(cells) - 1 and np.all(np.diff(keep) > 0)
    ys, xs = np.nonzero(~free)
    blocked = shapely.union_all(shapely.box(xs, ys, xs + 1, ys + 1)) if len(xs) else None
    h, w = free.shape
    inside = shapely.box(0, 0, w, h)
    length = 0.0
    for p, q in zip(cells[keep[:-1]], cells[keep[1:]]):
        assert not _touched(p, q, blocked), (p, q)
        assert inside.covers(shapely.LineString([p + 0.5, q + 0.5]))
        length += float(np.hypot(*(q - p)))
    assert length <= float(np.hypot(*np.diff(cells, axis=0).T).sum()) + 1e-9  # never longer


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 25), st.integers(3, 25), st.floats(0.0, 0.4))
def test_the_c_and_numba_engines_agree(seed, w, h, density):
    from tests.native.conftest import require_native
    require_native()
    rng = np.random.default_rng(seed)
    free = rng.random((h, w)) >= density
    for _ in range(30):
        ax, bx = rng.integers(-1, w + 1, 2)
        ay, by = rng.integers(-1, h + 1, 2)
        assert in_sight(free, ax, ay, bx, by, engine="c") == in_sight(free, ax, ay, bx, by, engine="numba")
    cells = np.argwhere(free)[:, ::-1]
    if len(cells) >= 3:
        path = cells[rng.permutation(len(cells))[:12]]
        assert np.array_equal(pull_path(free, path, engine="c"), pull_path(free, path, engine="numba"))
