"""The water a track sweeps, and the edge pass that sweeps the rest (issue 23).

A surveyor judges a plan by the water its sensor swept: the track grown by half the lane spacing
on each side (round joins and ends) against the navigable water, the survey minus every obstacle
and island grown by its clearance. Lanes through cell centres miss water along every edge: a lane
stops at the last centre inside, a lane beside an edge parallel to it may sweep short of it, and
the cells whose square touches a grown obstacle are not navigable, so a band up to a spacing wide
around each obstacle is left. :func:`complete_edges` takes the route (the planner's cells, its
order unchanged: GBNN still decides it) and, in grid metres (u across the lanes, v along them):

1. runs every lane end on to the edge of the water (the survey, a grown obstacle, or
   ``edge_margin`` from the survey's edge), the lane-change step between two lane ends going
   along the edge with them;
2. finds the water still unswept and, for each piece of it, a pass along the water's edge a
   little under half a spacing inside it (the stretch of that contour beside the piece), or a visit to the
   piece's centre for a small one;
3. inserts each pass where it costs least: in place of a transit leg (which sweeps nothing that
   must be swept), at the end of the route, or as a detour from the nearest point of a leg.

Every leg it adds or moves is checked exactly (shapely, in metres) to stay inside the survey
(``edge_margin`` inside it) and clear of every grown obstacle; a leg that fails is not made.
The figures: docs/swath.md, from bench/swath.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from gbnn_mission.path.insertion import apply as _apply
from gbnn_mission.path.insertion import insertions as _insertions
from gbnn_mission.path.local import Local
from gbnn_mission.path.swath_long import distinct_runs, polygons_of, take_off_each, unswept_long
from gbnn_mission.path.swath_update import left_after

#: The swath's radius is half the spacing plus this (m): the exported waypoints are rounded to
#: 1e-7 degree (at most 1.1 cm), so two lanes exactly one spacing apart may sweep a 1 cm sliver
#: between them that no sensor would miss.
ROUNDING_M = 0.012
#: Legs are kept this far (m) inside the survey and off every grown obstacle, so that the 1e-7
#: degree rounding of the waypoints keeps them inside (the grid's own inset: geo/gridding.py).
INSET_M = 0.05
#: Vertices per piece of a long track's swath (:func:`swath`).
SWATH_CHUNK = 500
#: Unswept pieces smaller than this share of a cell (spacing squared) get no pass.
MIN_PIECE_CELLS = 0.001
#: Rounds of passes: the second sweeps what the first left (corners beside a pass).
ROUNDS = 3
#: A pass runs along the water's edge one of these many spacings inside it (the one that sweeps
#: most of the piece beside it; under a half, the swath reaches the edge with a little to spare).
PASS_OFFSETS = (0.45, 0.25, 0.7)
#: From this many unswept pieces on, their passes are found in two halves on two threads.
PASS_THREAD_PIECES = 64


def swath(track, spacing: float) -> BaseGeometry:
    """The water a sensor of swath ``spacing`` sweeps along ``track`` ((N, 2) metres): the track
    grown by half the spacing (plus :data:`ROUNDING_M`), joined and ended round."""
    p = np.asarray(track, float).reshape(-1, 2)
    if len(p) == 0:
        return shapely.Polygon()
    tiny = (p != 0) & (np.abs(p) < 1e-9)
    if tiny.any():   # GEOS's buffer meets NaN on subnormal coordinates (1e-182 m): nanometres are 0
        p = np.where(tiny, 0.0, p)
    r = spacing / 2 + ROUNDING_M
    if len(p) == 1 or not np.any(p[1:] != p[:-1]):
        return shapely.Point(p[0]).buffer(r, quad_segs=8)
    if len(p) <= SWATH_CHUNK:
        return shapely.LineString(p).buffer(r, quad_segs=8)
    # a long track in pieces of SWATH_CHUNK vertices, their buffers unioned: the same area
    # (to a millionth) in an eighth of the time of one buffer of a track that crosses itself
    return shapely.union_all(shapely.buffer(_pieces_of(p), r, quad_segs=8))


def _pieces_of(p: np.ndarray) -> np.ndarray:
    """The track's lines as :func:`swath` buffers them: pieces of :data:`SWATH_CHUNK` vertices."""
    return np.array([shapely.LineString(p[i:i + SWATH_CHUNK + 1]) for i in range(0, len(p) - 1, SWATH_CHUNK)],
                    dtype=object)


