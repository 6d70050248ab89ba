"""The run's cache of faithful plans (tests/planner/conftest.py) gives the plan the planner makes,
and never one made from another input or by other code."""

import numpy as np

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner.gbnn import plan_grid
from tests.conftest import EXAMPLES
from tests.planner.conftest import FaithfulPlans


def _same(a, b):
    assert np.array_equal(a.path, b.path) and a.kinds == b.kinds and a.deadlocks == b.deadlocks
    assert np.array_equal(a.covered, b.covered) and a.params == b.params


def test_a_cached_plan_is_plan_grids_and_is_keyed_by_input_and_code(tmp_path):
    cache = FaithfulPlans(tmp_path)
    src = EXAMPLES / "pocket-12.map"
    first = cache.get(src)
    _same(first, plan_grid(GridMap.from_file(src)))
    assert len(list(tmp_path.glob("*.pickle"))) == 1
    _same(cache.get(src), first)                      # read back: the same plan
    assert len(list(tmp_path.glob("*.pickle"))) == 1
    # the same name, another map: planned again, not read
    other = tmp_path / "pocket-12.map"
    other.write_text(src.read_text().replace("S.", ".S", 1))  # another start
    _same(cache.get(other), plan_grid(GridMap.from_file(other)))
    assert len(list(tmp_path.glob("*.pickle"))) == 2
    cache.get(src, sweep="lanes")                     # another argument
    assert len(list(tmp_path.glob("*.pickle"))) == 3
    cache.code = "other code"                         # an edit of the package
    cache.get(src)
    assert len(list(tmp_path.glob("*.pickle"))) == 4
