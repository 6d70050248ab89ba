"""The BNN baseline's network step in C (gbnn_mission/native/bnn.c, through planner/bnn.py):
numpy's bits in every exp mode, and recomputing only what can change loses none."""

import dataclasses
import math

import numpy as np
import pytest

from gbnn_mission.planner import bnn
from gbnn_mission.planner.bnn import BNNParams, ShuntingNetwork
from tests.native.conftest import require_native


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _c_exp(kind, fn, v: np.ndarray) -> np.ndarray:
    lib = bnn.native.library()
    out = np.empty_like(v)
    assert lib.gbnn_bnn_exp(v.size, v.ctypes.data, out.ctypes.data, kind, fn) == 0
    return out


def _network_arguments() -> np.ndarray:
    """exp's arguments in the network, lam * -h (lam from A to A + E + 4.78 B), not the probe's."""
    rng = np.random.default_rng(2024)
    return -rng.uniform(20.0, 125.0, 1_000_000) * 0.005


def test_the_exp_chosen_is_numpys_on_the_networks_arguments():
    require_native()
    step, why = bnn._native_step()
    assert step is not None, why
    v = _network_arguments()
    if step.exp_kind is None:  # numpy computes it itself: nothing to compare
        assert bnn._choose_exp(bnn.native.library(), v) == (None, None)
        return
    assert np.array_equal(_bits(_c_exp(step.exp_kind, step.exp_fn, v)), _bits(np.exp(v)))
    if bnn._numpy_vec8_exp() is not None and bnn.native.library().gbnn_bnn_vec8_usable():
        assert step.exp_kind == bnn._EXP_VEC8  # numpy's own where it has one


def test_an_exp_that_is_not_numpys_is_not_chosen(monkeypatch):
    require_native()
    lib = bnn.native.library()
    monkeypatch.setattr(bnn, "_numpy_vec8_exp", lambda: None)  # only the C library's exp is left
    kind, fn = bnn._choose_exp(lib, bnn._exp_probe())
    v = _network_arguments()
    libm = _c_exp(bnn._EXP_LIBM, None, v)
    if kind == bnn._EXP_LIBM:  # numpy calls the C library's exp here
        assert np.array_equal(_bits(libm), _bits(np.exp(v)))
    else:  # it differs from numpy's (with AVX-512, SVML's) in the last bit on a few per cent
        assert (kind, fn) == (None, None)
        differ = np.count_nonzero(_bits(libm) != _bits(np.exp(v)))
        assert differ > 0 and np.max(np.abs(libm - np.exp(v)) / np.exp(v)) < 3e-16
        assert all(math.exp(a) == b for a, b in zip(v[:100], libm[:100]))  # it is glibc's


def _modes():
    """The C network's exp modes that run here: (name, exp kind, function address)."""
    step, why = bnn._native_step()
    assert step is not None, why
    lib = bnn.native.library()
    modes = [("numpy's exp between two C calls", None, None)]
    if step.exp_kind is not None:
        modes.append(("chosen", step.exp_kind, step.exp_fn))
    if bnn._choose_exp(lib, bnn._exp_probe())[0] == bnn._EXP_LIBM:
        modes.append(("C library's", bnn._EXP_LIBM, None))
    return modes


def _c_network(shape, p, kind, fn) -> ShuntingNetwork:
    net = ShuntingNetwork(shape, p, engine="c")
    net._c = dataclasses.replace(net._c, exp_kind=kind, exp_fn=fn)
    return net


def test_every_exp_mode_gives_numpys_network():
    require_native()
    p = BNNParams()
    rng = np.random.default_rng(5)
    I = rng.choice([0.0, p.E, -p.E], size=(23, 31), p=[.6, .3, .1])
    for name, kind, fn in _modes():
        c, n = _c_network(I.shape, p, kind, fn), ShuntingNetwork(I.shape, p, engine="numpy")
        for _ in range(30):
            c.advance(I, p.move_time)
            n.advance(I, p.move_time)
            assert np.array_equal(_bits(c.x), _bits(n.x)), name


def test_recomputing_only_what_can_change_gives_numpys_bits():
    """Random changes of I, of x from outside (a new array, or the array changed in place),
    steps of another length, between advances: each time the same bits as numpy, which
    recomputes every cell. The covered part relaxes to fixed points, so cells are skipped."""
    require_native()
    p = BNNParams()
    rng = np.random.default_rng(11)
    shape = (26, 40)
    I = np.zeros(shape)
    I[rng.random(shape) < 0.05] = -p.E
    I[:, 30:] = p.E  # an uncovered band; the rest covered or obstacle
    c, n = ShuntingNetwork(shape, p, engine="c"), ShuntingNetwork(shape, p, engine="numpy")
    skipped = 0
    for it in range(300):
        op = rng.integers(6) if it >= 100 else 0
        if op == 1:  # the vehicle covers a cell (as BNNPlanner._after_move), or a new obstacle
            y, x = rng.integers(shape[0]), rng.integers(shape[1])
            I[y, x] = rng.choice([0.0, -p.E])
        elif op == 2:  # a new x from outside
            x = c.x.copy()
            x[rng.integers(shape[0]), rng.integers(shape[1])] = rng.uniform(-1, 1)
            c.x, n.x = x, x.copy()
        elif op == 3:  # the array changed in place
            y, x, v = rng.integers(shape[0]), rng.integers(shape[1]), rng.uniform(-1, 1)
            c.x[y, x] = n.x[y, x] = v
        if op == 4:  # a step of another length, then back to dt
            c.step(I, 0.003)
            n.step(I, 0.003)
        else:
            c.advance(I, p.move_time)
            n.advance(I, p.move_time)
        assert np.array_equal(_bits(c.x), _bits(n.x)), (it, op)
        skipped += int(np.count_nonzero(c._lo > c._hi))  # rows where nothing changed
    assert skipped > 0


def test_the_step_refuses_an_exp_it_cannot_run_and_a_far_neighbour():
    require_native()
    p = BNNParams()
    net = _c_network((3, 4), p, bnn._EXP_VEC8, None)  # no function to call
    with pytest.raises(bnn.PlanningError, match="gbnn_bnn_advance failed"):
        net.advance(np.full((3, 4), p.E), p.move_time)
    assert not net.x.any()
    net = ShuntingNetwork((3, 4), p, engine="c")
    if net._c.exp_kind is not None:
        net._dx[0] = 2  # a neighbour two cells away would read outside the pad
        with pytest.raises(bnn.PlanningError, match="failed"):
            net.advance(np.full((3, 4), p.E), p.move_time)
        assert not net.x.any()


def test_a_copied_or_pickled_planner_binds_its_own_arrays():
    import copy
    import pickle

    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner.bnn import BNNPlanner
    from tests.conftest import EXAMPLES
    require_native()
    a = BNNPlanner(GridMap.from_file(EXAMPLES / "pocket-12.map"), engine="c")
    for _ in range(40):
        a.step()
    b, c = copy.deepcopy(a), pickle.loads(pickle.dumps(a))
    assert b.net._ptrs[0] != a.net._ptrs[0] and b.net.engine == c.net.engine == "c"
    ra, rb, rc = a.run(), b.run(), c.run()  # each on its own buffers: the same plan
    want = BNNPlanner(GridMap.from_file(EXAMPLES / "pocket-12.map"), engine="numpy").run()
    for r in (ra, rb, rc):
        assert np.array_equal(r.path, want.path)