def unswept(track, water: BaseGeometry, spacing: float, *, swept: BaseGeometry | None = None,
            in_strips: bool = False) -> BaseGeometry:
    """``water`` less the swath of ``track`` (:func:`swath`) and less ``swept`` (water swept
    already): the water left unswept. A long track (over 4 pieces of :data:`SWATH_CHUNK`
    vertices) is buffered in pieces on two threads (GEOS runs without the GIL) and each piece's
    buffer is taken off what the pieces before it left, near it (path/swath_long.py); with
    ``in_strips`` (quicker where much water is left: a route before its lane ends run on; its
    lanes along v, ``spacing`` apart), the water is cut in strips across the lanes and each
    strip's is less the union of the buffers near it. Either is the same set as the water less
    the whole swath.

    >>> round(unswept([(0, 0.5), (6, 0.5)], shapely.box(0, 0, 10, 1), 1.0).area, 3)
    3.592
    """
    p = np.asarray(track, float).reshape(-1, 2)
    left = water
    if swept is not None and not swept.is_empty:
        left = shapely.difference(left, swept)
    if len(p) <= 4 * SWATH_CHUNK:
        return shapely.difference(left, swath(p, spacing))
    return unswept_long(p, left, spacing / 2 + ROUNDING_M, SWATH_CHUNK, in_strips=spacing if in_strips else None)


def swept_share(track, water: BaseGeometry, spacing: float, *, swept: BaseGeometry | None = None) -> float:
    """The share (0..1) of ``water`` that ``track`` sweeps (with ``swept``, water swept already).

    >>> round(swept_share([(0, 0.5), (10, 0.5)], shapely.box(0, 0, 10, 1), 1.0), 3)
    1.0
    """
    if water.is_empty or water.area == 0:
        return 1.0
    done = swath(track, spacing)
    if swept is not None and not swept.is_empty:
        done = shapely.union(done, swept)
    return float(shapely.intersection(water, done).area / water.area)


def water_m(grid, *, hazards: BaseGeometry | None = None, free: np.ndarray | None = None) -> BaseGeometry:
    """The navigable water of ``grid`` (a SurveyGrid) in projected metres: the survey minus every
    grown keepout, minus ``hazards`` (obstacles added since gridding, grown, in metres) and, when
    ``free`` ([y, x] bool) holds fewer cells than the grid's navigable ones, minus the squares of
    the cells it lost grown by a cell (an obstacle known only by the cells it blocks)."""
    water = grid.area_m
    if grid.keepouts:
        water = water.difference(grid.keepout_union_m())
    if hazards is not None and not hazards.is_empty:
        water = water.difference(hazards)
    if free is not None:
        lost = grid.navigable & ~free
        if lost.any():
            ys, xs = np.nonzero(lost)
            s = grid.cell_size
            sq = shapely.union_all(shapely.box((xs - 1) * s, (ys - 1) * s, (xs + 2) * s, (ys + 2) * s))
            water = water.difference(grid.frame.geometry_from_grid(sq))
    return water


def cell_squares(mask: np.ndarray, spacing: float) -> BaseGeometry:
    """The union of the squares of the ``mask`` ([y, x] bool) cells, in grid metres: each row's
    runs of cells as one box (a million-cell mask is a few thousand boxes)."""
    m = np.asarray(mask, bool)
    if not m.any():
        return shapely.Polygon()
    pad = np.pad(m, ((0, 0), (1, 1))).astype(np.int8)
    dy, dx = np.nonzero(np.diff(pad, axis=1))
    starts, ends = dx[0::2], dx[1::2]   # per row, alternately a run's first cell and one past its last
    rows = dy[0::2]
    boxes = shapely.box(starts * spacing, rows * spacing, ends * spacing, (rows + 1) * spacing)
    return shapely.union_all(boxes)


@dataclass(frozen=True)
class EdgeOptions:
    """How :func:`complete_edges` finishes a route (bench/swath.py measures each choice).

    ``lane_ends``: "needed" (run on towards the water's edge as far as the swath needs to sweep
    what is left in the lane's band), "edge" (on to the edge), "half" (to half a spacing short
    of it: the round end of the swath then reaches it) or "none". ``passes``: whether unswept water
    gets passes. ``transits``: whether a pass may replace a transit leg. ``max_reach``: how far
    a lane end may run on, in spacings."""

    lane_ends: str = "needed"
    passes: bool = True
    transits: bool = True
    max_reach: float = 1.5


@dataclass(frozen=True)
class EdgeResult:
    """The track (grid metres, (N, 2) u, v) and what was done: ``extended`` lane ends,
    ``passes`` inserted, ``added_m`` path added; :attr:`left`, made when first asked for."""

    track: np.ndarray
    extended: int
    passes: int
    added_m: float
    #: track -> the polygons of the water it leaves, for a track with the legs of this one but a
    #: few (None: not known)
    leaves: object = field(default=None, repr=False, compare=False)

    def left_of(self, track: np.ndarray) -> BaseGeometry | None:
        """The water ``track`` leaves (grid metres; of the water less what was swept already), a
        track with this one's legs but a few (the exported one: the launch point's leg, the way
        home, collinear waypoints merged), as :func:`unswept` of it (to the polygons of round
        ends, and within 2 cm of the swath's edge: path/swath_update.py); None if not known."""
        if self.leaves is None:
            return None
        parts = self.leaves(np.asarray(track, float))
        return shapely.multipolygons(parts) if len(parts) else shapely.Polygon()

    @cached_property
    def left(self) -> BaseGeometry | None:
        """The water this track leaves (:meth:`left_of`)."""
        return self.left_of(self.track)


