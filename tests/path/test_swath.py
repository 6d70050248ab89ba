"""The swept water (path/swath.py): the share against an independent computation, the edge stage's
legs inside the survey and clear of every grown obstacle, the swept water a replan starts from."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from gbnn_mission.path.swath import (ROUNDING_M, SWATH_CHUNK, EdgeOptions, SweptWater, complete_edges, sail_area,
                                     swath, swept_share, unswept)


def independent_share(track, water, spacing: float) -> float:
    """The share of ``water`` within half a spacing (+ the rounding allowance) of ``track``,
    built without shapely's line buffer: each leg's rectangle (its two sides offset along the
    normal) and a disc (a 256-gon) at each vertex, unioned."""
    r = spacing / 2 + ROUNDING_M
    p = np.asarray(track, float)
    shapes = []
    ang = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    for x, y in p:
        shapes.append(Polygon(np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang)])))
    for a, b in zip(p[:-1], p[1:]):
        d = b - a
        n = np.hypot(*d)
        if n == 0:
            continue
        nx, ny = -d[1] / n * r, d[0] / n * r
        shapes.append(Polygon([(a[0] + nx, a[1] + ny), (b[0] + nx, b[1] + ny),
                               (b[0] - nx, b[1] - ny), (a[0] - nx, a[1] - ny)]))
    swept = shapely.union_all(shapes)
    return shapely.intersection(water, swept).area / water.area


@st.composite
def surveys(draw):
    """A random survey (a jittered polygon) with island holes, minus a few obstacles, and a
    random track in it."""
    w = draw(st.floats(20, 120))
    h = draw(st.floats(20, 120))
    jit = draw(st.lists(st.floats(-0.2, 0.2), min_size=8, max_size=8))
    ring = [(0 + jit[0] * w, 0 + jit[1] * h), (w + jit[2] * w, 0 + jit[3] * h),
            (w + jit[4] * w, h + jit[5] * h), (0 + jit[6] * w, h + jit[7] * h)]
    outer = Polygon(ring).buffer(0)
    holes = []
    for cx, cy, r in draw(st.lists(st.tuples(st.floats(0.2, 0.8), st.floats(0.2, 0.8), st.floats(1, 6)), max_size=3)):
        holes.append(shapely.Point(cx * w, cy * h).buffer(r, quad_segs=4))
    survey = outer.difference(shapely.union_all(holes)) if holes else outer
    obstacles = [box(cx * w, cy * h, cx * w + a, cy * h + b) for cx, cy, a, b in draw(st.lists(
        st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(1, 15), st.floats(1, 15)), max_size=3))]
    water = survey.difference(shapely.union_all(obstacles)) if obstacles else survey
    n = draw(st.integers(2, 12))
    pts = draw(st.lists(st.tuples(st.floats(-0.1 * w, 1.1 * w), st.floats(-0.1 * h, 1.1 * h)),
                        min_size=n, max_size=n))
    spacing = draw(st.floats(1.0, 12.0))
    return water, np.asarray(pts, float), spacing


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(surveys())
# found by Hypothesis in a clean-clone run: subnormal coordinates made GEOS's buffer meet NaN
@example((box(0, 0, 20, 20), np.array([[0.0, 1.0], [0.0, 1.17129037e-182], [0.0, 3.90625e-3],
                                       [5.82160722e-201, 0.0]]), 1.0))
def test_swept_share_matches_an_independent_computation(case):
    water, track, spacing = case
    if water.is_empty or water.area < 1.0:
        return
    ours = swept_share(track, water, spacing)
    theirs = independent_share(track, water, spacing)
    # the two polygonal circles differ (shapely's 32-gon, the test's 256-gon): at most the area
    # between them at each vertex, 0.65 % of a disc of radius r
    r = spacing / 2 + ROUNDING_M
    slack = len(track) * 0.0065 * math.pi * r * r / water.area + 1e-9
    assert 0.0 <= ours <= 1.0
    assert ours == pytest.approx(theirs, abs=slack)



@st.composite
def long_tracks(draw):
    """A survey of :func:`surveys` and a boustrophedon over it, its lanes of many jittered vertices, long
    enough (over 4 pieces of :data:`SWATH_CHUNK` vertices) that :func:`unswept` buffers it in
    two halves on two threads."""
    water, _, spacing = draw(surveys())
    x0, y0, x1, y1 = water.bounds if not water.is_empty else (0, 0, 1, 1)
    n = draw(st.integers(4 * SWATH_CHUNK + 1, 5 * SWATH_CHUNK))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lanes = max(int((x1 - x0) / spacing) + 1, 2)
    per = -(-n // lanes)   # vertices along each lane, jittered across it
    u = np.repeat(x0 + (np.arange(lanes) + 0.5) * spacing, per)
    v = np.tile(np.r_[np.linspace(y0, y1, per), np.linspace(y1, y0, per)], lanes // 2 + 1)[:lanes * per]
    pts = np.column_stack([u + rng.normal(0, spacing / 20, len(u)), v])
    return water, pts, spacing, draw(st.booleans())


def check_unswept(water, track, spacing, with_swept, in_strips=False):
    """:func:`unswept` (the report's and the edge stage's, in pieces on two threads for a long
    track, taken off one after the other or, ``in_strips``, in strips across the lanes) against the whole
    track's swath intersected with the water: the same share to 1e-9 of the water, and the water
    less what is left is the swept water (the report's swath layer)."""
    if water.is_empty or water.area < 1.0:
        return
    swept = shapely.Point(water.centroid).buffer(3 * spacing) if with_swept else None
    left = unswept(track, water, spacing, swept=swept, in_strips=in_strips)
    assert left.is_valid
    whole = swept_share(track, water, spacing, swept=swept)
    assert 1.0 - left.area / water.area == pytest.approx(whole, abs=1e-9)
    done = swath(track, spacing) if swept is None else shapely.union(swath(track, spacing), swept)
    inside = shapely.intersection(water, done)
    assert shapely.difference(water, left).area == pytest.approx(inside.area, abs=1e-9 * water.area)
    assert shapely.intersection(left, done).area <= 1e-9 * water.area


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(surveys(), st.booleans())
def test_the_water_left_unswept_is_the_water_less_the_whole_swath(case, with_swept):
    check_unswept(*case, with_swept)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(long_tracks(), st.booleans())
def test_the_water_a_long_track_leaves_is_the_water_less_the_whole_swath(case, in_strips):
    check_unswept(*case, in_strips=in_strips)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(long_tracks(), st.integers(0, 2**32 - 1))
def test_a_long_track_that_sails_its_legs_again_leaves_the_same_water(case, seed):
    """Out-and-backs and legs sailed again (either way) are buffered once (path/swath_long.py
    ``distinct_runs``): the water left is the whole swath's, to the polygons of round ends."""
    water, track, spacing, _ = case
    rng = np.random.default_rng(seed)
    parts, i = [], 0
    while i < len(track) - 1:   # now and then the last few legs back and out again
        j = min(i + int(rng.integers(5, 60)), len(track) - 1)
        parts.append(track[i:j])
        k = int(rng.integers(1, 4))
        back = track[max(j - k, i):j + 1]
        parts += [back[::-1], back[1:]]
        i = j
    parts.append(track[-1:])
    track = np.vstack(parts)
    if water.is_empty or water.area < 1.0:
        return
    from gbnn_mission.path.swath_long import distinct_runs
    left = unswept(track, water, spacing)
    assert left.is_valid
    # a line's round end where the track turned back with a round join: the two polygonal
    # circles differ, at most by the area between a 32-gon and its circle at each
    r = spacing / 2 + ROUNDING_M
    slack = 2 * len(distinct_runs(track, SWATH_CHUNK)) * 0.0065 * math.pi * r * r
    assert left.area == pytest.approx(shapely.difference(water, swath(track, spacing)).area, abs=slack)
    assert shapely.intersection(left, swath(track, spacing)).area <= slack


def test_distinct_runs_buffer_each_leg_once():
    from gbnn_mission.path.swath_long import distinct_runs
    p = np.array([(0, 0), (0, 10), (1, 10), (0, 10), (0, 0), (0, 0), (2, 0), (2, 5)], float)
    lines = distinct_runs(p, 2)
    # (0,0)-(0,10), (0,10)-(1,10) once; back along them nothing; (0,0)-(0,0) no length; then on
    assert [shapely.get_coordinates(g).tolist() for g in lines] == [
        [[0, 0], [0, 10], [1, 10]], [[0, 0], [2, 0], [2, 5]]]
    # a long track of one point over and over sweeps its disc
    still = np.full((4 * SWATH_CHUNK + 5, 2), 5.0)
    water = box(0, 0, 10, 10)
    assert unswept(still, water, 2.0).area == pytest.approx(water.area - swath(still[:2], 2.0).area)

def test_swept_share_of_a_lane_and_of_nothing():
    water = box(0, 0, 100, 10)
    assert swept_share([(0, 5), (100, 5)], water, 10.0) == pytest.approx(1.0)
    assert swept_share([(0, 2.5), (100, 2.5)], water, 5.0) == pytest.approx(0.5 + ROUNDING_M / 10, rel=1e-6)
    assert swept_share([(50, 50)], water, 1.0) == 0.0


def _lanes(w: int, h: int, s: float):
    """A boustrophedon through the centres of a w x h grid of s-metre cells (grid metres)."""
    pts = []
    for x in range(w):
        ys = (0, h - 1) if x % 2 == 0 else (h - 1, 0)
        pts += [((x + 0.5) * s, (ys[0] + 0.5) * s), ((x + 0.5) * s, (ys[1] + 0.5) * s)]
    return np.asarray(pts)


@st.composite
def edge_cases(draw):
    """A rectangle of lanes whose survey edge is cut by a slanted line, with an obstacle inside."""
    s = draw(st.sampled_from([2.0, 4.0, 5.0, 10.0]))
    w, h = draw(st.integers(3, 9)), draw(st.integers(3, 12))
    top = draw(st.floats(0.0, 0.9)) * s
    slope = draw(st.floats(-0.3, 0.3))
    area = Polygon([(-draw(st.floats(0, 0.49)) * s, -draw(st.floats(0, 0.49)) * s), (w * s + 0.3 * s, -0.2 * s),
                    (w * s + 0.4 * s, h * s + top + slope * w * s), (-0.1 * s, h * s + top)]).buffer(0)
    ox, oy = draw(st.floats(1, w - 2)), draw(st.floats(1, h - 2))
    keep = box(ox * s, oy * s, ox * s + 0.6 * s, oy * s + 0.6 * s)
    return s, w, h, area, keep


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edge_cases())
def test_every_leg_the_edge_stage_makes_stays_inside_and_clear(case):
    s, w, h, area, keep = case
    water = area.difference(keep)
    # the lanes, with the cells whose square touches the obstacle left out (as the grid does)
    pts = _lanes(w, h, s)
    pts = pts[[not keep.intersects(box(x - s / 2, y - s / 2, x + s / 2, y + s / 2)) or i in (0, len(pts) - 1)
               for i, (x, y) in enumerate(pts)]]
    legs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    if not shapely.covers(area, legs).all() or shapely.intersects(keep, legs).any():
        return   # not a track the planner would make: nothing to finish
    transit = np.zeros(len(pts) - 1, bool)
    safe = sail_area(water, area)
    for opts in (EdgeOptions(), EdgeOptions(lane_ends="edge"), EdgeOptions(transits=False)):
        res = complete_edges(pts, transit, water, safe, s, options=opts)
        q = res.track
        out = shapely.linestrings(np.stack([q[:-1], q[1:]], axis=1))
        assert shapely.covers(area, out).all(), "a leg leaves the survey"
        assert not shapely.intersects(keep, out).any(), "a leg touches the obstacle"
        before = swept_share(pts, water, s)
        assert swept_share(q, water, s) >= before - 1e-9


