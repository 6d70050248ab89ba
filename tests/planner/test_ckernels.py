"""The fast mode on the C library (planner/ckernels.py, gbnn_mission/native/kernels.c) makes the
numba kernels' moves, with the same activities to the last bit; numba's make the faithful mode's
(tests/planner/test_fast.py)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import plan
from gbnn_mission.planner.fast import FastGBNNPlanner
from tests.conftest import bundled_grid_maps, shared_grid_maps
from tests.native.conftest import require_native
from tests.planner.test_fast import PARAMS, _drive, _scripts, assert_same_plan, random_maps


@pytest.fixture(autouse=True)
def _native():
    require_native()


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("path", shared_grid_maps() + bundled_grid_maps(), ids=lambda p: p.name)
def test_same_plan_as_numba_on_every_map(path, sweep):
    g = GridMap.from_file(path)
    c, nb = plan(g, sweep=sweep, engine="c"), plan(g, sweep=sweep, engine="numba")
    assert_same_plan(c, nb)
    assert c.params["engine"] == "c" and nb.params["engine"] == "numba"


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
def test_replayed_landscapes_are_numbas_bit_for_bit(sweep):
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    pc = FastGBNNPlanner(g, sweep=sweep, engine="c")
    pn = FastGBNNPlanner(g, sweep=sweep, engine="numba")
    pc.run(), pn.run()
    for step in (0, 1, 57, 400, pc.n_moves):
        assert np.array_equal(pc.landscape_at(step), pn.landscape_at(step)), step
    for cell in ((0, 0), (12, 17), (29, 29)):
        assert pc.activity_at(cell) == pn.activity_at(cell)


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("script", _scripts())
def test_dynamic_changes_give_numbas_plan(script, sweep):
    free = np.ones((16, 16), dtype=bool)
    free[3, 3] = False
    free[12:14, 2:12] = False
    grid = GridMap(free, start=(0, 15))
    a = _drive(FastGBNNPlanner(grid, sweep=sweep, engine="c"), script)
    b = _drive(FastGBNNPlanner(grid, sweep=sweep, engine="numba"), script)
    assert_same_plan(a, b)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps(), st.booleans(), st.sampled_from(PARAMS), st.sampled_from(["paper", "lanes"]))
def test_random_maps_and_parameters_give_numbas_plan(grid, templates, params, sweep):
    # PARAMS includes radius 2: the window update's general loop, not only the 8-neighbour one
    a = plan(grid, params=params, use_templates=templates, sweep=sweep, engine="c")
    b = plan(grid, params=params, use_templates=templates, sweep=sweep, engine="numba")
    assert_same_plan(a, b)


def test_capped_windows_that_follow_the_vehicle_give_numbas_plan():
    rng = np.random.default_rng(11)
    free = np.ones((90, 90), dtype=bool)
    for _ in range(25):
        x, y = rng.integers(0, 90, 2)
        a, b = rng.integers(2, 15, 2)
        free[y:y + b, x:x + a] = False
    free[0, 0] = True
    g = GridMap(free, start=(0, 0))
    a = FastGBNNPlanner(g, budget=0, engine="c").run()
    b = FastGBNNPlanner(g, budget=0, engine="numba").run()
    assert_same_plan(a, b)
    assert max(d.steps for d in a.deadlocks) > 64 // 3  # some escape replayed a new window


def test_flat_landscape_corridor_gives_numbas_geodesic_escape():
    n = 420
    free = np.ones((3, n), dtype=bool)
    free[1, 1:n - 1] = False
    cov = np.ones_like(free)
    cov[0, 0] = False
    g = GridMap(free, start=(n - 1, 2))
    a, b = plan(g, covered=cov, engine="c"), plan(g, covered=cov, engine="numba")
    assert_same_plan(a, b)
    assert a.deadlocks[0].kind == "geodesic"


def test_helper_threads_give_the_same_plan_and_activities():
    from gbnn_mission.planner import ckernels
    rng = np.random.default_rng(3)
    free = np.ones((160, 160), dtype=bool)
    for _ in range(30):
        x, y = rng.integers(0, 160, 2)
        a, b = rng.integers(4, 30, 2)
        free[y:y + b, x:x + a] = False
    free[0, 0] = True
    g = GridMap(free, start=(0, 0))
    was = ckernels.set_threads(1)
    try:
        alone = FastGBNNPlanner(g, engine="c")
        a = alone.run()
        assert ckernels.set_threads(3) == 3
        shared = FastGBNNPlanner(g, engine="c")
        b = shared.run()
        # some escapes replayed windows big enough to be shared (kernels.c GBNN_PARALLEL_CELLS)
        assert max(d.steps for d in a.deadlocks) >= 20
        assert np.array_equal(alone.landscape_at(a.total_steps // 2), shared.landscape_at(a.total_steps // 2))
    finally:
        ckernels.set_threads(was)
    assert_same_plan(a, b)


def test_a_bad_thread_count_is_refused_with_the_variable_named(monkeypatch):
    from gbnn_mission.errors import ParameterError
    from gbnn_mission.planner import ckernels
    for bad in ("two", "0"):
        monkeypatch.setenv("GBNN_MISSION_THREADS", bad)
        with pytest.raises(ParameterError, match="GBNN_MISSION_THREADS"):
            ckernels.threads_wanted()
    monkeypatch.setenv("GBNN_MISSION_THREADS", "2")
    assert ckernels.threads_wanted() == 2
    monkeypatch.delenv("GBNN_MISSION_THREADS")
    assert ckernels.threads_wanted() == 1


def test_a_finished_plans_buffers_are_freed_with_it():
    # the pointer cache holds its arrays weakly: a plan's path buffers and log (34 MB on a
    # million cells) went only when 256 arrays had been seen, so a serve that replanned a big
    # survey grew by them plan after plan
    import gc

    from gbnn_mission.planner import ckernels
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    p = FastGBNNPlanner(g, sweep="lanes", engine="c")
    p.run()
    seen = [hit[0] for hit in ckernels._POINTERS.values() if hit[0]() is not None]
    mine = [r for r in seen if any(r() is a for a in (p._px, p._py, p._log, p.state))]
    assert len(mine) == 4
    del p
    gc.collect()
    assert all(r() is None for r in mine)
    assert not any(hit[0] in mine for hit in ckernels._POINTERS.values())   # their entries went too


def test_a_pointer_is_of_the_array_asked_about():
    from gbnn_mission.planner import ckernels
    a = np.arange(8, dtype=np.int32)
    assert ckernels._ptr(a, np.int32) == a.ctypes.data
    b = a.copy()
    assert ckernels._ptr(b, np.int32) == b.ctypes.data != a.ctypes.data
    with pytest.raises(Exception, match="C-contiguous"):
        ckernels._ptr(np.arange(8, dtype=np.int32)[::2], np.int32)