def _length(p: np.ndarray) -> float:
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def sail_area(water_g: BaseGeometry, area_g: BaseGeometry, *, edge_margin: float = 0.0) -> BaseGeometry:
    """Where a leg may go (grid metres): the water ``water_g`` (the survey minus every grown
    keepout) :data:`INSET_M` inside its edges, and ``edge_margin`` inside the survey's own edge
    (``area_g``) when that is more."""
    safe = water_g.buffer(-INSET_M, quad_segs=8)
    if edge_margin > INSET_M:
        safe = safe.intersection(area_g.buffer(-margin_buffer(edge_margin), quad_segs=8))
    return safe


def margin_buffer(margin: float, quad_segs: int = 8) -> float:
    """The distance to buffer by so that every point of the result is at least ``margin`` from
    the edge: a buffer rounds a corner with chords of a circle, which come nearer than its radius
    by ``1 - cos(pi / (4 quad_segs))`` of it."""
    return margin / math.cos(math.pi / (4 * quad_segs))


def _needs(left: BaseGeometry | None, pts: np.ndarray, sgn: np.ndarray, spacing: float, reach: float) -> np.ndarray:
    """How far each lane end ``pts`` (heading ``sgn`` along v) must run on for its swath's round
    end to sweep the unswept water ``left`` in its band ahead (``reach`` long, a spacing wide):
    a point x across and d ahead is swept once the end is at d - sqrt((s/2)^2 - x^2). That is a
    convex function, so its largest value over the water in the band is at a vertex of the water
    clipped to the band: a vertex inside the band, where an edge crosses the band's side, or a
    corner of the band inside the water. Those are found for all lane ends at once (edges by an
    STRtree and clipped in numpy, corners by a point-in-polygon test)."""
    out = np.zeros(len(pts))
    if left is None or left.is_empty or not len(pts):
        return out
    parts = shapely.get_parts(left)
    parts = parts[shapely.area(parts) > 1e-6]
    if not len(parts):
        return out
    r = spacing / 2
    u0, u1 = pts[:, 0] - r, pts[:, 0] + r
    v0 = np.minimum(pts[:, 1], pts[:, 1] + sgn * reach)
    v1 = np.maximum(pts[:, 1], pts[:, 1] + sgn * reach)
    need = np.full(len(pts), -np.inf)

    def score(k, x, y):   # the need of lane end k for the water point (x, y)
        dx = x - pts[k, 0]
        return sgn[k] * (y - pts[k, 1]) - np.sqrt(np.maximum(r * r - dx * dx, 0.0))

    c, ring = shapely.get_coordinates(shapely.get_rings(parts), return_index=True)
    same = ring[1:] == ring[:-1]
    a, b = c[:-1][same], c[1:][same]
    segs = shapely.linestrings(np.stack([a, b], axis=1))
    k, e = shapely.STRtree(segs).query(shapely.box(u0, v0, u1, v1))
    if len(k):
        # each edge clipped to the band's box (Liang-Barsky): its clipped ends are the vertices
        ax, ay = a[e, 0], a[e, 1]
        dx, dy = b[e, 0] - ax, b[e, 1] - ay
        lo, hi = np.zeros(len(k)), np.ones(len(k))
        with np.errstate(divide="ignore", invalid="ignore"):
            for d, p0, m0, m1 in ((dx, ax, u0[k], u1[k]), (dy, ay, v0[k], v1[k])):
                t0, t1 = (m0 - p0) / d, (m1 - p0) / d
                flat = d == 0
                lo = np.where(flat, np.where((p0 < m0) | (p0 > m1), np.inf, lo), np.maximum(lo, np.minimum(t0, t1)))
                hi = np.where(flat, hi, np.minimum(hi, np.maximum(t0, t1)))
        ok = np.flatnonzero(lo <= hi)
        ko = k[ok]
        got = np.maximum(*(score(ko, ax[ok] + t[ok] * dx[ok], ay[ok] + t[ok] * dy[ok]) for t in (lo, hi)))
        if len(ko):   # each lane end's largest (grouped by lane end: a max, in any order)
            o = np.argsort(ko, kind="stable")
            ko, got = ko[o], got[o]
            at = np.flatnonzero(np.r_[True, ko[1:] != ko[:-1]])
            need[ko[at]] = np.maximum(need[ko[at]], np.maximum.reduceat(got, at))
    shapely.prepare(left)
    for cu, cv in ((u0, v0), (u0, v1), (u1, v0), (u1, v1)):
        kk = np.flatnonzero(shapely.contains_xy(left, cu, cv))
        if len(kk):
            need[kk] = np.maximum(need[kk], score(kk, cu[kk], cv[kk]))
    return np.maximum(need, 0.0)


