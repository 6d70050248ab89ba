"""The BNN baseline (Yang & Luo 2004; the seed paper's Sec. 3.3, Tables 2-4)."""

import math

import numpy as np
import pytest

from gbnn_mission.errors import ParameterError, PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import allowed_neighbours
from gbnn_mission.planner.bnn import BNNParams, BNNPlanner, ShuntingNetwork, plan_grid
from gbnn_mission.planner.landscape import UNCOVERED
from tests.checkers import block_ahead_and_finish, check_complete, check_moves
from tests.conftest import EXAMPLES, SHARED, bundled_grid_maps, shared_grid_maps
from tests.native.conftest import require_native

PAPER_LIKE = EXAMPLES / "paper-like-30.map"


def check_bnn_plan(r) -> None:
    """check_plan's invariants, with stays allowed (a stay is an overlapping step, no turn)."""
    check_moves(r.path, r.free, allow_stay=True)
    check_complete(r.path, r.free)
    m = r.metrics()
    assert m["coverage_rate"] == 1.0
    p = [tuple(c) for c in r.path.tolist()]
    assert m["total_steps"] == len(p) - 1
    seen, overlaps = set(), 0
    for c in p:
        overlaps += c in seen
        seen.add(c)
    assert m["overlap_steps"] == overlaps
    assert m["stays"] == sum(a == b for a, b in zip(p, p[1:]))
    assert m["stays"] == sum(d.stays for d in r.deadlocks)
    assert m["deadlocks"] == m["escapes"]["landscape"] + m["escapes"]["geodesic"]


def _maps():
    slow = {"blobs-100.map"}  # 11 000 moves of ten network steps on 100 x 100 cells: ~5 s on the
    # C engine, ~50 s on numpy (no C library; three times that on a busy machine: a wider bound)
    return [pytest.param(p, marks=[pytest.mark.slow, pytest.mark.timeout(400)]) if p.name in slow else p
            for p in shared_grid_maps() + bundled_grid_maps()]


@pytest.mark.parametrize("path", _maps(), ids=lambda p: p.name)
def test_bnn_covers_every_reachable_cell(path):
    check_bnn_plan(plan_grid(GridMap.from_file(path)))


# -- the integration (S1-S3) against hand-computed values ------------------------------------

def test_one_step_of_an_uncovered_cell_by_hand():
    # lam = A + E = 120, x_inf = E / (A + E) = 5/6, x1 = 5/6 (1 - e^-0.6) = 0.375990,
    # x2 = 5/6 + (x1 - 5/6) e^-0.6 = 0.582338
    net = ShuntingNetwork((1, 1), BNNParams())
    I = np.array([[100.0]])
    net.step(I, 0.005)
    assert net.x[0, 0] == pytest.approx(0.375990, abs=1e-6)
    net.step(I, 0.005)
    assert net.x[0, 0] == pytest.approx(0.582338, abs=1e-6)


def test_lateral_excitation_of_a_covered_neighbour_by_hand():
    # [uncovered, covered], side weight mu = 0.7. Step 1: the covered cell has no excitation
    # (its neighbour is still 0) and stays 0. Step 2: S = 0.7 * 0.375990 = 0.263193,
    # lam = 20.263193, x_inf = 0.012989, x = x_inf (1 - e^(-lam h)) = 0.0012515.
    net = ShuntingNetwork((1, 2), BNNParams())
    I = np.array([[100.0, 0.0]])
    net.step(I, 0.005)
    assert net.x[0, 1] == 0.0
    net.step(I, 0.005)
    assert net.x[0, 0] == pytest.approx(0.582338, abs=1e-6)
    assert net.x[0, 1] == pytest.approx(0.0012515, abs=1e-7)


def _reference_step(x, I, p, h):
    """(S1) cell by cell, written out independently of the vectorised code."""
    rows, cols = x.shape
    out = np.zeros_like(x)
    for r in range(rows):
        for c in range(cols):
            lat = 0.0
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols:
                        lat += p.mu / math.sqrt(dr * dr + dc * dc) * max(x[rr, cc], 0.0)
            se = max(I[r, c], 0.0) + lat
            si = max(-I[r, c], 0.0)
            lam = p.A + se + si
            xinf = (p.B * se - p.D * si) / lam
            out[r, c] = xinf + (x[r, c] - xinf) * math.exp(-lam * h)
    return out


