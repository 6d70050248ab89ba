"""The fast mode makes the faithful mode's decisions (issue: "Scale: million-cell surveys")."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import ParameterError, PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import NUMPY_CELLS, make_planner, plan
from gbnn_mission.planner.fast import FastGBNNPlanner
from gbnn_mission.planner.gbnn import GBNNPlanner, NumpyFastPlanner
from gbnn_mission.planner.params import GBNNParams
from tests.checkers import check_moves, check_plan
from tests.conftest import bundled_grid_maps, shared_grid_maps


def assert_same_plan(a, b):
    assert a.path.shape == b.path.shape, (a.total_steps, b.total_steps)
    assert np.array_equal(a.path, b.path)
    assert a.kinds == b.kinds and a.overlaps == b.overlaps
    assert a.deadlocks == b.deadlocks
    assert np.array_equal(a.covered, b.covered) and np.array_equal(a.reachable, b.reachable)


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("path", shared_grid_maps() + bundled_grid_maps(), ids=lambda p: p.name)
def test_same_path_as_faithful_on_every_map(path, sweep, faithful_plans):
    # the faithful plan is made once per run: test_gbnn checks the same plans (planner/conftest.py)
    fast = plan(GridMap.from_file(path), sweep=sweep, engine="numba")
    faithful = faithful_plans.get(path, sweep=sweep)
    assert_same_plan(fast, faithful)
    assert fast.params["mode"] == "fast" and faithful.params["mode"] == "faithful"
    assert fast.params["engine"] == "numba"
    check_plan(fast)


def test_paper_like_figures_unchanged():
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    for engine in ("numba", "numpy", "auto"):
        m = plan(g, engine=engine).metrics()
        assert (m["total_steps"], m["overlap_steps"]) == (831, 88)


@pytest.mark.parametrize("step", [0, 1, 57, 400, 831])
def test_replayed_landscape_is_the_faithful_one_bit_for_bit(step):
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    a = plan(g, snapshot_step=step, engine="numba")
    b = plan(g, mode="faithful", snapshot_step=step)
    assert a.activity_step == b.activity_step == step
    assert np.array_equal(a.activity, b.activity)


@st.composite
def random_maps(draw):
    w, h = draw(st.integers(3, 40)), draw(st.integers(3, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    free = rng.random((h, w)) >= draw(st.floats(0.0, 0.35))
    for _ in range(draw(st.integers(0, 4))):  # a few walls: pockets and long escapes
        x, y = rng.integers(0, w), rng.integers(0, h)
        if rng.random() < 0.5:
            free[y, x:x + int(rng.integers(2, w + 1))] = False
        else:
            free[y:y + int(rng.integers(2, h + 1)), x] = False
    cells = np.argwhere(free)
    if not len(cells):
        free[0, 0] = True
        cells = np.argwhere(free)
    y, x = cells[draw(st.integers(0, len(cells) - 1))]
    return GridMap(free, start=(int(x), int(y)))


PARAMS = [GBNNParams(), GBNNParams(c=0.6), GBNNParams(beta=0.3, c=0.2), GBNNParams(radius=2, c=0.1)]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps(), st.booleans(), st.sampled_from(PARAMS), st.sampled_from(["paper", "lanes"]))
def test_random_maps_same_coverage_and_steps_within_one_percent(grid, templates, params, sweep):
    a = plan(grid, params=params, use_templates=templates, sweep=sweep, engine="numba")
    b = plan(grid, params=params, use_templates=templates, mode="faithful", sweep=sweep)
    assert a.covered_cells == b.covered_cells and a.reachable_cells == b.reachable_cells
    assert abs(a.total_steps - b.total_steps) <= 0.01 * b.total_steps
    check_moves(a.path, grid.free)
    assert a.metrics()["coverage_rate"] == 1.0


def _drive(planner, script):
    """Run ``planner`` applying ``script``: {move count: ("add" | "remove", cells)}."""
    while True:
        change = script.get(len(planner.kinds))
        if change is not None:
            getattr(planner, f"{change[0]}_obstacles")(change[1])
        if planner.step() is None:
            return planner.result()


def _scripts():
    block = [(x, y) for x in range(6, 9) for y in range(8, 11)]
    wall = [(10, y) for y in range(0, 16)]
    return [
        {5: ("add", block), 40: ("remove", block)},
        {12: ("add", wall), 150: ("remove", wall[3:5])},     # walls off a half, then a gap
        {0: ("remove", [(3, 3)]), 30: ("add", [(0, 0)])},
    ]


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("script", _scripts())
def test_dynamic_changes_give_the_same_plan(script, sweep):
    free = np.ones((16, 16), dtype=bool)
    free[3, 3] = False
    free[12:14, 2:12] = False
    grid = GridMap(free, start=(0, 15))
    a = _drive(FastGBNNPlanner(grid, sweep=sweep), script)
    b = _drive(GBNNPlanner(grid, sweep=sweep), script)
    assert_same_plan(a, b)
    assert a.metrics()["coverage_rate"] == 1.0


def test_freed_neighbour_is_scored_with_its_stale_activity():
    # the cell ahead was an obstacle until now: the last update left it at -1, so Eq. 5 sees
    # -1 + c there (not the 1 + c of an uncovered cell) and the diagonal wins
    free = np.ones((6, 6), dtype=bool)
    free[2, 0] = False
    for mode, engine in (("fast", "numba"), ("fast", "numpy"), ("faithful", "auto")):
        pl = make_planner(GridMap(free, start=(0, 5)), mode=mode, use_templates=False, engine=engine)
        pl.step(), pl.step()
        assert pl.position == (0, 3) and pl.heading == (0, -1)
        pl.remove_obstacles([(0, 2)])
        assert pl.step().cell == (1, 2), mode


def test_flat_landscape_corridor_same_as_faithful():
    n = 420  # from the far end the frontier lies beyond float64's range: a geodesic escape
    free = np.ones((3, n), dtype=bool)
    free[1, 1:n - 1] = False
    cov = np.ones_like(free)
    cov[0, 0] = False
    g = GridMap(free, start=(n - 1, 2))
    a, b = plan(g, covered=cov, engine="numba"), plan(g, covered=cov, mode="faithful")
    assert_same_plan(a, b)
    assert a.deadlocks[0].kind == "geodesic"


@pytest.mark.slow
def test_large_map_with_capped_windows_is_fully_covered():
    rng = np.random.default_rng(7)
    free = np.ones((300, 300), dtype=bool)
    for _ in range(60):
        x, y = rng.integers(0, 300, 2)
        a, b = rng.integers(2, 30, 2)
        free[y:y + b, x:x + a] = False
    free[0, 0] = True
    g = GridMap(free, start=(0, 0))
    r = FastGBNNPlanner(g, budget=0).run()  # every escape on windows that follow the vehicle
    check_plan(r)
    assert r.deadlocks and max(d.steps for d in r.deadlocks) > 64 // 3  # some window replayed
    exact = plan(g)
    assert exact.covered_cells == r.covered_cells
    assert abs(exact.total_steps - r.total_steps) <= 0.01 * exact.total_steps


def test_steppable_interface_and_modes():
    g = GridMap.from_text("S..\n.#.\n...")
    pl = make_planner(g, engine="numba")
    assert isinstance(pl, FastGBNNPlanner)
    moves = []
    while (m := pl.step()) is not None:
        moves.append(m)
    assert len(moves) == 7 and pl.done and pl.step() is None
    assert [m.cell for m in moves] == [tuple(c) for c in pl.result().path[1:].tolist()]
    with pytest.raises(ParameterError, match="unknown"):
        plan(g, mode="quick")
    with pytest.raises(ParameterError, match="unknown"):
        plan(g, engine="gpu")
    with pytest.raises(ParameterError, match="numpy only"):
        plan(g, mode="faithful", engine="numba")
    with pytest.raises(ParameterError, match="numpy only"):
        plan(g, mode="faithful", engine="c")
    with pytest.raises(PlanningError, match="vehicle's own cell"):
        pl.add_obstacles([pl.position])


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_progress_is_reported(engine):
    seen = []
    plan(GridMap.from_file(bundled_grid_maps()[0]), progress=lambda c, r: seen.append((c, r)),
         engine=engine)
    assert seen and seen[-1][0] == seen[-1][1]


def test_auto_engine_without_the_c_library_is_numpy_on_small_maps_and_numba_above(monkeypatch):
    import gbnn_mission.native
    monkeypatch.setattr(gbnn_mission.native, "library", lambda: None)
    small = GridMap(np.ones((NUMPY_CELLS // 50, 50), dtype=bool), start=(0, 0))
    big = GridMap(np.ones((NUMPY_CELLS // 50 + 1, 50), dtype=bool), start=(0, 0))
    a, b = make_planner(small), make_planner(big)
    assert isinstance(a, NumpyFastPlanner) and isinstance(b, FastGBNNPlanner)
    ra, rb = a.run(), b.run()
    assert ra.params["mode"] == rb.params["mode"] == "fast"
    assert (ra.params["engine"], rb.params["engine"]) == ("numpy", "numba")
    assert ra.kernel_load_seconds == 0.0
    with pytest.raises(ParameterError, match="engine 'c' is not available"):
        make_planner(small, engine="c")


def test_auto_engine_is_c_on_every_map_when_the_library_is_built():
    from tests.native.conftest import require_native
    require_native()
    for rows in (2, NUMPY_CELLS // 50 + 1):
        r = make_planner(GridMap(np.ones((rows, 50), dtype=bool), start=(0, 0))).run()
        assert r.params["engine"] == "c" and r.metrics()["coverage_rate"] == 1.0


def test_kernel_loading_is_reported_apart_from_planning():
    g = GridMap.from_text("S..\n.#.\n...")
    make_planner(g, engine="numba")  # the kernels are loaded once per process
    pl = make_planner(g, engine="numba")
    r = pl.run()
    assert r.kernel_load_seconds == pl.kernel_load_seconds < 0.01
    assert r.metrics()["kernel_load_seconds"] == r.kernel_load_seconds