def _extend(track: np.ndarray, transit: np.ndarray, safe, spacing: float, opts: EdgeOptions,
            left: BaseGeometry | None = None):
    """Step 1 of :func:`complete_edges`: each lane end (a vertex where a sweeping leg along the
    lanes ends, or one begins) moved on along its lane towards the edge of ``safe``: with
    ``lane_ends="needed"``, only as far as its swath needs to sweep the water ``left`` unswept
    in its band (:func:`_needs`). At the start (where the vehicle begins) the track goes out and
    back instead. Returns the track, its legs' transit flags and how many lane ends were moved."""
    p = track.copy()
    n = len(p)
    if n < 2 or opts.lane_ends == "none":
        return p, transit, 0
    d = np.diff(p, axis=0)
    along = (np.abs(d[:, 0]) < 1e-9) & (np.abs(d[:, 1]) > 1e-9) & ~transit
    reach = opts.max_reach * spacing
    short = spacing / 2 if opts.lane_ends == "half" else 0.0
    # (vertex, direction along v): the end of a lane leg, pushed on; the start of one, pushed back
    sg = np.sign(d[:, 1])
    cont = np.r_[along[1:] & (sg[1:] == sg[:-1]), False]   # leg i - 1 goes on along leg i
    is_end = np.r_[False, along & ~cont]
    is_start = np.r_[along & ~np.r_[False, along[:-1]], False] & ~is_end
    idx = np.flatnonzero(is_end | is_start)
    if not len(idx):
        return p, transit, 0
    end = is_end[idx]
    sgn = np.where(end, sg[np.maximum(idx - 1, 0)], -sg[np.minimum(idx, n - 2)])
    jdx = np.where(end, idx + 1, idx - 1)   # the vertex at the other leg's far end
    t = _reach_inside(p[idx], sgn, reach, safe)
    t = np.maximum(t - short - 1e-3, 0.0)
    if opts.lane_ends == "needed":
        t = np.minimum(t, _needs(left, p[idx], sgn, spacing, reach) + 0.01)
    # the other leg at the vertex (the lane's is the one it runs on along): a step of one cell
    # may turn with it (its two cells stay on the track, one on each lane), a longer leg sweeps
    # cells between its ends, so the vertex stays and the track goes out and back
    other = np.where(((jdx >= 0) & (jdx < n))[:, None], track[np.clip(jdx, 0, n - 1)] - track[idx], 0.0)
    bounce = (idx == 0) | (np.hypot(other[:, 0], other[:, 1]) > 1.5 * spacing)
    m = len(idx)
    moved, out_back = 0, {}
    go = t > 1e-3
    q = p[idx] + np.column_stack([np.zeros(m), sgn * t])
    # every proposal at once, each checked with its neighbours where they are proposed to be
    prop = p.copy()
    prop[idx[go & ~bounce]] = q[go & ~bounce]
    bl = shapely.linestrings(np.stack([p[idx], q], axis=1))
    ok_b = go & bounce & shapely.covers(safe, bl)
    for k in np.flatnonzero(ok_b).tolist():
        out_back[int(idx[k])] = q[k]
    moved += int(ok_b.sum())
    p = prop
    # legs of moved vertices that leave the sail area: their ends go back where they were, until
    # none is left (a leg of two unmoved vertices is the route's own)
    for _ in range(n):
        a, b = p[:-1], p[1:]
        changed = np.any(a != track[:-1], axis=1) | np.any(b != track[1:], axis=1)
        legs = np.flatnonzero(changed)
        if not len(legs):
            break
        bad = legs[~shapely.covers(safe, shapely.linestrings(np.stack([a[legs], b[legs]], axis=1)))]
        if not len(bad):
            break
        p[bad] = track[bad]
        p[bad + 1] = track[bad + 1]
    moved += int(np.count_nonzero(np.any(p != track, axis=1)))
    if out_back:   # after each such vertex, out to its point and back (two legs, not transits)
        at = np.array(sorted(out_back))
        there = np.stack([np.array([out_back[i] for i in at.tolist()], float), p[at]], axis=1).reshape(-1, 2)
        pts = np.insert(p, np.repeat(at + 1, 2), there, axis=0)
        return pts, np.insert(np.asarray(transit, bool), np.repeat(at, 2), False), moved
    return p, transit, moved


