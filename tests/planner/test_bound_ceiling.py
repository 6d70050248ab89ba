"""The upper bound's start for covered cells (kernels.c replay: the ceiling) when the weights sum to
1 or more: a covered cell's s can then reach 1, where g(s) is 1, above beta sum W, so the ceiling
is 1. With beta sum W as the ceiling there (before), the C engine's bounds certified moves the
landscape does not make, and its plans left numba's on these parameters."""

import numpy as np
import pytest

from gbnn_mission.planner.fast import FastGBNNPlanner
from gbnn_mission.planner.params import GBNNParams
from tests.native.conftest import require_native
from tests.planner.test_bounds import blocks, bounds, planner_at
from tests.planner.test_fast import assert_same_plan

#: sum W >= 1 > beta sum W (the paper's parameters have sum W = 0.61)
PARAMS = [GBNNParams(beta=0.25, alpha=1.2, c=0.1), GBNNParams(beta=0.2, alpha=0.8, c=0.1)]


@pytest.fixture(autouse=True)
def _native():
    require_native()


@pytest.mark.parametrize("params", PARAMS, ids=["sum-1.57", "sum-2.61"])
def test_weights_summing_past_1_keep_the_upper_bound_above(params):
    assert params.weight_sum() >= 1.0 > params.beta * params.weight_sum()
    p = planner_at(blocks(40, 12, 3), 700, params=params)
    exact = p.landscape_at()
    for box, history in (((0, 40, 0, 40), 5), ((5, 30, 8, 33), 12), ((10, 20, 10, 20), 2)):
        lo, hi = bounds(p, box, history)
        inner = exact[box[0]:box[1], box[2]:box[3]]
        assert np.all(lo <= inner) and np.all(inner <= hi), (box, history)


@pytest.mark.parametrize("params", PARAMS, ids=["sum-1.57", "sum-2.61"])
@pytest.mark.parametrize("seed", [1, 2])
def test_weights_summing_past_1_give_numbas_plan(params, seed):
    grid = blocks(80, 30, seed)
    assert_same_plan(FastGBNNPlanner(grid, engine="c", params=params).run(),
                     FastGBNNPlanner(grid, engine="numba", params=params).run())