def test_the_edge_stage_sweeps_a_slanted_edge_and_a_parallel_strip():
    s = 10.0
    pts = _lanes(5, 8, s)
    # the last lane's centre is 8 m from the east edge (a strip of 3 m the lanes miss), the north
    # edge slants up by 6 m across the survey
    area = Polygon([(0, 0), (58, 0), (58, 86), (0, 80)])
    transit = np.zeros(len(pts) - 1, bool)
    before = swept_share(pts, area, s)
    res = complete_edges(pts, transit, area, sail_area(area, area), s)
    assert before < 0.95
    assert swept_share(res.track, area, s) >= 0.999
    assert res.extended > 0 and res.passes > 0
    # the passes go where water was left, not round the whole border
    border = area.exterior.length
    assert res.added_m < 0.6 * border


def test_an_edge_margin_keeps_every_new_leg_off_the_edge():
    s = 10.0
    pts = _lanes(5, 8, s)
    area = Polygon([(0, 0), (58, 0), (58, 86), (0, 80)])
    transit = np.zeros(len(pts) - 1, bool)
    res = complete_edges(pts, transit, area, sail_area(area, area, edge_margin=2.0), s)
    inner = area.buffer(-2.0 + 1e-6)
    q = res.track
    new = [shapely.LineString([a, b]) for a, b in zip(q[:-1], q[1:])]
    # the lanes' own legs (through the centres, 5 m from the edge) and every added leg
    assert all(inner.covers(g) for g in new)
    assert swept_share(q, area, s) > swept_share(pts, area, s)