def _reach_inside(pts: np.ndarray, sgn: np.ndarray, reach: float, safe: BaseGeometry) -> np.ndarray:
    """How far (0..``reach``) each ray from ``pts`` along v (``sgn``: +1 or -1) runs inside
    ``safe`` from its start (0 for a start outside it): the nearest crossing of the ray with an
    edge of ``safe``, found among the edges an STRtree gives for the ray's box (a guess, not a
    check: every leg made from it is checked exactly)."""
    out = np.zeros(len(pts))
    if not len(pts) or safe.is_empty:
        return out
    inside = shapely.contains_xy(safe, pts[:, 0], pts[:, 1])
    rings = shapely.get_rings(shapely.get_parts(safe))
    c, ri = shapely.get_coordinates(rings, return_index=True)
    same = ri[1:] == ri[:-1]
    a, b = c[:-1][same], c[1:][same]
    tree = shapely.STRtree(shapely.linestrings(np.stack([a, b], axis=1)))
    v0 = np.minimum(pts[:, 1], pts[:, 1] + sgn * reach)
    v1 = np.maximum(pts[:, 1], pts[:, 1] + sgn * reach)
    ri_, ei = tree.query(shapely.box(pts[:, 0], v0, pts[:, 0], v1))
    out[inside] = reach
    if not len(ri_):
        return out
    x, y, sg = pts[ri_, 0], pts[ri_, 1], sgn[ri_]
    ax, ay, bx, by = a[ei, 0], a[ei, 1], b[ei, 0], b[ei, 1]
    du = bx - ax
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(du != 0, (x - ax) / du, 0.0)
    # where the edge crosses the ray's line (an edge along it: its nearer end)
    vy = np.where(du != 0, ay + w * (by - ay), np.where(sg * (ay - y) < sg * (by - y), ay, by))
    hit = (w >= 0) & (w <= 1)
    d = np.where(hit, sg * (vy - y), np.inf)
    d = np.where(d >= -1e-9, np.maximum(d, 0.0), np.inf)
    near = np.full(len(pts), np.inf)
    np.minimum.at(near, ri_, d)
    out[inside] = np.minimum(reach, near[inside])
    return out


def _pieces(left, spacing: float) -> np.ndarray:
    """The polygons of ``left`` (a geometry or an array of polygons) of at least
    :data:`MIN_PIECE_CELLS` of a cell."""
    parts = polygons_of(left)
    return parts[shapely.area(parts) >= MIN_PIECE_CELLS * spacing * spacing]


def _contours(water_g, spacing: float):
    """The water's edges moved :data:`PASS_OFFSETS` spacings inside it, as lines (none where a
    channel is too narrow for one), each cut into boxes (path/local.py :class:`Local`)."""
    out = []
    for f in PASS_OFFSETS:
        inner = water_g.buffer(-f * spacing, quad_segs=8)
        rings = [shapely.LinearRing(r.coords) for g in shapely.get_parts(inner) if g.geom_type == "Polygon"
                 for r in [g.exterior, *g.interiors]]
        if rings:
            out.append(Local(shapely.union_all(rings)))
    return out


def _candidates(pieces: np.ndarray, contours, safe, spacing: float, safe_in):
    """Ways to sweep each of ``pieces``, for all of them at once: the stretch of each contour
    beside it, the midline of its minimum rotated rectangle (a thin piece along no contour), a
    visit to its inner point. Returns (piece index, parts) pairs, each piece's in that order."""
    m = len(pieces)
    cands: list[list] = [[] for _ in range(m)]
    near_box = shapely.buffer(pieces, spacing / 2 + 2 * ROUNDING_M, quad_segs=4)
    for lines in contours:
        near = shapely.intersection(lines.around(shapely.bounds(near_box)), near_box)
        multi = shapely.get_type_id(near) == 5
        near[multi] = shapely.line_merge(near[multi])
        line, which = shapely.get_parts(near, return_index=True)
        ok = (shapely.get_type_id(line) == 1) & (shapely.length(line) >= 1e-3)
        line, which = line[ok], which[ok]
        simple = shapely.simplify(line, spacing / 50)
        use = np.where(shapely.covers(safe, simple), simple, line)
        ok = shapely.covers(safe, use)
        got: dict[int, list] = {}
        for w, g in zip(which[ok].tolist(), use[ok]):
            got.setdefault(w, []).append(shapely.get_coordinates(g))
        for w, parts in got.items():
            cands[w].append(parts)
    rect = shapely.minimum_rotated_rectangle(pieces)
    poly = np.flatnonzero(shapely.get_type_id(rect) == 3)
    if len(poly):
        cc, ci = shapely.get_coordinates(shapely.get_exterior_ring(rect[poly]), return_index=True)
        c = cc[np.searchsorted(ci, np.arange(len(poly)))[:, None] + np.arange(4)]   # each one's 4 corners
        sides = np.hypot(*np.diff(np.concatenate([c, c[:, :1]], axis=1), axis=1).transpose(2, 0, 1))
        k = np.argmax(sides[:, :2], axis=1)   # the long sides are k and k + 2
        row = np.arange(len(poly))
        a = (c[row, k] + c[row, (k + 3) % 4]) / 2
        b = (c[row, (k + 1) % 4] + c[row, (k + 2) % 4]) / 2
        mid = shapely.linestrings(np.stack([a, b], axis=1))
        # cut by a sail area a hair smaller: an end cut exactly on the edge may test outside it
        cut = ~shapely.covers(safe_in.geom, mid)
        mid[cut] = shapely.intersection(mid[cut], safe_in.around(shapely.bounds(mid[cut])))
        part, which = shapely.get_parts(mid, return_index=True)
        ok = (shapely.get_type_id(part) == 1) & (shapely.length(part) > 1e-3)
        got = {}
        for w, g in zip(which[ok].tolist(), part[ok]):
            got.setdefault(int(poly[w]), []).append(shapely.get_coordinates(g))
        for w, parts in got.items():
            cands[w].append(parts)
    inner = pieces.copy()
    cut = ~shapely.covers(safe_in.geom, pieces)
    inner[cut] = shapely.intersection(pieces[cut], safe_in.around(shapely.bounds(pieces[cut])))
    inner = np.where(shapely.is_empty(inner), pieces, inner)
    at = shapely.point_on_surface(inner)
    for w in np.flatnonzero(shapely.covers(safe, at)).tolist():
        cands[w].append([shapely.get_coordinates(at[w])])
    return [(w, parts) for w in range(m) for parts in cands[w]]


