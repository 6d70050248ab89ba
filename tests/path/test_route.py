"""The route of a plan: transits pulled taut, collinear legs merged (gbnn_mission/path/route.py)."""

import numpy as np

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.path.route import build_route, route_clear, turn_angles
from gbnn_mission.planner import plan
from gbnn_mission.planner.result import MOVE_KINDS
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.checkers import check_plan, check_track_covers
from tests.conftest import bundled_grid_maps, shared_grid_maps
from tests.planner.test_fast import random_maps


def test_open_water_lanes_have_two_vertices_per_lane_and_no_diagonal():
    g = GridMap(np.ones((12, 9), bool), start=(0, 0))
    r = plan(g, sweep="lanes")
    check_plan(r)
    d = np.diff(r.path, axis=0)
    assert not np.any(np.all(d != 0, axis=1))
    route = build_route(r.path, r.kinds, r.free)
    assert len(route.cells) == 2 * 9 and route.length == 9 * 11 + 8
    assert not route.transit.any()


def test_transit_runs_are_pulled_and_sweeping_legs_kept():
    path = np.array([[0, 0], [0, 1], [0, 2], [1, 3], [2, 4], [3, 4], [3, 3]])
    kinds = ["rule", "rule", "landscape", "landscape", "rule", "rule"]
    free = np.ones((5, 4), bool)
    r = build_route(path, kinds, free)
    assert r.cells.tolist() == [[0, 0], [0, 2], [2, 4], [3, 4], [3, 3]]
    assert r.transit.tolist() == [False, True, False, False]
    # a veto keeps the transit cell by cell
    r2 = build_route(path, kinds, free, leg_ok=lambda a, b: False)
    assert r2.cells.tolist() == [[0, 0], [0, 2], [2, 4], [3, 4], [3, 3]]  # (1,3) is collinear
    assert len(r2.path_index) == len(r2.cells)


def test_transit_goes_round_an_obstacle():
    free = np.ones((7, 7), bool)
    free[2:5, 3] = False  # a wall between (0, 3) and (6, 3)
    path = np.array([[0, 3], [1, 4], [2, 5], [3, 5], [4, 5], [5, 4], [6, 3]])
    r = build_route(path, ["landscape"] * 6, free)
    assert route_clear(r.cells, free)
    blocked = free.copy()
    blocked[5, 3] = False
    assert not route_clear(r.cells, blocked)


def test_turn_angles():
    a = turn_angles(np.array([[0, 0], [0, 2], [1, 2], [1, 0], [1, -1]]))
    assert np.allclose(a, [np.pi / 2, np.pi / 2, 0.0])


def test_lanes_shorter_than_paper_on_shared_maps():
    for path in shared_grid_maps():
        g = GridMap.from_file(path)
        lanes, paper = plan(g, sweep="lanes"), plan(g, sweep="paper")
        rl = build_route(lanes.path, lanes.kinds, lanes.free)
        rp = build_route(paper.path, paper.kinds)
        assert lanes.covered_cells == paper.covered_cells
        assert rl.length <= rp.length + 1e-9, path.name
        assert len(rl.cells) <= len(rp.cells) * 1.15, path.name


def test_a_frontier_cell_reached_by_a_transit_stays_on_the_track():
    # the escape enters the uncovered (2, 0) diagonally, then a new escape leaves it
    path = np.array([[0, 2], [1, 1], [2, 0], [1, 0], [0, 0]])
    kinds = ["landscape"] * 4
    r = build_route(path, kinds, np.ones((3, 3), bool), overlaps=[True, False, True, True])
    assert [2, 0] in r.cells.tolist()
    assert [2, 0] not in build_route(path, kinds, np.ones((3, 3), bool)).cells.tolist()


@pytest.mark.parametrize("path", shared_grid_maps() + bundled_grid_maps(), ids=lambda p: p.name)
def test_every_covered_cell_is_on_the_track(path):
    g = GridMap.from_file(path)
    r = plan(g, sweep="lanes")
    check_track_covers(build_route(r.path, r.kinds, r.free, overlaps=r.overlaps).cells, r.covered)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps())
def test_random_maps_every_covered_cell_on_the_pulled_track(grid):
    r = plan(grid, sweep="lanes")
    route = build_route(r.path, r.kinds, r.free, overlaps=r.overlaps)
    check_track_covers(route.cells, r.covered)
    assert route_clear(route.cells, r.free)


