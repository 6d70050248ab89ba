"""Escapes decided by bounds of the landscape (planner/fast.py `_bounded_moves`, kernels.c
gbnn_replay_bound, gbnn_escape_certified) and windows updated only where an escape can read them
(gbnn_replay_escape, the cone of gbnn_escape): the bounds hold the faithful landscape between
them, and the moves are the numba kernels' (which replay the landscape at every escape)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import ckernels, fast
from gbnn_mission.planner.params import GBNNParams
from gbnn_mission.planner.fast import FastGBNNPlanner
from tests.native.conftest import require_native
from tests.planner.test_fast import _drive, _scripts, assert_same_plan, random_maps


@pytest.fixture(autouse=True)
def _native():
    require_native()


def blocks(n: int, count: int, seed: int) -> GridMap:
    """An n x n map with ``count`` random rectangles (pockets: escapes of every depth)."""
    rng = np.random.default_rng(seed)
    free = np.ones((n, n), dtype=bool)
    for _ in range(count):
        x, y = rng.integers(0, n, 2)
        a, b = rng.integers(2, 12, 2)
        free[y:y + b, x:x + a] = False
    free[0, 0] = True
    return GridMap(free, start=(0, 0))


def planner_at(grid: GridMap, moves: int, params=None, script=None) -> FastGBNNPlanner:
    p = FastGBNNPlanner(grid, engine="c", params=params)
    if script is None:
        p.run(max_steps=moves)
    else:
        while p.n_moves < moves:
            change = script.get(p.n_moves)
            if change is not None:
                getattr(p, f"{change[0]}_obstacles")(change[1])
            if p.step() is None:
                break
    return p


def bounds(p: FastGBNNPlanner, box, history: int):
    wl, prm = p._win, p.params
    args = (p.state, p._log, int(p._regs[6]), *box, p.n_moves, history, wl.r, wl.ox, wl.oy, wl.ow,
            float(prm.beta), float(prm.E))
    lo, _ = ckernels.replay_bound(*args, ckernels.LOWER)
    hi, _ = ckernels.replay_bound(*args, ckernels.UPPER)
    r = wl.r
    return lo[r:-r, r:-r], hi[r:-r, r:-r]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps(), st.integers(0, 400), st.integers(1, 60), st.data())
def test_the_bounds_hold_the_faithful_landscape(grid, moves, history, data):
    p = planner_at(grid, moves)
    exact = p.landscape_at()  # the whole history on the whole (small) map: the faithful landscape
    h, w = p.shape
    y0, x0 = data.draw(st.integers(0, h - 1)), data.draw(st.integers(0, w - 1))
    y1, x1 = data.draw(st.integers(y0 + 1, h)), data.draw(st.integers(x0 + 1, w))
    lo, hi = bounds(p, (y0, y1, x0, x1), history)
    inner = exact[y0:y1, x0:x1]
    assert np.all(lo <= inner) and np.all(inner <= hi)


@pytest.mark.parametrize("script", _scripts())
def test_the_bounds_hold_across_added_and_removed_obstacles(script):
    free = np.ones((16, 16), dtype=bool)
    free[3, 3] = False
    free[12:14, 2:12] = False
    grid = GridMap(free, start=(0, 15))
    for moves in (1, 6, 13, 41, 60, 151, 170):
        p = planner_at(grid, moves, script=script)
        exact = p.landscape_at()
        for box in ((0, 16, 0, 16), (2, 9, 4, 14), (6, 12, 6, 12)):
            for history in (1, 3, 10, 40):
                lo, hi = bounds(p, box, history)
                inner = exact[box[0]:box[1], box[2]:box[3]]
                assert np.all(lo <= inner) and np.all(inner <= hi), (moves, box, history)


def test_bounds_over_the_whole_map_and_history_are_the_landscape():
    p = planner_at(blocks(40, 12, 3), 900)
    lo, hi = bounds(p, (0, 40, 0, 40), p.n_moves + 1)
    assert np.array_equal(lo, hi) and np.array_equal(lo, p.landscape_at())


def test_bounds_close_in_on_the_landscape_as_the_history_grows():
    p = planner_at(blocks(60, 20, 5), 2500)
    exact = p.landscape_at()[10:50, 10:50]
    widths = []
    for history in (4, 16, 64):
        lo, hi = bounds(p, (10, 50, 10, 50), history)
        covered = p.state[10:50, 10:50] == 1
        widths.append(float(np.max((hi - lo)[covered])))
        assert np.all(lo <= exact) and np.all(exact <= hi)
    assert widths[0] > widths[1] > widths[2]


class Calls:
    """Counts the certified escapes and how they ended (each planner's ``bound_statuses``, which
    the C loop of native/driver.c and the Python loop of planner/fast.py both keep)."""

    def __init__(self, monkeypatch):
        self.status = []
        real = FastGBNNPlanner.run

        def counted(planner, *a, **k):
            out = real(planner, *a, **k)
            self.status.extend(planner.bound_statuses)
            return out
        monkeypatch.setattr(FastGBNNPlanner, "run", counted)


def _plan(grid, sweep, **kw):
    return FastGBNNPlanner(grid, sweep=sweep, **kw).run()


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("seed", [1, 2])
def test_certified_escapes_make_the_landscapes_moves(monkeypatch, sweep, seed):
    grid = blocks(120, 60, seed)
    calls = Calls(monkeypatch)
    c = _plan(grid, sweep, engine="c")
    numba = _plan(grid, sweep, engine="numba")
    assert_same_plan(c, numba)
    assert len(calls.status) > 2 * calls.status.count(ckernels.UNCERTAIN)  # most did not fall back
    # without the retry of the bounds, at the default sizes, some escapes fall back to the
    # landscape, and make its moves too
    monkeypatch.setattr(fast, "BOUND_TRIES", 0)
    calls.status.clear()
    assert_same_plan(_plan(grid, sweep, engine="c"), numba)
    assert calls.status.count(ckernels.UNCERTAIN) >= 1


def test_loose_bounds_fall_back_often_and_still_make_the_same_moves(monkeypatch):
    grid = blocks(100, 45, 7)
    monkeypatch.setattr(fast, "BOUND_MARGIN", 1)
    monkeypatch.setattr(fast, "BOUND_SLOPE", 0.1)
    monkeypatch.setattr(fast, "BOUND_HISTORY", 1)
    monkeypatch.setattr(fast, "BOUND_TRIES", 0)
    calls = Calls(monkeypatch)
    c = _plan(grid, "lanes", engine="c")
    assert calls.status.count(ckernels.UNCERTAIN) > len(calls.status) // 4
    assert_same_plan(c, _plan(grid, "lanes", engine="numba"))


def test_without_bounds_the_c_escape_is_the_same(monkeypatch):
    grid = blocks(100, 45, 8)
    with_bounds = _plan(grid, "lanes", engine="c")
    monkeypatch.setattr(fast, "BOUND_GAIN", 1e12)  # never worth it: the landscape at every escape
    calls = Calls(monkeypatch)
    assert_same_plan(with_bounds, _plan(grid, "lanes", engine="c"))
    assert calls.status == []


@pytest.mark.parametrize("seed", [3, 4])
def test_dynamic_obstacles_on_a_bigger_map_give_numbas_plan(seed):
    grid = blocks(70, 25, seed)
    rng = np.random.default_rng(seed)
    free = np.argwhere(grid.free)
    block = [(int(x), int(y)) for y, x in free[rng.choice(len(free), 40, replace=False)]]
    script = {300: ("add", block), 1500: ("remove", block[:20]), 2600: ("add", block[20:25])}
    a = _drive(FastGBNNPlanner(grid, engine="c"), script)
    b = _drive(FastGBNNPlanner(grid, engine="numba"), script)
    assert_same_plan(a, b)


@pytest.mark.parametrize("radius", [1, 2])
def test_the_escape_replay_is_the_replay_where_the_escape_reads(radius):
    """Each cell of DAG layer L is weighed L - d - 1 updates after the replay from layer d, and an
    update reaches ``radius`` cells: the escape replay (the reach) must be the replay on every
    cell within radius (L - d - 1) of one of them."""
    p = planner_at(blocks(80, 30, 9), 3000, params=GBNNParams(radius=radius, c=0.1 if radius > 1 else 0.5))
    wl, prm, r = p._win, p.params, p._win.r
    assert r == radius
    n = p.state.size
    scratch = (np.full(n, -1, dtype=np.int32), np.empty(n, dtype=np.int32), np.zeros(n, dtype=np.uint8))
    covered = np.argwhere(p.state == 1)
    deep = 0
    for y, x in covered[np.random.default_rng(9).choice(len(covered), 12, replace=False)]:
        dag, dy0, dx0, depth, cells, reach = ckernels.escape_dag(p.state, int(x), int(y), *scratch, r=r)
        assert np.array_equal(reach, ckernels.dag_reach(dag, dy0, dx0, r))
        deep = max(deep, depth)
        box = p._box(int(y), int(x), r * depth + 20)
        args = (p.state, p._log, int(p._regs[6]), *box, p.n_moves, 60, wl.r, wl.ox, wl.oy, wl.ow,
                float(prm.beta), float(prm.E))
        full, ival = ckernels.replay(*args)
        for d in sorted({0, depth // 2, max(depth - 2, 0)}):
            part, ival2 = ckernels.replay_escape(*args, reach, d)
            assert np.array_equal(ival, ival2)
            for (i, j) in np.argwhere(dag > d):
                k = r * (int(dag[i, j]) - d - 1)
                yi, xj = dy0 + i - box[0] + r, dx0 + j - box[2] + r
                sl = np.s_[max(yi - k, 0):yi + k + 1, max(xj - k, 0):xj + k + 1]
                assert np.array_equal(part[sl], full[sl]), (y, x, d, i, j)
    assert deep >= 4  # some escapes were long enough to leave cells out



def _c_loop_and_python_loop(grid, sweep, **kw):
    """The plan of the C loop (native/driver.c: run() without max_steps) and of the Python loop
    (planner/fast.py _advance_inner: run() with max_steps), with their bounds' statuses."""
    a, b = FastGBNNPlanner(grid, sweep=sweep, engine="c", **kw), FastGBNNPlanner(grid, sweep=sweep, engine="c", **kw)
    ra, rb = a.run(), b.run(max_steps=10**9)
    return (ra, a.bound_statuses), (rb, b.bound_statuses)


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("case", ["default", "capped", "loose bounds"])
def test_the_c_loop_makes_the_python_loops_moves(monkeypatch, sweep, case):
    grid, kw = blocks(120, 60, 5), {}
    if case == "capped":
        kw = {"budget": 0}   # every escape on windows that follow the vehicle
    if case == "loose bounds":  # many escapes fall back to the landscape
        for name, value in (("BOUND_MARGIN", 1), ("BOUND_SLOPE", 0.1), ("BOUND_HISTORY", 1), ("BOUND_TRIES", 0)):
            monkeypatch.setattr(fast, name, value)
    (a, sa), (b, sb) = _c_loop_and_python_loop(grid, sweep, **kw)
    assert_same_plan(a, b)
    assert sa == sb
    if case == "default":
        assert sa and sa.count(ckernels.UNCERTAIN) < len(sa)   # the bounds decided escapes
    if case == "loose bounds":
        assert sa.count(ckernels.UNCERTAIN) > len(sa) // 4
    if case == "capped":
        assert sa == [] and max(d.steps for d in a.deadlocks) > 64 // 3  # windows replayed on the way


