import math

import numpy as np
import pytest

from gbnn_mission.errors import ParameterError
from gbnn_mission.planner.landscape import (
    COVERED,
    OBSTACLE,
    UNCOVERED,
    UNREACHABLE,
    Landscape,
    external_input,
)
from gbnn_mission.planner.params import GBNNParams


def loop_update(x, state, p: GBNNParams):
    """Eq. 1-4 cell by cell, straight from the paper, as the reference."""
    h, w = x.shape
    out = np.zeros_like(x)
    for i in range(h):
        for j in range(w):
            s = 0.0
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if (di, dj) == (0, 0) or not (0 <= i + di < h and 0 <= j + dj < w):
                        continue
                    wij = math.exp(-p.alpha * (di * di + dj * dj))  # Eq. 3
                    s += wij * max(x[i + di, j + dj], 0.0)
            I = {UNCOVERED: p.E, OBSTACLE: -p.E}.get(state[i, j], 0.0)  # Eq. 4
            v = s + I
            out[i, j] = -1.0 if v < 0 else (p.beta * v if v < 1 else 1.0)  # Eq. 2
    return out


@pytest.mark.parametrize("seed", range(5))
def test_vectorised_update_matches_per_cell_loop(seed):
    rng = np.random.default_rng(seed)
    p = GBNNParams()
    state = rng.choice([UNCOVERED, COVERED, OBSTACLE], size=(7, 9), p=[0.3, 0.5, 0.2]).astype(np.uint8)
    net = Landscape(state.shape, p)
    net.x = rng.uniform(-1, 1, size=state.shape)
    ref = net.x.copy()
    I = external_input(state, p.E)
    for _ in range(4):
        net.update(I)
        ref = loop_update(ref, state, p)
        np.testing.assert_allclose(net.x, ref, rtol=1e-12, atol=1e-15)


def test_values_of_the_model():
    p = GBNNParams()
    state = np.full((3, 3), UNCOVERED, dtype=np.uint8)
    state[1, 1] = COVERED
    state[0, 0] = OBSTACLE
    net = Landscape(state.shape, p)
    net.update(external_input(state, p.E))
    assert net.x[2, 2] == 1.0 and net.x[0, 0] == -1.0 and net.x[1, 1] == 0.0
    net.update(external_input(state, p.E))
    # covered centre: beta * (3 orthogonal at 1 + 1 orthogonal... ) -- 4 orthogonal at 1, 3 diagonal at 1
    expect = p.beta * (4 * math.exp(-2) + 3 * math.exp(-4))
    assert net.x[1, 1] == pytest.approx(expect)
    assert p.covered_ceiling == pytest.approx(0.7 * (4 * math.exp(-2) + 4 * math.exp(-4)))
    assert p.choice_is_local  # c = 0.5 < 1 - 0.458


def test_unreachable_cells_do_not_excite():
    state = np.array([[UNREACHABLE, COVERED]], dtype=np.uint8)
    assert external_input(state, 100.0).tolist() == [[0.0, 0.0]]


def test_underflow_is_flushed_to_zero():
    p = GBNNParams()
    state = np.full((1, 500), COVERED, dtype=np.uint8)
    state[0, 0] = UNCOVERED
    net = Landscape(state.shape, p)
    I = external_input(state, p.E)
    for _ in range(500):
        net.update(I)
    x = net.x[0]
    pos = x[x > 0]
    assert pos.min() >= 1e-300  # no denormals
    assert x[-1] == 0.0  # far from the frontier the landscape is flat
    # the decay per cell away from the frontier is about beta * e^-2 ~ 0.095 on a 1-D strip
    assert x[5] / x[4] == pytest.approx(x[6] / x[5], rel=1e-6)


@pytest.mark.parametrize("kw, name", [
    (dict(beta=0), "beta"), (dict(beta=1.5), "beta"), (dict(alpha=-1), "alpha"),
    (dict(E=0.5), "E"), (dict(c=-0.1), "c"), (dict(radius=0), "radius"),
    (dict(c=float("nan")), "c"), (dict(beta="x"), "beta"),
])
def test_bad_parameters_are_named(kw, name):
    with pytest.raises(ParameterError, match=f"parameter {name}="):
        GBNNParams(**kw)


def test_radius_two_has_24_connections():
    assert len(GBNNParams(radius=2).weights()) == 24
