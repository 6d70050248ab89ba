"""Cell orders and their cuts: every cell in exactly one run, sizes rebalanced by duration."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import ParameterError
from gbnn_mission.fleet.partition import (
    even_counts,
    geodesic_distance,
    lane_order,
    rebalance,
    reweight,
    split_order,
    spread_seeds,
    tour_order,
    weighted_voronoi,
)


def random_mask(seed, shape=(12, 9)):
    return np.random.default_rng(seed).random(shape) < 0.7


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 6))
def test_runs_partition_the_cells(seed, n):
    todo = random_mask(seed)
    order = lane_order(todo)
    assert len(order) == todo.sum() and len({tuple(c) for c in order}) == len(order)
    if len(order) < n:
        return
    parts = split_order(order, even_counts(len(order), n), todo.shape)
    assert np.array_equal(np.sum(parts, axis=0), todo.astype(int))   # each cell in exactly one run
    sizes = [int(p.sum()) for p in parts]
    assert max(sizes) - min(sizes) <= 1


def test_lane_order_gives_bands_of_lanes():
    todo = np.ones((10, 8), bool)
    parts = split_order(lane_order(todo), [40, 40], todo.shape)
    assert parts[0][:, :4].all() and not parts[0][:, 4:].any()   # x 0..3 is one band, lanes along y


def test_tour_order_follows_the_path_then_the_rest():
    todo = np.ones((2, 3), bool)
    path = np.array([(2, 1), (2, 0), (1, 0), (2, 0)])
    order = tour_order(path, todo)
    assert [tuple(c) for c in order[:3]] == [(2, 1), (2, 0), (1, 0)]
    assert {tuple(c) for c in order[3:]} == {(0, 0), (0, 1), (1, 1)}


def test_rebalance_moves_cells_from_the_slow_part_and_keeps_the_sum():
    new = rebalance([100, 100], [200.0, 100.0])   # part 0 takes twice as long per cell
    assert sum(new) == 200 and new[0] < 100 < new[1]
    full = rebalance([100, 100], [200.0, 100.0], damping=1.0)
    assert full == [67, 133]                      # equal durations at fixed rates: 67 * 2 ~ 133
    assert rebalance([5, 5, 5], [10.0, 10.0, 10.0]) == [5, 5, 5]


def test_split_refuses_sizes_that_do_not_add_up():
    with pytest.raises(ParameterError, match="do not add up"):
        split_order(lane_order(np.ones((3, 3), bool)), [4, 4], (3, 3))


def test_geodesic_distance_goes_around_a_wall():
    free = np.ones((5, 5), bool)
    free[0:4, 2] = False                     # a wall at x = 2, open at the top row (y = 4)
    d = geodesic_distance(free, (0, 0))
    assert d[0, 1] == 1 and d[0, 3] == 11    # up 4, across 3 (x 0 -> 3), down 4
    assert np.isinf(d[1, 2])                 # the wall


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 4), st.lists(st.floats(0.5, 2.0), min_size=4, max_size=4))
def test_weighted_voronoi_partitions_the_cells(seed, n, w):
    free = random_mask(seed)
    free[0, :] = True                        # one row that joins every column
    from gbnn_mission.grid.moves import reachable_mask
    todo = reachable_mask(free, (0, 0))
    if todo.sum() < n:
        return
    seeds = spread_seeds(free, todo, n, (0, 0))
    assert len(set(seeds)) == n and all(todo[y, x] for x, y in seeds)
    parts = weighted_voronoi([geodesic_distance(free, s) for s in seeds], w[:n], todo)
    assert np.array_equal(np.sum(parts, axis=0), todo.astype(int))
    # with equal weights every seed is in its own part (distance 0 there)
    assert all(p[y, x] for (x, y), p in zip(seeds, parts)) or len(set(w[:n])) > 1


def test_reweight_shrinks_the_slow_part():
    w = reweight([1.0, 1.0], [300.0, 100.0])
    assert w[0] > 1.0 > w[1] and np.mean(w) == pytest.approx(1.0)


def test_freed_cells_go_to_the_nearest_share_or_the_nearest_vehicle():
    from gbnn_mission.fleet.partition import give_freed
    owner = np.full((3, 8), -1, np.int16)
    owner[:, :2] = 0
    owner[:, 6:] = 1
    freed = np.zeros(owner.shape, bool)
    freed[1, 2:6] = True
    got = give_freed(owner, freed, [0, 1], [None, None])
    assert got[1, 2:4].tolist() == [0, 0] and got[1, 4:6].tolist() == [1, 1]
    assert (owner[1, 2:6] == -1).all()  # a new array
    # vehicle 1 is out: its share is no one's, the freed cells go to vehicle 0
    assert (give_freed(owner, freed, [0], [None])[1, 2:6] == 0).all()
    # no share at all: each vehicle's own cell is its share first; off the grid it has none
    empty = np.full(owner.shape, -1, np.int16)
    got = give_freed(empty, freed, [0, 1], [(0, 1), (99, 1)])
    assert got[1, 0] == 0 and (got[1, 2:6] == 0).all()
    assert give_freed(empty, freed, [0, 1], [None, (99, 1)]) is None
