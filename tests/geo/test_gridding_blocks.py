"""The block-wise cell tests of geo/gridding.py give exactly the cell-by-cell answers.

Each reference below is the cell-by-cell code gridding.py had before the block-wise tests (one
shapely test per cell, one line per leg): the block-wise versions must agree with it cell for
cell, on random polygons with holes, notches and edges on the grid lines. The references ask GEOS
the same questions in vectorised calls (the leg loop's all at once, before the loop; no square
made for a cell more than a cell away from a geometry's bounds); they were checked against the
per-cell, per-leg code they replaced on 200-300 random areas (the same cells, every one).
"""

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from gbnn_mission.geo import gridding as G


def ref_centres_inside(area_g, s, shape):
    h, w = shape
    gx, gy = np.meshgrid((np.arange(w) + 0.5) * s, (np.arange(h) + 0.5) * s)
    return shapely.contains_xy(area_g, gx, gy)


def ref_touching_cells(geom, s, shape):
    """Each cell's closed square tested; the squares more than a cell away from ``geom``'s
    bounds, which cannot touch it, are not made."""
    h, w = shape
    gx, gy = np.meshgrid(np.arange(w), np.arange(h))
    minx, miny, maxx, maxy = geom.bounds
    near = (gx * s <= maxx + s) & ((gx + 1) * s >= minx - s) & (gy * s <= maxy + s) & ((gy + 1) * s >= miny - s)
    out = np.zeros(shape, dtype=bool)
    gx, gy = gx[near], gy[near]
    out[gy, gx] = shapely.intersects(geom, shapely.box(gx * s, gy * s, (gx + 1) * s, (gy + 1) * s))
    return out


#: A cell's eight legs, in the order of the old loop: (1, 0), (-1, 0), (0, 1), (0, -1), ...
_REF_DIRS = [(sx * dx, sx * dy) for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)) for sx in (1, -1)]