def _passes(pieces, contours, safe, safe_in, spacing: float) -> list[np.ndarray]:
    """Step 2: for each unswept piece, the candidate (:func:`_candidates`) that sweeps most of
    it, the shortest of those within 0.1 % of the best. ``contours``: :func:`_contours` of the
    water; ``safe_in``: ``safe`` a hair smaller (5 mm), cut into boxes (path/local.py
    :class:`Local`, as each contour is). The candidates' swaths and the water of
    the piece they sweep are computed for all of them at once."""
    pieces = np.asarray(pieces, dtype=object)
    if len(pieces) >= PASS_THREAD_PIECES:
        # each piece's pass is its own: the second half on a thread of its own (GEOS runs
        # without the GIL), with copies of the geometries (a prepared one is not shared)
        from gbnn_mission.geo.gridding import Beside
        half = len(pieces) // 2
        other = Beside(_passes_of, pieces[half:], [c.copy() for c in contours], _copy(safe), safe_in.copy(),
                       spacing)
        return _passes_of(pieces[:half], contours, safe, safe_in, spacing) + other.result()
    return _passes_of(pieces, contours, safe, safe_in, spacing)


def _passes_of(pieces: np.ndarray, contours, safe, safe_in, spacing: float) -> list[np.ndarray]:
    """:func:`_passes` of ``pieces``, on this thread."""
    if not len(pieces):
        return []
    cands = _candidates(pieces, contours, safe, spacing, safe_in)
    if not cands:
        return []
    r = spacing / 2 + ROUNDING_M
    parts = [c for _, ps in cands for c in ps]
    owner = np.repeat(np.arange(len(cands)), [len(ps) for _, ps in cands])
    geoms = _geoms_of(parts)
    bufs = shapely.buffer(geoms, r, quad_segs=8)
    grid = np.full((len(cands), int(np.bincount(owner).max())), None, dtype=object)
    first = np.r_[0, np.cumsum(np.bincount(owner))[:-1]]
    grid[owner, np.arange(len(owner)) - first[owner]] = bufs
    done = shapely.union_all(grid, axis=1)
    which = np.array([w for w, _ in cands])
    score = shapely.area(shapely.intersection(pieces[which], done))
    length = np.array([sum(_length(c) for c in ps) for _, ps in cands])
    out = []
    for w in np.unique(which).tolist():
        k = np.flatnonzero(which == w)
        top = score[k].max()
        if top <= 0:
            continue
        good = k[score[k] >= 0.999 * top]
        out.extend(cands[int(good[np.argmin(length[good])])][1])
    return out


def _geoms_of(parts: list[np.ndarray]) -> np.ndarray:
    """Each coordinate array of ``parts`` as a LineString (a Point for one coordinate), made in
    one call of each kind."""
    n = np.array([len(c) for c in parts])
    out = np.empty(len(parts), dtype=object)
    line = n > 1
    if line.any():
        k = np.flatnonzero(line)
        out[k] = shapely.linestrings(np.concatenate([parts[i] for i in k.tolist()]),
                                     indices=np.repeat(np.arange(len(k)), n[k]))
    if (~line).any():
        k = np.flatnonzero(~line)
        out[k] = shapely.points(np.concatenate([parts[i] for i in k.tolist()]))
    return out


