"""build_route given the path's steps and step codes made already (the plan's) gives the route it
makes from the path alone (gbnn_mission/path/route.py)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.path.route import build_route
from gbnn_mission.planner.result import unit_step_codes
from tests.path.test_route import _same_route, _veto


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.booleans())
def test_steps_given_give_the_same_route(seed, jumps):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    steps = rng.integers(-1, 2, (n - 1, 2))
    if jumps:   # steps longer than a neighbour's: no step codes
        steps[rng.random(n - 1) < 0.1] *= rng.integers(2, 4)
    steps[rng.random(n - 1) < 0.2] = 0   # stays
    path = np.cumsum(np.r_[[[20, 20]], steps], axis=0)
    path -= path.min(axis=0)
    free = np.ones((path[:, 1].max() + 1, path[:, 0].max() + 1), bool)
    codes = rng.choice(np.array([0, 0, 0, 1, 2, 3, 4], np.uint8), n - 1)
    d = path[1:] - path[:-1]
    for passable, leg_ok in ((None, None), (free, None), (free, _veto)):
        kw = dict(overlaps=rng.random(n - 1) < 0.8, leg_ok=leg_ok, see_through=~free)
        _same_route(build_route(path, codes, passable, steps=(d, unit_step_codes(d)), **kw),
                    build_route(path, codes, passable, **kw))