def ref_leg_answers(nav, area_g, s):
    """What the old loop asked GEOS, asked ahead in vectorised calls: which ``nav`` cells' centres
    lie within 0.75 s of the boundary (``near``, [y, x]), and for each of those cells and each
    direction k whose neighbour is in ``nav`` too, whether the area covers the leg between the two
    centres (``covers``, [y, x, k]; True where not asked). Good for this ``nav`` and any that has
    lost cells since (as the old loop's answers were: a leg's answer is geometry alone)."""
    boundary = area_g.boundary
    shapely.prepare(boundary)
    h, w = nav.shape
    near = np.zeros((h, w), dtype=bool)
    ys, xs = np.nonzero(nav)
    near[ys, xs] = shapely.dwithin(boundary, shapely.points((xs + 0.5) * s, (ys + 0.5) * s), s * 0.75)
    covers = np.ones((h, w, len(_REF_DIRS)), dtype=bool)
    ys, xs = np.nonzero(near)
    for k, (dx, dy) in enumerate(_REF_DIRS):
        nx, ny = xs + dx, ys + dy
        ok = (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
        ok[ok] = nav[ny[ok], nx[ok]]
        a = np.column_stack([(xs[ok] + .5) * s, (ys[ok] + .5) * s])
        b = np.column_stack([(nx[ok] + .5) * s, (ny[ok] + .5) * s])
        if len(a):
            covers[ys[ok], xs[ok], k] = shapely.covers(area_g, shapely.linestrings(np.stack([a, b], axis=1)))
    return near, covers


def ref_drop_legs_leaving(nav, area_g, s, answers):
    """The old loop, cell by cell and leg by leg, on GEOS's answers of :func:`ref_leg_answers`
    (made for this ``nav`` or one it came from). The cells it visits without a leaving leg are
    skipped: the old loop left them as they were."""
    near, covers = answers
    h, w = nav.shape
    leaving = near & ~covers.all(axis=2)
    for _ in range(8):
        ys, xs = np.nonzero(nav & leaving)
        changed = False
        for x, y in zip(xs.tolist(), ys.tolist()):
            for k, (dx, dy) in enumerate(_REF_DIRS):
                nx, ny = x + dx, y + dy
                if not (0 <= nx < w and 0 <= ny < h) or not nav[ny, nx] or not nav[y, x]:
                    continue
                if dx and dy and not (nav[y, nx] and nav[ny, x]):
                    continue
                if not covers[y, x, k]:
                    nav[y, x] = False
                    changed = True
        if not changed:
            return


def ref_covered_area(area_g, s, covered):
    ys, xs = np.nonzero(covered)
    boxes = shapely.box(xs * s, ys * s, (xs + 1) * s, (ys + 1) * s)
    inside = shapely.contains_properly(area_g, boxes)
    edge = shapely.area(shapely.intersection(boxes[~inside], area_g)).sum() if (~inside).any() else 0.0
    return float(np.count_nonzero(inside) * s * s + edge)


@st.composite
def areas(draw):
    """A random polygon in grid metres (a star, maybe with a hole, or a box on the grid lines)."""
    s = draw(st.sampled_from([1.0, 2.0, 0.7, 3.3]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    if draw(st.booleans()) and draw(st.booleans()):
        x0, y0 = s * rng.integers(0, 3, 2)
        poly = shapely.box(x0, y0, s * rng.integers(10, 60), s * rng.integers(10, 60))
        poly = poly.buffer(-float(rng.choice([0.0, 0.05])), join_style="mitre") if rng.random() < .5 else poly
    else:
        k, r0 = int(rng.integers(3, 40)), rng.uniform(10, 90)
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = r0 * rng.uniform(0.3, 1.0, k)
        c = r0 + 5
        poly = Polygon(np.column_stack([c + rad * np.cos(ang), c + rad * np.sin(ang)])).buffer(0)
        if rng.random() < 0.5:
            poly = poly.difference(Point(c + rng.uniform(-5, 5), c + rng.uniform(-5, 5)).buffer(rng.uniform(1, r0 / 3)))
    return s, poly, rng


@settings(max_examples=60, deadline=None)
@given(areas())
def test_blockwise_tests_match_cell_by_cell(case):
    s, area, rng = case
    if area.is_empty:
        return
    minx, miny, maxx, maxy = area.bounds
    shape = (int(maxy // s) + 2, int(maxx // s) + 2)
    shapely.prepare(area)
    nav = G.centres_inside(area, s, shape)
    assert np.array_equal(nav, ref_centres_inside(area, s, shape))
    a, b = nav.copy(), nav.copy()
    legs = ref_leg_answers(nav, area, s)
    # the cells near the boundary, found from the blocks across it or by block tests of their own
    crossing = G._centres_inside(area, s, shape)[1]
    for near in (G._near_boundary_cells(nav, area, s), G._near_boundary_cells(nav, area, s, crossing=crossing)):
        mask = np.zeros(shape, bool)
        mask[near[1], near[0]] = True
        assert np.array_equal(mask, legs[0])
        assert np.array_equal(near[1] * shape[1] + near[0], np.flatnonzero(mask))   # row-major
    ref_drop_legs_leaving(a, area, s, legs)
    G._drop_legs_leaving(b, area, s)
    assert np.array_equal(a, b)
    c = Point(*rng.uniform(0, max(maxx, maxy), 2)).buffer(rng.uniform(0.5, 40))
    c = c if rng.random() < 0.7 else shapely.box(3 * s, 3 * s, 9 * s, 7 * s)
    touched = G.touching_cells(c, s, shape)
    assert np.array_equal(touched, ref_touching_cells(c, s, shape))
    # grid_survey: the cells near the boundary listed before the obstacles' cells are taken out
    d, e = nav & ~touched, nav & ~touched
    ref_drop_legs_leaving(d, area, s, legs)
    G._drop_legs_leaving(e, area, s, near=G._near_boundary_cells(nav, area, s))
    assert np.array_equal(d, e)
    covered = b & (rng.random(shape) < 0.9)
    covered[0, :] |= rng.random(shape[1]) < 0.5   # squares outside the area, or across its edge
    grid = _grid_like(area, s, shape)
    got = grid.covered_area_m2(covered)
    assert got == ref_covered_area(area, s, covered)   # the same float, bit for bit
    # computed ahead for more cells than are covered (the pipeline: for the navigable ones)
    wider = covered | b | (rng.random(shape) < 0.3)
    assert grid.covered_area_m2(covered, areas=grid.cell_areas(wider)) == got
    # and for too few: recomputed for the covered cells
    assert grid.covered_area_m2(covered, areas=grid.cell_areas(b & ~covered)) == got


def _grid_like(area_g, s, shape):
    """A SurveyGrid whose frame is the identity (grid metres = projected metres)."""
    from gbnn_mission.geo.frame import LaneFrame
    frame = LaneFrame(0.0, 0.0, 0.0)
    return G.SurveyGrid(None, None, s, frame, np.zeros(shape, bool), area_g, (), None, None)


def test_identity_frame_is_the_identity():
    g = _grid_like(shapely.box(0, 0, 10, 10), 1.0, (10, 10))
    assert g.frame.geometry_to_grid(g.area_m).equals_exact(g.area_m, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40), st.floats(0, 1), st.integers(0, 2**32 - 1), st.booleans())
def test_cells_where_is_nonzero(h, w, density, seed, view):
    mask = np.random.default_rng(seed).random((h + 3, w + 3)) < density
    mask = mask[1:h + 1, 2:w + 2] if view else mask[:h, :w]   # a view, not contiguous, or not
    got, want = G.cells_where(mask), np.nonzero(mask)
    for a, b in zip(got, want):
        assert np.array_equal(a, b) and a.dtype == b.dtype
