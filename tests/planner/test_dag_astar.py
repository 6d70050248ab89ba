"""The C engine's deep DAG searches (kernels.c gbnn_dag_search: breadth first, then A* past
ASTAR_DEPTH layers, with the distance to the blocks holding an uncovered cell as its bound) give
the breadth-first search's DAG: the same cells at the same depths as the numba kernel's
(planner/kernels.py escape_dag), and leave the scratch arrays as they found them."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.planner import ckernels, kernels
from gbnn_mission.planner.landscape import COVERED, OBSTACLE, UNCOVERED
from tests.native.conftest import require_native


@pytest.fixture(autouse=True)
def _native():
    require_native()


def _scratch(n):
    return np.full(n, -1, dtype=np.int32), np.empty(n, dtype=np.int32), np.zeros(n, dtype=np.uint8)


def _same_dag(state, x, y):
    n = state.size
    sc, sn = _scratch(n), _scratch(n)
    dag, dy0, dx0, depth, cells, reach = ckernels.escape_dag(state, x, y, *sc)
    ndag, ny0, nx0, ndepth, ncells = kernels.escape_dag(state, x, y, *sn)
    assert (cells, depth) == (ncells, ndepth)
    if cells:
        assert (dy0, dx0) == (ny0, nx0) and np.array_equal(dag, ndag)
        assert np.array_equal(reach, ckernels.dag_reach(dag, dy0, dx0))
    assert np.all(sc[0] == -1) and np.all(sc[2] == 0)  # the scratch as it came
    return depth


def _state(h, w, rng, obstacles, pockets, covered_free=True):
    """A covered map with ``obstacles`` random rectangles and ``pockets`` small uncovered patches."""
    state = np.full((h, w), COVERED if covered_free else UNCOVERED, dtype=np.uint8)
    for _ in range(obstacles):
        y, x = rng.integers(0, h), rng.integers(0, w)
        state[y:y + rng.integers(1, 30), x:x + rng.integers(1, 6)] = OBSTACLE
    for _ in range(pockets):
        y, x = rng.integers(0, h), rng.integers(0, w)
        patch = state[y:y + rng.integers(1, 4), x:x + rng.integers(1, 4)]
        patch[patch != OBSTACLE] = UNCOVERED
    return state


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(50, 170), st.integers(50, 170), st.integers(0, 60), st.integers(0, 6),
       st.integers(0, 2**32 - 1))
def test_deep_searches_find_the_breadth_first_dag(h, w, obstacles, pockets, seed):
    rng = np.random.default_rng(seed)
    state = _state(h, w, rng, obstacles, pockets)
    free = np.argwhere(state == COVERED)
    if len(free) == 0:
        return
    for y, x in free[rng.choice(len(free), min(3, len(free)), replace=False)]:
        _same_dag(state, int(x), int(y))


def test_searches_deeper_than_the_switch_in_open_water_and_around_walls():
    rng = np.random.default_rng(5)
    deep = []
    for h, w, walls in ((301, 157, 0), (240, 333, 40), (97, 411, 12)):
        state = _state(h, w, rng, walls, 0)
        state[h - 1, w - 1] = UNCOVERED if state[h - 1, w - 1] != OBSTACLE else state[h - 1, w - 1]
        state[rng.integers(0, h), w - 3] = UNCOVERED
        state[0, 0] = COVERED
        deep.append(_same_dag(state, 0, 0))
        # a start between two targets at nearly the same distance, and none reachable
        state2 = state.copy()
        state2[:, w // 2] = OBSTACLE
        deep.append(_same_dag(state2, 0, 0))
    assert max(deep) > 100  # well past the switch to A*
    closed = np.full((120, 90), COVERED, dtype=np.uint8)
    closed[60, :] = OBSTACLE
    closed[100, 50] = UNCOVERED
    assert _same_dag(closed, 3, 3) == 0   # no uncovered cell on its side: no DAG
