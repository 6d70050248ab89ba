"""The water a changed track leaves (path/swath_update.py), against the water less the whole swath
of the changed track: passes inserted as detours, transits replaced, waypoints moved by under
2 cm, a launch leg added; and the lanes' and split legs' proofs that a lost leg's water is swept."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from gbnn_mission.path.swath import ROUNDING_M, SWATH_CHUNK, swath, unswept
from gbnn_mission.path.swath_long import polygons_of
from gbnn_mission.path.swath_update import alongside, left_after, legs_of, off_lanes


def lanes(w: float, h: float, s: float) -> np.ndarray:
    """A boustrophedon over the box (0, 0, w, h): lanes along v through the cells' centres, a
    spacing s apart, each lane's ends at the first and last centre."""
    xs = (np.arange(int(w // s)) + 0.5) * s
    y0, y1 = 0.5 * s, (int(h // s) - 0.5) * s
    pts = []
    for k, x in enumerate(xs):
        pts += [(x, y0), (x, y1)] if k % 2 == 0 else [(x, y1), (x, y0)]
    return np.asarray(pts, float)


@st.composite
def changes(draw):
    """Water (a box less an island and an obstacle), a lane track over it, and that track changed:
    a detour out of a lane's middle, a transit replaced by a pass out to the edge, a vertex moved
    by under 2 cm, a launch leg before the first vertex, a vertex cut out (the water of its two
    legs only they swept comes back)."""
    s = draw(st.floats(1.0, 6.0))
    w, h = draw(st.floats(8 * s, 30 * s)), draw(st.floats(8 * s, 30 * s))
    water = box(0, 0, w, h)
    cx, cy = draw(st.floats(0.3, 0.7)), draw(st.floats(0.3, 0.7))
    water = water.difference(shapely.Point(cx * w, cy * h).buffer(draw(st.floats(0.5, 2.5)) * s))
    before = lanes(w, h, s)
    after = before.copy()
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kinds = draw(st.sets(st.sampled_from(["detour", "transit", "nudge", "launch", "cut"]), min_size=1))
    gone = []
    if "detour" in kinds:   # out of lane k's middle to a point beside it and back
        k = 2 * int(rng.integers(0, len(after) // 2))
        a, b = after[k], after[k + 1]
        x = a + (b - a) * rng.uniform(0.2, 0.8)
        y = x + np.array([rng.uniform(-1.5, 1.5) * s, 0.0])
        gone.append([a, b])
        after = np.insert(after, k + 1, [x, y, x], axis=0)
    if "transit" in kinds and len(after) > 3:   # a transit between two lane ends out to the edge
        k = 2 * int(rng.integers(0, (len(after) - 1) // 2)) + 1
        if k + 1 < len(after) and after[k, 0] != after[k + 1, 0]:
            a, b = after[k], after[k + 1]
            edge = h if a[1] > h / 2 else 0.0
            mid = np.array([(a[0] + b[0]) / 2, edge + (-0.4 if edge else 0.4) * s])
            gone.append([a, b])
            after = np.insert(after, k + 1, [mid], axis=0)
    moved = 0.0   # the length of the legs at a vertex moved by under 2 cm
    if "nudge" in kinds:
        k = int(rng.integers(0, len(after)))
        ang = rng.uniform(0, 2 * math.pi)
        after[k] = after[k] + 0.019 * np.array([math.cos(ang), math.sin(ang)])
        moved = sum(float(np.hypot(*(after[j + 1] - after[j]))) for j in (k - 1, k) if 0 <= j < len(after) - 1)
    if "cut" in kinds and len(after) > 4:
        after = np.delete(after, int(rng.integers(1, len(after) - 1)), axis=0)
    if "launch" in kinds:
        after = np.vstack([[rng.uniform(-2 * s, w + 2 * s), -rng.uniform(0, 3 * s)], after])
    return water, before, after, s, np.asarray(gone, float).reshape(-1, 2, 2), moved


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes())
def test_the_water_a_changed_track_leaves_is_the_water_less_its_whole_swath(case):
    water, before, after, s, gone, moved = case
    r = s / 2 + ROUNDING_M
    was = polygons_of(unswept(before, water, s))
    got = left_after(was, before, after, water, r, SWATH_CHUNK, gone=gone, close=0.02)
    left = shapely.multipolygons(got) if len(got) else shapely.Polygon()
    assert left.is_valid
    whole = unswept(after, water, s)
    # the two differ by the polygons of round ends (each a 32-gon: 2 % of a disc between two of
    # them at most) where a run of legs ends, and where a vertex moved by under 2 cm by the band
    # between its legs' swaths before and after (2 cm at the vertex, none at their far ends)
    changed = len(gone) + 8
    slack = changed * 0.02 * r * r + 0.02 * (moved + 4 * r) + 1e-9
    assert left.area == pytest.approx(whole.area, abs=slack)
    assert shapely.intersection(left, swath(after, s)).area <= slack
    assert shapely.difference(left, water).area <= 1e-9


def test_a_leg_split_end_to_end_lies_alongside_its_pieces():
    lost = np.array([[[0.0, 0.0], [10.0, 0.0]], [[0.0, 5.0], [10.0, 5.0]]])
    near = np.array([[[0.0, 0.0], [4.0, 0.0]], [[4.0, 0.0], [4.0, 3.0]], [[4.0, 0.0], [10.0, 0.0]],
                     [[0.0, 5.0], [4.0, 5.0]], [[6.0, 5.0], [10.0, 5.0]]])   # a gap in the second
    at = np.array([0, 0, 0, 1, 1])
    assert alongside(lost, at, near, 0.02).tolist() == [0]


def test_a_transit_over_whole_lanes_is_held_by_them_and_its_ends_are_not():
    s, r = 2.0, 1.0 + ROUNDING_M
    lanes_ = np.array([[[x, 0.0], [x, 50.0]] for x in np.arange(0.5, 20, 1.0) * s])
    across = np.array([[[5.0, 25.0], [31.0, 25.0]]])   # over lanes 2..15, well inside their spans
    assert off_lanes(across, lanes_, r) == []
    # a transit from a lane's end: its round end there passes the lane's rectangle
    from_end = np.array([[[5.0, 50.0], [9.0, 50.0]]])
    off = off_lanes(from_end, lanes_, r)
    assert off and all(k == 0 for k, _, _ in off)
    # no lanes: the whole span of u
    assert off_lanes(across, np.zeros((0, 2, 2)), r) == [(0, 5.0 - r, 31.0 + r)]


def test_lanes_held_water_comes_back_where_they_do_not():
    """A transit replaced where no lane sweeps beside it: its water comes back."""
    s = 2.0
    water = box(0, 0, 20, 12)
    before = np.array([[1.0, 1.0], [1.0, 11.0], [19.0, 11.0], [19.0, 1.0]])
    after = np.array([[1.0, 1.0], [1.0, 11.0], [19.0, 1.0]])   # the top transit replaced by a diagonal
    r = s / 2 + ROUNDING_M
    got = left_after(polygons_of(unswept(before, water, s)), before, after, water, r, SWATH_CHUNK)
    whole = unswept(after, water, s).area
    assert whole > unswept(before, water, s).area + 10.0   # much came back
    # to the polygons of round ends (2 % of a disc between two 32-gons at most)
    assert shapely.multipolygons(got).area == pytest.approx(whole, abs=0.02 * r * r)
    assert legs_of(after).shape == (2, 2, 2)