def test_swept_water_of_a_track_and_the_remainder():
    water = box(0, 0, 100, 20)
    sw = SweptWater(water, 10.0)
    for x in range(0, 51, 5):
        sw.add(float(x), 5.0)
    sw.break_track()
    sw.add(60.0, 15.0)   # a lone fix after a gap: a disc, not joined to the run before
    # the lane (its round start is outside the water, its round end inside) and the whole disc
    assert sw.share() == pytest.approx((50 * 10 + math.pi * 25 / 2 + math.pi * 25) / 2000, rel=0.01)
    left = sw.remaining()
    assert left.area == pytest.approx(water.area * (1 - sw.share()), rel=1e-6)
    # the remainder of a route is judged by that water: a lane over swept water adds nothing
    again = swept_share([(0, 5), (50, 5)], water, 10.0, swept=sw.swept)
    assert again == pytest.approx(sw.share(), abs=1e-3)


def test_a_replan_passes_only_where_water_is_left():
    s = 10.0
    area = box(0, 0, 58, 80)
    pts = _lanes(5, 8, s)
    transit = np.zeros(len(pts) - 1, bool)
    safe = sail_area(area, area)
    fresh = complete_edges(pts, transit, area, safe, s)
    # the strip along the east edge was swept already: no pass for it
    done = box(50, 0, 58, 80)
    res = complete_edges(pts, transit, area, safe, s, swept_g=done)
    assert res.added_m < fresh.added_m
    assert swept_share(res.track, area, s, swept=done) >= 0.999
    assert len(swath(res.track, s).exterior.coords) > 4