def test_vectorised_integration_matches_the_cell_by_cell_reference():
    p = BNNParams()
    I = np.array([[100.0, 0.0, -100.0], [0.0, 0.0, 100.0]])  # diagonals and an obstacle too
    net = ShuntingNetwork(I.shape, p)
    ref = np.zeros(I.shape)
    for _ in range(4):
        net.step(I, p.dt)
        ref = _reference_step(ref, I, p, p.dt)
    np.testing.assert_allclose(net.x, ref, rtol=1e-12, atol=1e-15)
    assert net.x[0, 1] > 0 and net.x[0, 2] < 0


def test_equilibria_are_table_2s_and_the_scheme_is_bounded_at_any_step():
    p = BNNParams()
    I = np.array([[100.0, -100.0, -100.0]])  # uncovered, obstacle, obstacle
    for h in (0.005, 0.5):  # 0.5 is 60x forward Euler's stability limit 2 / (A + E)
        net = ShuntingNetwork(I.shape, p)
        for _ in range(int(2.0 / h)):
            net.step(I, h)
            assert np.all(net.x <= p.B) and np.all(net.x >= -p.D)
        # Table 2's +-0.8333 = +-E / (A + E): only [x]^+ spreads, so the uncovered cell beside
        # obstacles and the obstacle beside an obstacle get no lateral excitation ...
        assert net.x[0, 0] == pytest.approx(100 / 120, abs=1e-12)
        assert net.x[0, 2] == pytest.approx(-100 / 120, abs=1e-12)
        # ... and the obstacle beside it gets S = 0.7 * 5/6 (Table 2's frontier obstacles: -0.81..-0.83)
        s = 0.7 * 100 / 120
        assert net.x[0, 1] == pytest.approx((s - 100) / (120 + s), abs=1e-9)


def test_params_are_checked():
    with pytest.raises(ParameterError, match="move_time"):
        BNNParams(dt=0.003, move_time=0.01)
    with pytest.raises(ParameterError, match="A="):
        BNNParams(A=0)
    assert BNNParams().substeps == 10


# -- deadlocks: stays (Table 3) --------------------------------------------------------------

def test_stays_are_real_and_only_while_the_own_activity_is_largest():
    g = GridMap.from_file(PAPER_LIKE)
    pl = BNNPlanner(g)
    stays = moves_out = 0
    while True:
        pos, x = pl.position, pl.net.x.copy()
        escaping = pl._escape is not None or not any(
            pl.state[c[1], c[0]] == UNCOVERED for _, c in allowed_neighbours(pl.passable, pos))
        mv = pl.step()
        if mv is None:
            break
        around = max(x[c[1], c[0]] for _, c in allowed_neighbours(pl.passable, pos))
        if mv.cell == pos:
            stays += 1
            assert escaping and mv.overlap and x[pos[1], pos[0]] >= around
        elif escaping and mv.kind == "landscape":
            moves_out += 1
            assert x[mv.cell[1], mv.cell[0]] == around > x[pos[1], pos[0]]
    r = pl.result()
    assert stays == r.stay_steps > 0 and moves_out > 0
    p = [tuple(c) for c in r.path.tolist()]
    assert sum(a == b for a, b in zip(p, p[1:])) == stays  # the position really repeats
    check_bnn_plan(r)


def test_each_deadlock_record_counts_its_own_stays():
    r = plan_grid(GridMap.from_file(PAPER_LIKE))
    p = [tuple(c) for c in r.path.tolist()]
    assert any(d.stays > 0 for d in r.deadlocks)
    for d in r.deadlocks:
        i = d.step  # index in p of the deadlock cell when the record opened
        assert p[i] == d.cell
        run = 0
        while p[i + run + 1] == d.cell:
            run += 1
        assert run == d.stays  # the stays come first, at the record's own cell
        assert d.overlap_steps >= d.stays and d.steps >= d.stays
    table = r.to_report()["deadlock_table"]
    assert [t["stays"] for t in table] == [d.stays for d in r.deadlocks]