def _copy(g: BaseGeometry) -> BaseGeometry:
    """A copy of ``g``, prepared if it was."""
    c = shapely.from_wkb(shapely.to_wkb(g))
    if shapely.is_prepared(g):
        shapely.prepare(c)
    return c


def complete_edges(track: np.ndarray, transit: np.ndarray, water_g: BaseGeometry, safe: BaseGeometry,
                   spacing: float, *, at_end: bool = True, swept_g: BaseGeometry | None = None,
                   options: EdgeOptions = EdgeOptions(), shapes=None) -> EdgeResult:
    """The route ``track`` ((N, 2) grid metres: u across the lanes, v along them; ``transit``
    per leg) finished to the edges of ``water_g`` (grid metres; module doc), every new or moved
    leg inside ``safe`` (:func:`sail_area`). ``at_end``: a pass may be sailed after the last
    vertex (not when the route must end where it ends, e.g. before the way home). ``swept_g``:
    water swept already (a replan's remainder is the water not yet swept). ``shapes``: what the
    passes are made with (:func:`pass_shapes` of ``water_g`` and ``safe``, started before: a
    :class:`~gbnn_mission.geo.gridding.Beside` making them while the planner ran); without it
    they are made here, beside the lane ends.

    Returns an :class:`EdgeResult`; when any leg of the result would leave ``safe`` (which the
    checks above do not let happen) the route is returned unchanged."""
    p0 = np.asarray(track, float).reshape(-1, 2)
    transit = np.asarray(transit, bool)
    made = (shapes or pass_shapes(water_g, safe, spacing)) if options.passes else None
    shapely.prepare(safe)
    left = unswept(p0, water_g, spacing, swept=swept_g, in_strips=True)
    p, tr, moved = _extend(p0, transit, safe, spacing, options, left if options.lane_ends == "needed" else None)
    if not _all_inside(p0, p, safe):
        p, tr, moved = p0, transit, 0
    if p is not p0:
        left = unswept(p, water_g, spacing, swept=swept_g)
    q, passes = p, 0
    parts = polygons_of(left)
    gone = []   # the legs the passes took out (the transits they replaced, the legs they split)
    contours = safe_in = None
    # passes, then passes for what those left (a pass beside a piece may leave a corner of it)
    for _ in range(ROUNDS if options.passes else 0):
        pieces = _pieces(parts, spacing)
        if not len(pieces):
            break
        if contours is None:
            contours, safe_in = made.result()
        ins = _insertions(q, tr, _passes(pieces, contours, safe, safe_in, spacing), safe, spacing,
                          at_end=at_end, transits=options.transits)
        if not ins:
            break
        q2, tr2 = _apply(q, tr, ins)
        if not _all_inside(q, q2, safe):
            break
        # the water left less the swath of the new legs (a pass's, its connections'), each
        # piece less those near it (path/swath_long.py take_off_each). The passes of the next
        # round are for what that leaves of the pieces big enough for one (a piece of a
        # difference lies in a piece before it); the legs a pass took out were transits, over
        # water the lanes mostly sweep, and what only they swept comes back below
        parts = take_off_each(parts, swaths_of_new(q, q2, spacing))
        gone.append(_new_legs(q2, q))
        q, tr, passes = q2, tr2, passes + len(ins)
    # a vertex within 2 cm of the one before would be the same waypoint once rounded to 1e-7
    # degree: dropped (the legs then move by under 2 cm, within the sail area's 5 cm inset)
    keep = np.r_[True, np.hypot(*np.diff(q, axis=0).T) > 0.02] if len(q) > 1 else np.ones(len(q), bool)
    q1, q = q, q[keep]
    if made is not None:
        made.join()

    def leaves(after):   # the water a track like the finished one leaves (path/swath_update.py)
        return left_after(parts, q1, after, water_g, spacing / 2 + ROUNDING_M, SWATH_CHUNK, swept=swept_g,
                          gone=np.concatenate(gone) if gone else None, close=0.02)
    return EdgeResult(q, moved, passes, _length(q) - _length(p0), leaves)


def pass_shapes(water_g: BaseGeometry, safe: BaseGeometry, spacing: float):
    """:func:`_pass_geometry` of ``water_g`` and ``safe`` made on a thread of its own (GEOS runs
    without the GIL), from geometries of the thread's own: a
    :class:`~gbnn_mission.geo.gridding.Beside`, whose ``result()`` is (contours, sail area)."""
    from gbnn_mission.geo.gridding import Beside
    return Beside(_pass_geometry, *shapely.from_wkb(shapely.to_wkb([water_g, safe])), spacing)


def _pass_geometry(water_g: BaseGeometry, safe: BaseGeometry, spacing: float):
    """What the passes are made with: :func:`_contours` of ``water_g`` and the sail area ``safe``
    a hair smaller (5 mm: an end cut exactly on the edge may test outside ``safe``), prepared and
    cut into boxes (path/local.py :class:`Local`)."""
    safe_in = safe.buffer(-0.005)
    shapely.prepare(safe_in)
    return _contours(water_g, spacing), Local(safe_in)