def test_the_passes_of_many_pieces_on_two_threads_are_those_of_one():
    """From PASS_THREAD_PIECES pieces on, path/swath.py finds the passes in two halves on two
    threads, with copies of the geometries: the same passes, in the same order."""
    from gbnn_mission.path import swath as S
    from gbnn_mission.path.local import Local
    spacing = 2.0
    water = shapely.difference(box(0, 0, 200, 120), shapely.Point(100, 60).buffer(15, quad_segs=16))
    safe = sail_area(water, water)
    shapely.prepare(safe)
    rng = np.random.default_rng(3)
    # small pieces along the edges and round the island, as a route's lane ends leave them
    xs = rng.uniform(0.2, 199, 40)
    edge = [box(x, 0, x + 0.8, 0.5) for x in xs] + [box(x, 119.5, x + 0.8, 120) for x in xs]
    ang = rng.uniform(0, 2 * math.pi, 30)
    ring = [shapely.Point(100 + 15.6 * math.cos(a), 60 + 15.6 * math.sin(a)).buffer(0.5) for a in ang]
    pieces = S._pieces(shapely.intersection(water, shapely.union_all(edge + ring)), spacing)
    assert len(pieces) >= S.PASS_THREAD_PIECES
    contours = S._contours(water, spacing)
    safe_in = safe.buffer(-0.005)
    shapely.prepare(safe_in)
    safe_in = Local(safe_in)
    two = S._passes(pieces, contours, safe, safe_in, spacing)
    one = S._passes_of(pieces, contours, safe, safe_in, spacing)
    assert len(two) == len(one) > 0
    assert all(np.array_equal(a, b) for a, b in zip(two, one))