def test_the_c_loop_after_map_changes_gives_numbas_plan():
    # the C loop takes over once the freed cells are behind (fast.py run: no escape open, no freed
    # cell), from the state the Python loop left
    grid = blocks(70, 25, 6)
    rng = np.random.default_rng(6)
    free = np.argwhere(grid.free)
    block = [(int(x), int(y)) for y, x in free[rng.choice(len(free), 40, replace=False)]]
    plans = []
    for engine in ("c", "numba"):
        p = FastGBNNPlanner(grid, engine=engine)
        for _ in range(700):
            p.step()
        p.add_obstacles([c for c in block if c != p.position])
        for _ in range(5):
            p.step()
        p.remove_obstacles(block[:20])
        plans.append(p.run())
    assert_same_plan(*plans)


def test_the_c_loop_grows_its_buffers_and_records(monkeypatch):
    # path buffers grown only as far as asked (an escape then does not fit: GROW), more
    # deadlocks than a call's records (FULL), progress reports every 40 moves (LIMIT): the C loop
    # returns to Python for each and goes on
    statuses = []
    real_run = ckernels.run

    def counted(*a, **k):
        statuses.append(real_run(*a, **k))
        return statuses[-1]

    def tight(planner, need):   # 16 moves of room: deeper escapes do not fit
        if need + 2 > len(planner._px):
            for name in ("_px", "_py", "_kinds", "_over"):
                setattr(planner, name, np.resize(getattr(planner, name), need + 18))
        planner._grow_log(8)
    monkeypatch.setattr(ckernels, "run", counted)
    monkeypatch.setattr(FastGBNNPlanner, "_grow", tight)
    monkeypatch.setattr(fast, "CHUNK", 40)
    monkeypatch.setattr(fast, "DEADLOCK_RECORDS", 1)
    grid = blocks(60, 30, 9)
    p = FastGBNNPlanner(grid, sweep="lanes", engine="c")
    for name in ("_px", "_py", "_kinds", "_over"):
        setattr(p, name, getattr(p, name)[:24].copy())
    seen = []
    r = p.run(progress=lambda done, reach: seen.append(done))
    assert_same_plan(r, FastGBNNPlanner(grid, sweep="lanes", engine="numba").run())
    assert {ckernels.GROW, ckernels.FULL, ckernels.LIMIT} <= set(statuses) and statuses[-1] == ckernels.DONE
    assert len(seen) > r.total_steps // 80 and seen == sorted(seen)
