"""Escapes past the work budget decided by bounds of their capped windows' landscape (native/driver.c
gbnn_run, kernels.c gbnn_escape_capped): the C loop tries a capped window on bounds when it is taken
near the frontier (fast.CAPPED_BOUND_LEFT) and replays it only when they do not decide, while the
Python loop (run with max_steps) and the numba engine replay every window. The plans must be the
same: the path, move kinds, overlaps and deadlock records."""

import numpy as np
import pytest

from gbnn_mission.planner import fast
from gbnn_mission.planner.fast import FastGBNNPlanner
from tests.native.conftest import require_native
from tests.planner.test_bounds import blocks
from tests.planner.test_fast import assert_same_plan


@pytest.fixture(autouse=True)
def _native():
    require_native()


class Counts:
    """The C loop's capped escapes: moves decided by bounds (c_loop_seconds[5]) and windows
    replayed after the bounds did not decide (c_loop_seconds[6]), summed over the planners run."""

    def __init__(self, monkeypatch):
        self.moves = self.fallbacks = 0
        real = FastGBNNPlanner.run

        def counted(planner, *a, **k):
            out = real(planner, *a, **k)
            self.moves += int(planner.c_loop_seconds[5])
            self.fallbacks += int(planner.c_loop_seconds[6])
            return out
        monkeypatch.setattr(FastGBNNPlanner, "run", counted)


def _plans(grid, sweep, engines=("c", "python loop", "numba")):
    out = []
    for engine in engines:
        p = FastGBNNPlanner(grid, sweep=sweep, engine="c" if engine == "python loop" else engine, budget=0)
        out.append(p.run(max_steps=10**9) if engine == "python loop" else p.run())
    return out


@pytest.mark.parametrize("sweep", ["paper", "lanes"])
@pytest.mark.parametrize("case", ["default", "every window", "small windows", "loose bounds"])
def test_capped_escapes_on_bounds_make_the_replays_moves(monkeypatch, sweep, case):
    grid = blocks(120, 60, 11)
    if case == "every window":   # windows far from the frontier too, and their WINDOW returns
        monkeypatch.setattr(fast, "CAPPED_BOUND_LEFT", 10**6)
    if case == "small windows":  # many windows per escape, each tried on bounds
        monkeypatch.setattr(fast, "CAPPED_BOUND_LEFT", 10**6)
        monkeypatch.setattr(fast, "CAP_MARGIN", 12)
        monkeypatch.setattr(fast, "CAP_HISTORY", 30)
    if case == "loose bounds":   # the bounds seldom decide: windows replayed part way through
        monkeypatch.setattr(fast, "CAPPED_BOUND_LEFT", 10**6)
        for name, value in (("BOUND_MARGIN", 1), ("BOUND_SLOPE", 0.1), ("BOUND_HISTORY", 1), ("BOUND_TRIES", 0)):
            monkeypatch.setattr(fast, name, value)
    counts = Counts(monkeypatch)
    c, python_loop, numba = _plans(grid, sweep)
    assert_same_plan(c, python_loop)
    assert_same_plan(c, numba)
    assert counts.moves > 0
    if case == "loose bounds":
        assert counts.fallbacks > 10


def test_without_capped_bounds_the_c_loop_replays_every_window(monkeypatch):
    grid = blocks(100, 45, 12)
    with_bounds = _plans(grid, "lanes", engines=("c",))[0]
    monkeypatch.setattr(fast, "CAPPED_BOUNDED", False)
    counts = Counts(monkeypatch)
    assert_same_plan(with_bounds, _plans(grid, "lanes", engines=("c",))[0])
    assert counts.moves == 0 and counts.fallbacks == 0


def test_capped_bounds_with_a_radius_2_landscape(monkeypatch):
    from gbnn_mission.planner.params import GBNNParams
    grid = blocks(80, 30, 13)
    monkeypatch.setattr(fast, "CAPPED_BOUND_LEFT", 10**6)
    counts = Counts(monkeypatch)
    params = GBNNParams(radius=2, c=0.1)
    plans = [FastGBNNPlanner(grid, engine=e, budget=0, params=params).run() for e in ("c", "numba")]
    assert_same_plan(*plans)
    assert counts.moves > 0
    assert np.array_equal(plans[0].path, plans[1].path)
