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
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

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


def swath(track, spacing: float) -> BaseGeometry:
    """The water a sensor of swath ``spacing`` sweeps along ``track`` ((N, 2) metres): the track
    grown by half the spacing (plus :data:`ROUNDING_M`), joined and ended round."""
    p = np.asarray(track, float).reshape(-1, 2)
    if len(p) == 0:
        return shapely.Polygon()
    r = spacing / 2 + ROUNDING_M
    if len(p) == 1 or not np.any(p[1:] != p[:-1]):
        return shapely.Point(p[0]).buffer(r, quad_segs=8)
    if len(p) <= SWATH_CHUNK:
        return shapely.LineString(p).buffer(r, quad_segs=8)
    # a long track in pieces of SWATH_CHUNK vertices, their buffers unioned: the same area
    # (to a millionth) in an eighth of the time of one buffer of a track that crosses itself
    pieces = [shapely.LineString(p[i:i + SWATH_CHUNK + 1]) for i in range(0, len(p) - 1, SWATH_CHUNK)]
    return shapely.union_all(shapely.buffer(np.array(pieces, dtype=object), r, quad_segs=8))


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
    ``passes`` inserted, ``added_m`` path added."""

    track: np.ndarray
    extended: int
    passes: int
    added_m: float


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
    """:func:`_need` of every lane end ``pts`` (heading ``sgn`` along v) at once."""
    out = np.zeros(len(pts))
    pieces = [] if left is None else [g for g in shapely.get_parts(left) if g.area > 1e-6]
    if not pieces or not len(pts):
        return out
    pieces = np.array(pieces, dtype=object)
    tree = shapely.STRtree(pieces)
    r = spacing / 2
    v0 = np.minimum(pts[:, 1], pts[:, 1] + sgn * reach)
    v1 = np.maximum(pts[:, 1], pts[:, 1] + sgn * reach)
    bands = shapely.box(pts[:, 0] - r, v0, pts[:, 0] + r, v1)
    bi, pi = tree.query(bands)
    if not len(bi):
        return out
    parts = [shapely.clip_by_rect(pieces[j], px - r, a, px + r, b)   # far quicker than intersection
             for j, px, a, b in zip(pi.tolist(), pts[bi, 0].tolist(), v0[bi].tolist(), v1[bi].tolist())]
    coords, which = shapely.get_coordinates(np.array(parts, dtype=object), return_index=True)
    if not len(coords):
        return out
    k = bi[which]
    x = coords[:, 0] - pts[k, 0]
    dv = sgn[k] * (coords[:, 1] - pts[k, 1])
    need = dv - np.sqrt(np.maximum(r * r - x * x, 0.0))
    np.maximum.at(out, k, need)
    return np.maximum(out, 0.0)


def _need(pieces, tree, p: np.ndarray, sg: float, spacing: float, reach: float) -> float:
    """How far the lane end at ``p`` (heading ``sg`` along v) must run on for its swath's round
    end to sweep the unswept water (``pieces``, in an STRtree) in its band ahead: a point x
    across and d ahead is swept once the end is at d - sqrt((s/2)^2 - x^2) (a convex function,
    so its largest value over a piece is at one of the piece's vertices)."""
    r = spacing / 2
    band = shapely.box(p[0] - r, min(p[1], p[1] + sg * reach), p[0] + r, max(p[1], p[1] + sg * reach))
    t = 0.0
    x0, y0, x1, y1 = band.bounds
    for k in tree.query(band).tolist():
        part = shapely.clip_by_rect(pieces[k], x0, y0, x1, y1)
        if part.is_empty or part.area < 1e-6:
            continue
        c = shapely.get_coordinates(part)
        x, dv = c[:, 0] - p[0], sg * (c[:, 1] - p[1])
        t = max(t, float(np.max(dv - np.sqrt(np.maximum(r * r - x * x, 0.0)))))
    return t


def _extend(track: np.ndarray, transit: np.ndarray, safe, spacing: float, opts: EdgeOptions,
            left: BaseGeometry | None = None):
    """Step 1 of :func:`complete_edges`: each lane end (a vertex where a sweeping leg along the
    lanes ends, or one begins) moved on along its lane towards the edge of ``safe``: with
    ``lane_ends="needed"``, only as far as its swath needs to sweep the water ``left`` unswept
    in its band (:func:`_need`). At the start (where the vehicle begins) the track goes out and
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
    cand = []
    for i in range(n):
        if i > 0 and along[i - 1] and (i == n - 1 or not (along[i] and np.sign(d[i, 1]) == np.sign(d[i - 1, 1]))):
            cand.append((i, float(np.sign(d[i - 1, 1])), i + 1))   # a lane's end; its other leg to i + 1
        elif i < n - 1 and along[i] and (i == 0 or not along[i - 1]):
            cand.append((i, -float(np.sign(d[i, 1])), i - 1))      # a lane's start; from i - 1
    if not cand:
        return p, transit, 0
    idx = np.array([c[0] for c in cand])
    sgn = np.array([c[1] for c in cand])
    rays = shapely.linestrings(np.stack([p[idx], p[idx] + np.column_stack([np.zeros(len(idx)), sgn * reach])], axis=1))
    # how far each ray stays in the sail area: the part of it from its start inside ``safe``
    inside = shapely.intersection(rays, safe)
    moved, out_back = 0, {}
    m = len(cand)
    t = np.zeros(m)
    for k, (i, sg, j) in enumerate(cand):   # how far each ray runs in the sail area from its start
        for seg in shapely.get_parts(inside[k]):
            c = np.asarray(seg.coords) if seg.geom_type == "LineString" else np.zeros((0, 2))
            if len(c) and (np.abs(c[0] - p[i]).max() < 1e-6 or np.abs(c[-1] - p[i]).max() < 1e-6):
                t[k] = abs(c[-1, 1] - c[0, 1])
                break
    t = np.maximum(t - short - 1e-3, 0.0)
    if opts.lane_ends == "needed":
        t = np.minimum(t, _needs(left, p[idx], sgn, spacing, reach) + 0.01)
    # the other leg at the vertex (the lane's is the one it runs on along): a step of one cell
    # may turn with it (its two cells stay on the track, one on each lane), a longer leg sweeps
    # cells between its ends, so the vertex stays and the track goes out and back
    jdx = np.array([c[2] for c in cand])
    other = np.where(((jdx >= 0) & (jdx < n))[:, None], track[np.clip(jdx, 0, n - 1)] - track[idx], 0.0)
    bounce = (idx == 0) | (np.hypot(other[:, 0], other[:, 1]) > 1.5 * spacing)
    go = t > 1e-3
    q = p[idx] + np.column_stack([np.zeros(m), sgn * t])
    # every proposal at once, each checked with its neighbours where they are proposed to be
    prop = p.copy()
    prop[idx[go & ~bounce]] = q[go & ~bounce]
    orig = {(tuple(a), tuple(b)) for a, b in zip(track[:-1].tolist(), track[1:].tolist())}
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
    del orig
    if out_back:
        pts, tr = [], []
        for i in range(n):
            pts.append(p[i])
            if i in out_back:
                pts += [out_back[i], p[i]]
                tr += [False, False]
            if i < n - 1:
                tr.append(bool(transit[i]))
        return np.asarray(pts, float), np.asarray(tr, bool), moved
    return p, transit, moved


def _pieces(left: BaseGeometry, spacing: float) -> list[BaseGeometry]:
    least = MIN_PIECE_CELLS * spacing * spacing
    return [g for g in shapely.get_parts(left) if g.geom_type == "Polygon" and g.area >= least]


def _contours(water_g, spacing: float):
    """The water's edges moved :data:`PASS_OFFSETS` spacings inside it, as lines (None where a
    channel is too narrow for one)."""
    out = []
    for f in PASS_OFFSETS:
        inner = water_g.buffer(-f * spacing, quad_segs=8)
        rings = [shapely.LinearRing(r.coords) for g in shapely.get_parts(inner) if g.geom_type == "Polygon"
                 for r in [g.exterior, *g.interiors]]
        if rings:
            lines = shapely.union_all(rings)
            shapely.prepare(lines)
            out.append(lines)
    return out


def _candidates(piece, contours, safe, spacing: float, safe_in):
    """Ways to sweep ``piece``: the stretch of each contour beside it, the midline of its
    minimum rotated rectangle (a thin piece along no contour), a visit to its inner point."""
    near_box = piece.buffer(spacing / 2 + 2 * ROUNDING_M, quad_segs=4)
    for lines in contours:
        near = shapely.intersection(lines, near_box)
        near = shapely.line_merge(near) if near.geom_type == "MultiLineString" else near
        parts = []
        for line in shapely.get_parts(near):
            if line.geom_type != "LineString" or line.length < 1e-3:
                continue
            simple = line.simplify(spacing / 50)
            c = np.asarray((simple if safe.covers(simple) else line).coords)
            if safe.covers(shapely.LineString(c)):
                parts.append(c)
        if parts:
            yield parts
    rect = shapely.minimum_rotated_rectangle(piece)
    if rect.geom_type == "Polygon":
        c = np.asarray(rect.exterior.coords)[:4]
        sides = np.hypot(*np.diff(np.vstack([c, c[:1]]), axis=0).T)
        k = int(np.argmax(sides[:2]))   # the long sides are k and k + 2
        a = (c[k] + c[(k + 3) % 4]) / 2
        b = (c[(k + 1) % 4] + c[(k + 2) % 4]) / 2
        # cut by a sail area a hair smaller: an end cut exactly on the edge may test outside it
        mid = shapely.intersection(shapely.LineString([a, b]), safe_in)
        parts = [np.asarray(g.coords) for g in shapely.get_parts(mid)
                 if g.geom_type == "LineString" and g.length > 1e-3]
        if parts:
            yield parts
    q = shapely.intersection(piece, safe_in)
    at = (q if not q.is_empty else piece).representative_point()
    if safe.covers(at):
        yield [np.asarray(at.coords)]


def _passes(pieces, water_g, safe, spacing: float) -> list[np.ndarray]:
    """Step 2: for each unswept piece, the candidate (:func:`_candidates`) that sweeps most of
    it, the shortest of those within 0.1 % of the best."""
    contours = _contours(water_g, spacing)
    safe_in = safe.buffer(-0.005)
    out = []
    for piece in pieces:
        scored = []
        for parts in _candidates(piece, contours, safe, spacing, safe_in):
            done = shapely.union_all([swath(c, spacing) for c in parts])
            scored.append((float(shapely.intersection(piece, done).area), sum(_length(c) for c in parts), parts))
        if not scored:
            continue
        top = max(s[0] for s in scored)
        if top <= 0:
            continue
        best = min((s for s in scored if s[0] >= 0.999 * top), key=lambda s: s[1])
        out.extend(best[2])
    return out


def _insertions(track: np.ndarray, transit: np.ndarray, passes, safe, spacing: float, *,
                at_end: bool, transits: bool):
    """Step 3: for each pass, where it costs least: (leg index, position along the leg 0..1,
    points to sail from there, replace-the-leg flag). Candidates: in place of a transit leg
    (either way round), after the last vertex (``at_end``), or out and back from the point of a
    leg nearest either end of the pass, among the legs within a few spacings of it."""
    legs = shapely.linestrings(np.stack([track[:-1], track[1:]], axis=1)) if len(track) > 1 else np.array([])
    tree = shapely.STRtree(legs) if len(legs) else None
    used, detours = set(), set()   # legs a pass replaces / legs with a detour: one or the other
    out = []
    for ps in passes:
        best = None
        plen = _length(ps)
        ends = [ps, ps[::-1]] if len(ps) > 1 else [ps]
        cands = []
        if tree is not None:
            box = shapely.LineString(ps).buffer(4 * spacing) if len(ps) > 1 else shapely.Point(ps[0]).buffer(4 * spacing)
            for k in tree.query(box).tolist():
                a, b = track[k], track[k + 1]
                if k in used:
                    continue
                if transits and transit[k] and k not in detours:
                    for q in ends:
                        cost = math.dist(a, q[0]) + plen + math.dist(q[-1], b) - math.dist(a, b)
                        cands.append((cost, k, 0.0, q, True))
                for q in ends:
                    t = float(legs[k].project(shapely.Point(q[0]), normalized=True))
                    x = a + (b - a) * t
                    cost = math.dist(x, q[0]) + plen + math.dist(q[-1], x)
                    cands.append((cost, k, t, np.vstack([q, x[None]]), False))
                    if len(q) > 2:   # out along the pass and back along it (its far end may not see x)
                        cost = 2 * (math.dist(x, q[0]) + plen)
                        cands.append((cost, k, t, np.vstack([q, q[-2::-1], x[None]]), False))
        if at_end and len(track) and len(track) - 1 not in used:   # one pass after the end
            for q in ends:
                cands.append((math.dist(track[-1], q[0]) + plen, len(track) - 1, 1.0, q, False))
        for cost, k, t, q, repl in sorted(cands, key=lambda c: c[0]):
            repl = repl or k == len(track) - 1   # after the end: nothing may follow on that "leg"
            start = track[k] if k == len(track) - 1 or repl and k < len(track) - 1 else \
                (track[k] + (track[k + 1] - track[k]) * t)
            pts = np.vstack([start[None], q])
            if repl and k < len(track) - 1:
                pts = np.vstack([pts, track[k + 1][None]])
            seg = shapely.LineString(pts) if len(pts) > 1 else None
            if seg is not None and not safe.covers(seg):
                continue
            best = (k, t, q, repl)
            break
        if best is not None:
            (used if best[3] else detours).add(best[0])
            out.append(best)
    return out


def _apply(track: np.ndarray, transit: np.ndarray, ins) -> tuple[np.ndarray, np.ndarray]:
    """The track with the insertions made (in track order), and each new leg's transit flag."""
    by_leg: dict[int, list] = {}
    for k, t, q, repl in ins:
        by_leg.setdefault(k, []).append((t, q, repl))
    pts, tr = [track[0]], []
    n = len(track)
    for k in range(n):
        for t, q, repl in sorted(by_leg.get(k, []), key=lambda x: x[0]):
            if k == n - 1:   # after the last vertex
                for c in q:
                    pts.append(c)
                    tr.append(False)
                continue
            if not repl:
                x = track[k] + (track[k + 1] - track[k]) * t
                if math.dist(x, pts[-1]) > 1e-9:
                    pts.append(x)
                    tr.append(bool(transit[k]))
            for c in q:
                pts.append(c)
                tr.append(False)
        if k + 1 < n:
            replaced = any(r for _, _, r in by_leg.get(k, []))
            pts.append(track[k + 1])
            tr.append(False if replaced else bool(transit[k]))
    p = np.asarray(pts, float)
    keep = np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-9]
    t_arr = np.asarray(tr, bool)
    return p[keep], t_arr[keep[1:]]