def test_gbnn_has_no_stays(faithful_plans):
    r = faithful_plans.get(PAPER_LIKE)  # gbnn.plan_grid's plan, made once per run (planner/conftest.py)
    p = [tuple(c) for c in r.path.tolist()]
    assert r.deadlocks and all(a != b for a, b in zip(p, p[1:]))
    assert r.stay_steps == r.metrics()["stays"] == 0
    assert all(d.stays == 0 for d in r.deadlocks)


def test_stays_are_bounded_by_the_fallback():
    r = plan_grid(GridMap.from_file(PAPER_LIKE), params=BNNParams(max_stays=0))
    check_bnn_plan(r)
    m = r.metrics()
    assert m["stays"] == 0 and m["escapes"]["geodesic"] > 0
    assert "geodesic" in r.kinds


def test_flat_landscape_falls_back_to_a_point_to_point_path():
    # as GBNN's test: the frontier is ~800 cells away along a covered corridor; there the
    # landscape is exactly 0 and would hold the vehicle forever
    n = 420
    free = np.ones((3, n), dtype=bool)
    free[1, 1:n - 1] = False
    cov = free.copy()
    cov[0, 0] = False
    pl = BNNPlanner(GridMap(free), start=(n - 1, 2), covered=cov)
    assert pl.activity_at((n - 1, 2)) == 0.0
    r = pl.run()
    check_moves(r.path, free)
    assert r.stay_steps == 0 and r.deadlocks[0].kind == "geodesic"
    assert r.covered[0, 0] and r.total_steps == n + 1


def test_dynamic_obstacle_then_full_coverage():
    free = np.ones((12, 12), dtype=bool)
    pl = BNNPlanner(GridMap(free), start=(0, 11))
    r, new_free, before = block_ahead_and_finish(pl, moves=4, width=3, depth=2)
    check_moves(r.path[before:], new_free, allow_stay=True)
    check_complete(r.path, new_free)


# -- the paper's claim (Table 4) -------------------------------------------------------------

def test_gbnn_beats_bnn_on_paper_like_30(faithful_plans):
    mg = faithful_plans.get(PAPER_LIKE).metrics()
    mb = plan_grid(GridMap.from_file(PAPER_LIKE)).metrics()
    assert mg["coverage_rate"] == mb["coverage_rate"] == 1.0
    # measured: GBNN 831 steps, 10.59 % overlap; BNN 1074 steps, 30.82 % (237 stays)
    assert mg["total_steps"] < mb["total_steps"]
    assert mg["overlap_rate"] < mb["overlap_rate"]
    assert mb["stays"] > 0 == mg["stays"]


def test_pipeline_drops_stays_from_the_sailed_path():
    from gbnn_mission.pipeline import run_planner, sailed_cells
    g = GridMap.from_file(EXAMPLES / "pocket-12.map")
    r = run_planner(g, g.start, algorithm="bnn")
    assert r.algorithm == "bnn" and r.stay_steps > 0
    s = sailed_cells(r.path)
    assert len(s) == len(r.path) - r.stay_steps
    assert np.all(np.any(s[1:] != s[:-1], axis=1))
    assert {tuple(c) for c in s.tolist()} == {tuple(c) for c in r.path.tolist()}
    g_path = run_planner(g, g.start).path
    assert np.array_equal(sailed_cells(g_path), g_path)  # GBNN: unchanged


@pytest.mark.parametrize("engine", ["numpy", "c"])
def test_in_place_step_is_bit_for_bit_the_written_out_formula(engine):
    """ShuntingNetwork.step works in place (numpy) or in C (speed); each value must be exactly
    what the module doc's formula gives written out with fresh arrays, in the same order."""
    from gbnn_mission.planner.bnn import UNDERFLOW, ShuntingNetwork
    if engine == "c":
        require_native()
    p = BNNParams()
    rng = np.random.default_rng(7)
    for shape in [(1, 1), (3, 4), (17, 29), (40, 33)]:
        I = rng.choice([0.0, p.E, -p.E], size=shape, p=[.6, .3, .1])
        net = ShuntingNetwork(shape, p, engine=engine)
        assert net.engine == engine
        net.x = rng.normal(size=shape)
        for _ in range(12):
            x, h = net.x.copy(), p.dt
            pad = np.zeros((shape[0] + 2, shape[1] + 2))
            pad[1:-1, 1:-1] = np.maximum(x, 0.0)
            lat = np.zeros(shape)
            for dx, dy, wt in p.weights():
                lat += wt * pad[1 + dy:1 + dy + shape[0], 1 + dx:1 + dx + shape[1]]
            s_e = np.maximum(I, 0.0) + lat
            s_i = np.maximum(-I, 0.0)
            lam = p.A + s_e + s_i
            x_inf = (p.B * s_e - p.D * s_i) / lam
            want = x_inf + (x - x_inf) * np.exp(-lam * h)
            want[np.abs(want) < UNDERFLOW] = 0.0
            net.advance(I, p.dt)
            assert np.array_equal(net.x, want)