def _new_leg_index(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The indices of the legs of ``after`` that are not legs of ``before`` (the same two end
    points, in the same order)."""
    if len(after) < 2:
        return np.zeros(0, np.int64)
    if len(before) < 2:
        return np.arange(len(after) - 1)

    def rows(p):   # each leg's four coordinates as 32 bytes (+ 0.0: -0.0 is 0.0)
        return np.ascontiguousarray(np.hstack([p[:-1], p[1:]]) + 0.0).view(np.dtype((np.void, 32))).ravel().tolist()
    old = set(rows(before))
    return np.flatnonzero([leg not in old for leg in rows(after)])


def _new_legs(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The legs ((M, 2, 2): a, b) of ``after`` that are not legs of ``before``."""
    k = _new_leg_index(before, after)
    return np.stack([after[k], after[k + 1]], axis=1)


def swaths_of_new(before: np.ndarray, after: np.ndarray, spacing: float) -> np.ndarray:
    """The swaths (not unioned) of the legs of ``after`` that ``before`` does not have, either
    way round, each once (a pass's way back along itself adds no water), each run of consecutive
    ones as one line (path/swath_long.py ``distinct_runs``)."""
    lines = distinct_runs(np.asarray(after, float), SWATH_CHUNK, before=before)
    return shapely.buffer(lines, spacing / 2 + ROUNDING_M, quad_segs=8)


def swath_of_new(before: np.ndarray, after: np.ndarray, spacing: float) -> BaseGeometry:
    """The swath of the legs of ``after`` that ``before`` does not have (:func:`swaths_of_new`
    unioned)."""
    return shapely.union_all(swaths_of_new(before, after, spacing))


def _all_inside(before: np.ndarray, after: np.ndarray, safe) -> bool:
    """Every leg of ``after`` that is not a leg of ``before`` lies inside ``safe``."""
    if len(after) < 2:
        return True
    new = _new_legs(before, after)
    if not len(new):
        return True
    return bool(shapely.covers(safe, shapely.linestrings(new)).all())


class SweptWater:
    """The water a vehicle's own track has swept, fix by fix (a replan's remainder is the water
    not yet swept). ``add`` takes positions in projected metres; :meth:`remaining` is the water
    left; :meth:`share` the share swept. A gap in the fixes (``break_track``) is not joined."""

    def __init__(self, water: BaseGeometry, spacing: float) -> None:
        self.water = water
        self.spacing = float(spacing)
        self._done: list[BaseGeometry] = []
        self._run: list[tuple[float, float]] = []
        self._swept: BaseGeometry = shapely.Polygon()

    def add(self, e: float, n: float) -> None:
        """One fix at (e, n) projected metres."""
        self._run.append((float(e), float(n)))
        if len(self._run) >= 200:   # fold long runs in now and then: unions of a few big pieces
            self._fold(keep_last=True)

    def break_track(self) -> None:
        """Forget the last fix: the next is not joined to it."""
        self._fold(keep_last=False)

    def _fold(self, *, keep_last: bool) -> None:
        if self._run:
            self._swept = shapely.union(self._swept, swath(self._run, self.spacing))
        self._run = self._run[-1:] if keep_last else []

    @property
    def swept(self) -> BaseGeometry:
        """The water swept so far (projected metres)."""
        if self._run:
            return shapely.union(self._swept, swath(self._run, self.spacing))
        return self._swept

    def remaining(self) -> BaseGeometry:
        """The water not yet swept."""
        return shapely.difference(self.water, self.swept)

    def share(self) -> float:
        a = self.water.area
        return 1.0 if a == 0 else float(shapely.intersection(self.water, self.swept).area / a)


def track_clear(grid, track_cells, hazards_m: BaseGeometry | None) -> bool:
    """True if no leg of a track (``track_cells``: (N, 2) float cells of ``grid``, as
    :class:`~gbnn_mission.pipeline.GridPlan` ``track`` and the service's ``Replan.track`` hold
    it) touches ``hazards_m`` (obstacles grown by their clearance, projected metres): checked
    exactly, for a mission planned before an obstacle arrived. (A route's cells in sight over
    the free cells, path/route.py ``route_clear``, says the same of the route only: the lane ends
    and passes of the edge stage run beyond its cells.)"""
    if hazards_m is None or hazards_m.is_empty:
        return True
    p = grid.cell_to_metres(np.asarray(track_cells, float).reshape(-1, 2))
    if len(p) == 1:
        return not hazards_m.intersects(shapely.Point(p[0]))
    legs = shapely.linestrings(np.stack([p[:-1], p[1:]], axis=1))
    return not bool(shapely.intersects(hazards_m, legs).any())