def complete_edges(track: np.ndarray, transit: np.ndarray, water_g: BaseGeometry, safe: BaseGeometry,
                   spacing: float, *, at_end: bool = True, swept_g: BaseGeometry | None = None,
                   options: EdgeOptions = EdgeOptions()) -> EdgeResult:
    """The route ``track`` ((N, 2) grid metres: u across the lanes, v along them; ``transit``
    per leg) finished to the edges of ``water_g`` (grid metres; module doc), every new or moved
    leg inside ``safe`` (:func:`sail_area`). ``at_end``: a pass may be sailed after the last
    vertex (not when the route must end where it ends, e.g. before the way home). ``swept_g``:
    water swept already (a replan's remainder is the water not yet swept).

    Returns an :class:`EdgeResult`; when any leg of the result would leave ``safe`` (which the
    checks above do not let happen) the route is returned unchanged."""
    p0 = np.asarray(track, float).reshape(-1, 2)
    transit = np.asarray(transit, bool)
    shapely.prepare(safe)
    done = swath(p0, spacing)
    if swept_g is not None and not swept_g.is_empty:
        done = shapely.union(done, swept_g)
    left = shapely.difference(water_g, done)
    p, tr, moved = _extend(p0, transit, safe, spacing, options, left if options.lane_ends == "needed" else None)
    if not _all_inside(p0, p, safe):
        p, tr, moved = p0, transit, 0
    if p is not p0:
        done = swath(p, spacing)
        if swept_g is not None and not swept_g.is_empty:
            done = shapely.union(done, swept_g)
        left = shapely.difference(water_g, done)
    q, passes = p, 0
    # passes, then passes for what those left (a pass beside a piece may leave a corner of it)
    for _ in range(ROUNDS if options.passes else 0):
        pieces = _pieces(left, spacing)
        if not pieces:
            break
        ins = _insertions(q, tr, _passes(pieces, water_g, safe, spacing), safe, spacing,
                          at_end=at_end, transits=options.transits)
        if not ins:
            break
        q2, tr2 = _apply(q, tr, ins)
        if not _all_inside(q, q2, safe):
            break
        # the water left less the swath of the new legs (a pass's, its connections'); the
        # legs a pass replaces were transits, over water the lanes sweep
        left = shapely.difference(left, swath_of_new(q, q2, spacing))
        q, tr, passes = q2, tr2, passes + len(ins)
    # a vertex within 2 cm of the one before would be the same waypoint once rounded to 1e-7
    # degree: dropped (the legs then move by under 2 cm, within the sail area's 5 cm inset)
    keep = np.r_[True, np.hypot(*np.diff(q, axis=0).T) > 0.02] if len(q) > 1 else np.ones(len(q), bool)
    q = q[keep]
    return EdgeResult(q, moved, passes, _length(q) - _length(p0))


def _new_legs(before: np.ndarray, after: np.ndarray) -> list:
    """The legs ((a, b) pairs) of ``after`` that are not legs of ``before``."""
    old = {(tuple(a), tuple(b)) for a, b in zip(before[:-1].tolist(), before[1:].tolist())}
    return [(a, b) for a, b in zip(after[:-1].tolist(), after[1:].tolist()) if (tuple(a), tuple(b)) not in old]


def swath_of_new(before: np.ndarray, after: np.ndarray, spacing: float) -> BaseGeometry:
    """The swath of the legs of ``after`` that ``before`` does not have."""
    new = _new_legs(before, after)
    if not new:
        return shapely.Polygon()
    legs = shapely.linestrings(np.array(new, float))
    return shapely.union_all(shapely.buffer(legs, spacing / 2 + ROUNDING_M, quad_segs=8))


def _all_inside(before: np.ndarray, after: np.ndarray, safe) -> bool:
    """Every leg of ``after`` that is not a leg of ``before`` lies inside ``safe``."""
    if len(after) < 2:
        return True
    new = _new_legs(before, after)
    if not new:
        return True
    legs = shapely.linestrings(np.array(new, float))
    return bool(shapely.covers(safe, legs).all())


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