# -- the engines: C (gbnn_mission/native/bnn.c) and numpy make the same plans ----------------

def _same_plan(a, b) -> None:
    assert np.array_equal(a.path, b.path) and a.kinds == b.kinds
    assert a.deadlocks == b.deadlocks and a.metrics() == {**b.metrics(),
                                                          "planning_seconds": a.metrics()["planning_seconds"]}


def test_auto_takes_the_c_engine_when_the_library_loads():
    require_native()  # fails (does not skip) where a C compiler exists but the library did not load
    pl = BNNPlanner(GridMap.from_text("S..\n..."))
    assert pl.net.engine == "c"
    assert BNNPlanner(GridMap.from_text("S..\n..."), engine="numpy").net.engine == "numpy"


@pytest.mark.parametrize("name", ["paper-like-30.map", "pocket-12.map"])
def test_the_c_engine_makes_numpys_plan_with_numpys_activities(name):
    require_native()
    g = GridMap.from_file(EXAMPLES / name)
    a, b = BNNPlanner(g, engine="c"), BNNPlanner(g, engine="numpy")
    while True:  # move by move, every cell's activity the same bits
        ma, mb = a.step(), b.step()
        assert ma == mb
        assert np.array_equal(a.net.x.view(np.int64), b.net.x.view(np.int64))
        if ma is None:
            break
    ra, rb = a.result(), b.result()
    assert ra.stay_steps == rb.stay_steps > 0
    _same_plan(ra, rb)


def test_the_c_engine_follows_numpy_on_blobs_100():
    # numpy takes ~50 s for the whole map: the first 200 moves (sweeps, deadlocks and stays)
    require_native()
    path = SHARED / "grid" / "blobs-100.map"
    if not path.exists():
        pytest.skip(f"{path} is missing (../shared)")
    g = GridMap.from_file(path)
    a, b = BNNPlanner(g, engine="c"), BNNPlanner(g, engine="numpy")
    for _ in range(200):
        assert a.step() == b.step()
        assert np.array_equal(a.net.x.view(np.int64), b.net.x.view(np.int64))
    assert sum(p == q for p, q in zip(a.path, a.path[1:])) > 0  # stays among them


def test_the_c_engine_follows_numpy_through_a_dynamic_obstacle():
    require_native()
    free = np.ones((12, 12), dtype=bool)
    ra, fa, ia = block_ahead_and_finish(BNNPlanner(GridMap(free), start=(0, 11), engine="c"),
                                        moves=4, width=3, depth=2)
    rb, fb, ib = block_ahead_and_finish(BNNPlanner(GridMap(free), start=(0, 11), engine="numpy"),
                                        moves=4, width=3, depth=2)
    assert ia == ib and np.array_equal(fa, fb)
    _same_plan(ra, rb)


def test_an_unknown_or_missing_engine_is_an_error(monkeypatch):
    from gbnn_mission.planner import bnn
    with pytest.raises(ParameterError, match="engine 'fortran' is unknown"):
        ShuntingNetwork((2, 2), BNNParams(), engine="fortran")
    monkeypatch.setattr(bnn, "_native_step", lambda: (None, "the C kernels were not built"))
    with pytest.raises(PlanningError, match="engine 'c' is not available: the C kernels were not built"):
        ShuntingNetwork((2, 2), BNNParams(), engine="c")
    assert ShuntingNetwork((2, 2), BNNParams()).engine == "numpy"  # auto: numpy, as without C
    r = plan_grid(GridMap.from_file(EXAMPLES / "pocket-12.map"))
    check_bnn_plan(r)