def test_legs_checked_together_give_the_route_of_legs_checked_one_by_one():
    """build_route checks pulled legs with ``leg_ok.many`` when it has it: the same route, with
    a veto of some legs and not others, and with stays (BNN) in the path."""
    rng = np.random.default_rng(3)
    free = np.ones((30, 30), bool)
    free[10:20, 12] = False
    g = GridMap(free, start=(0, 0))
    r = plan(g, sweep="lanes")
    path = np.repeat(r.path, rng.integers(1, 3, len(r.path)), axis=0)  # stays, as BNN makes
    moves = np.flatnonzero(np.any(np.diff(path, axis=0) != 0, axis=1))
    kinds = ["rule"] * (len(path) - 1)
    overlaps = [True] * (len(path) - 1)
    for m, k, o in zip(moves, r.kinds, r.overlaps):
        kinds[m], overlaps[m] = k, o

    def one(a, b):
        return bool((a[0] + b[1]) % 3)

    def batch(a, b):
        return [one(x, y) for x, y in zip(a, b)]
    batched = lambda a, b: one(a, b)  # noqa: E731
    batched.many = lambda a, b: np.array(batch(a, b))
    r1 = build_route(path, kinds, free, overlaps=overlaps, leg_ok=one)
    r2 = build_route(path, kinds, free, overlaps=overlaps, leg_ok=batched)
    r0 = build_route(path, kinds, free, overlaps=overlaps)
    assert r1.cells.tolist() == r2.cells.tolist() and r1.transit.tolist() == r2.transit.tolist()
    assert r1.path_index.tolist() == r2.path_index.tolist()
    assert len(r1.cells) > len(r0.cells)  # some legs were vetoed: the test checks something
    # overlaps as a numpy array or a tuple of bools: the same route
    r3 = build_route(path, tuple(kinds), free, overlaps=np.array(overlaps), leg_ok=one)
    assert r3.cells.tolist() == r1.cells.tolist()


# -- the route against the code it replaced (tests/path/reference_route.py) ------------------

def _same_route(a, b):
    assert a.cells.tolist() == b.cells.tolist()
    assert a.transit.tolist() == b.transit.tolist()
    assert a.path_index.tolist() == b.path_index.tolist()
    assert (a.cells.dtype, a.transit.dtype, a.path_index.dtype) == (b.cells.dtype, b.transit.dtype, b.path_index.dtype)


def _veto(a, b):
    return bool((a[0] * 7 + b[1]) % 4)


def _routes_both_ways(path, kinds, codes, passable, overlaps, *, leg_ok=None, see_through=None):
    """build_route with kind strings and with codes, against the reference: all the same."""
    from tests.path.reference_route import build_route as reference
    ref = reference(path, kinds, passable, overlaps=overlaps, leg_ok=leg_ok, see_through=see_through)
    for k in (kinds, codes):
        _same_route(build_route(path, k, passable, overlaps=overlaps, leg_ok=leg_ok,
                                see_through=see_through), ref)
    return ref


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps(), st.sampled_from(["paper", "lanes"]), st.integers(0, 2**31 - 1))
def test_random_plans_give_the_route_of_the_replaced_code(grid, sweep, seed):
    """Random maps, both sweeps, with the planner's codes and with strings; with vetoed legs,
    see-through cells, and BNN-like stays inserted: the same route as before, move for move."""
    r = plan(grid, sweep=sweep, engine="c")
    assert r.kind_codes is not None  # the C planner hands its codes over
    passable = r.free if sweep == "lanes" else None
    codes, overlaps = r.move_kind_codes, r.move_overlaps
    _routes_both_ways(r.path, r.kinds, codes, passable, r.overlaps)
    _routes_both_ways(r.path, r.kinds, codes, passable, overlaps, leg_ok=_veto, see_through=~r.free)
    _routes_both_ways(r.path, r.kinds, codes, r.free, None)
    rng = np.random.default_rng(seed)
    rep = rng.integers(1, 3, len(r.path))
    path = np.repeat(r.path, rep, axis=0)  # stays, as BNN makes: the move that leaves keeps its kind
    at = np.cumsum(rep)[:-1] - 1
    kc = np.zeros(len(path) - 1, np.uint8)
    ov = np.ones(len(path) - 1, bool)
    kc[at], ov[at] = codes, overlaps
    kinds = [MOVE_KINDS[k] for k in kc.tolist()]
    _routes_both_ways(path, kinds, kc, r.free, ov.tolist(), leg_ok=_veto)
    _routes_both_ways(path, kinds, kc, None, ov)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.booleans())
def test_random_walks_and_jumps_give_the_route_of_the_replaced_code(seed, jumps):
    """Paths the planner does not make: random kinds on random 8-neighbour walks with stays, and
    (``jumps``) steps longer than a neighbour's (the cross and dot products decide there)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    steps = rng.integers(-1, 2, (n - 1, 2))
    if jumps:
        steps[rng.random(n - 1) < 0.1] *= rng.integers(2, 4)
    steps[rng.random(n - 1) < 0.2] = 0   # stays
    path = np.cumsum(np.r_[[[20, 20]], steps], axis=0)
    path -= path.min(axis=0)
    free = np.ones((path[:, 1].max() + 1, path[:, 0].max() + 1), bool)
    codes = rng.choice(np.array([0, 0, 0, 1, 2, 3, 4], np.uint8), n - 1)
    kinds = tuple(MOVE_KINDS[k] for k in codes.tolist())
    overlaps = rng.random(n - 1) < 0.8
    for passable in (None, free):
        _routes_both_ways(path, kinds, codes, passable, overlaps)
        _routes_both_ways(path, kinds, codes, passable, None, leg_ok=_veto, see_through=~free)
