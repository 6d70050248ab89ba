"""PlanResult: the planner's codes and the arrays derived from its tuples, and the metrics read
from them against the formulas they replaced (gbnn_mission/planner/result.py)."""

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import plan
from gbnn_mission.planner.result import MOVE_KINDS, PlanResult, count_turns, unit_step_codes
from tests.conftest import bundled_grid_maps


def _without_codes(r: PlanResult) -> PlanResult:
    """The same result as a planner that keeps only the tuples gives it."""
    return dataclasses.replace(r, kind_codes=None, overlap_flags=None)


def _old_turns(path):   # result.count_turns before the step codes
    if len(path) < 3:
        return 0
    d = np.diff(path, axis=0)
    d = d[np.any(d != 0, axis=1)]
    if len(d) < 2:
        return 0
    return int(np.count_nonzero(np.any(d[1:] != d[:-1], axis=1)))


def _old_figures(r: PlanResult) -> dict:   # the formulas metrics() and path_metrics used
    d = np.diff(r.path, axis=0)
    return {"turns": _old_turns(r.path), "overlap_steps": int(sum(r.overlaps)),
            "template_moves": sum(1 for k in r.kinds if k == "template"),
            "stays": int(np.count_nonzero(np.all(r.path[1:] == r.path[:-1], axis=1))) if len(r.path) > 1 else 0,
            "diagonal": int(np.count_nonzero(np.all(d != 0, axis=1))) if len(d) else 0}


def _figures(r: PlanResult) -> dict:
    m = r.metrics()
    return {"turns": m["turns"], "overlap_steps": m["overlap_steps"], "template_moves": m["template_moves"],
            "stays": m["stays"], "diagonal": r.diagonal_steps}


def test_the_c_planner_hands_over_its_codes_and_they_are_its_kinds():
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    r = plan(g, engine="c", sweep="lanes")
    assert r.kind_codes is not None and r.kind_codes.dtype == np.uint8
    assert tuple(MOVE_KINDS[k] for k in r.kind_codes.tolist()) == r.kinds
    assert r.overlap_flags.tolist() == list(r.overlaps)
    bare = _without_codes(r)
    assert np.array_equal(bare.move_kind_codes, r.move_kind_codes)
    assert np.array_equal(bare.move_overlaps, r.move_overlaps)
    assert bare.metrics() == r.metrics() and r.metrics()["template_moves"] > 0
    assert _figures(r) == _old_figures(r)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 0.2, 0.6]), st.booleans())
def test_metrics_are_the_replaced_formulas_on_random_paths(seed, stay_rate, jumps):
    """Random 8-neighbour walks with stays (BNN's waits) and, with ``jumps``, longer steps (no
    step codes then): turns, stays, overlaps, template moves and diagonals as before, with the
    codes given and derived from the tuples."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 200))
    steps = rng.integers(-1, 2, (n - 1, 2))
    steps[rng.random(n - 1) < stay_rate] = 0
    if jumps and n > 1:
        steps[rng.integers(0, n - 1)] = (2, -3)
    path = np.cumsum(np.r_[[[0, 0]], steps], axis=0).astype(np.int64)
    codes = rng.integers(0, len(MOVE_KINDS), n - 1).astype(np.uint8)
    overlaps = rng.random(n - 1) < 0.5
    free = np.ones((3, 3), bool)
    r = PlanResult(path=path, kinds=tuple(MOVE_KINDS[k] for k in codes.tolist()),
                   overlaps=tuple(overlaps.tolist()), free=free, covered=free, reachable=free,
                   deadlocks=(), activity=None, activity_step=0, planning_seconds=0.0,
                   kind_codes=codes, overlap_flags=overlaps)
    assert (r.step_codes is None) == (jumps and n > 1 and bool(np.any(np.abs(steps) > 1)))
    assert _figures(r) == _old_figures(r) == _figures(_without_codes(r))
    assert count_turns(path) == _old_turns(path) == count_turns(path.tolist())


def test_step_codes_name_each_neighbour_once():
    d = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    c = unit_step_codes(d)
    assert sorted(c.tolist()) == list(range(-4, 5)) and c[4] == 0   # (0, 0): a stay
    diagonal = np.all(d != 0, axis=1)
    assert ((c % 2 == 0) & (c != 0)).tolist() == diagonal.tolist()
    assert unit_step_codes(np.array([[0, 2]])) is None
    assert unit_step_codes(np.zeros((0, 2), np.int64)).tolist() == []


def test_overlaps_of_numpy_bools_are_read_too():
    free = np.ones((2, 2), bool)
    r = PlanResult(path=np.array([[0, 0], [0, 1], [1, 1]]), kinds=("rule", "template"),
                   overlaps=(np.bool_(True), np.bool_(False)), free=free, covered=free,
                   reachable=free, deadlocks=(), activity=None, activity_step=0, planning_seconds=0.0)
    assert r.move_overlaps.tolist() == [True, False] and r.overlap_steps == 1
    assert r.move_kind_codes.tolist() == [0, 1] and r.metrics()["template_moves"] == 1


def test_lazy_kinds_are_the_tuple_they_stand_for_and_cost_nothing_unread():
    import pickle

    from gbnn_mission.planner.result import LazyTuple
    codes = np.array([0, 2, 2, 4, 1], dtype=np.uint8)
    kinds = LazyTuple(codes, MOVE_KINDS)
    assert len(kinds) == 5 and kinds._tuple is None  # its length reads the array alone
    want = tuple(MOVE_KINDS[k] for k in codes.tolist())
    assert kinds == want and want == kinds and kinds != want[:-1]
    assert kinds[1] == "landscape" and kinds[-1] == "template" and kinds[1:3] == want[1:3]
    assert kinds.count("landscape") == 2 and list(kinds) == list(want) and hash(kinds) == hash(want)
    assert pickle.loads(pickle.dumps(kinds)) == want
    flags = LazyTuple(np.array([True, False]))
    assert flags == (True, False) and flags != (True, True) and (flags == [True, False]) is False
