"""The water a changed track leaves, from the water the track before it left (path/swath.py).

The edge stage's passes change a track in a few places: a pass and its connections are new
legs, the transit a pass replaces and a leg a detour splits are legs lost. The water the new
track leaves is then the water the old one left less the swath of the new legs, and back the
water only the lost legs swept, less the swath of the new track near it (:func:`left_after`):
the same set as the water less the whole new swath, without making that swath.

A lost leg is often swept by the new track all the same, and proving so is quicker than
computing its water: a leg split by a detour (its stretches are legs of the new track, end to
end, :func:`alongside`), or a transit across lanes the new track sails along v, a spacing apart,
whose rectangles (a lane's swath without its round ends) cover the lost leg's swath over their
span of u: what is left of it there is computed, not the rest (:func:`off_lanes`).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from gbnn_mission.path.swath_long import distinct_runs, leg_keys, polygons_of, runs_of, take_off_each

#: Coordinates this close (m) are the same.
EPS = 1e-9


def legs_of(p: np.ndarray) -> np.ndarray:
    """The legs ((N - 1, 2, 2): a, b) of track ``p``."""
    p = np.asarray(p, float).reshape(-1, 2)
    return np.stack([p[:-1], p[1:]], axis=1) if len(p) > 1 else np.zeros((0, 2, 2))


def left_after(parts: np.ndarray, before: np.ndarray, after: np.ndarray, water: BaseGeometry, r: float,
               chunk: int, *, swept: BaseGeometry | None = None, gone: np.ndarray | None = None,
               close: float = 0.0) -> np.ndarray:
    """The polygons of the water track ``after`` leaves (``water`` less ``swept``, less ``after``
    grown by ``r``), from ``parts``: those track ``before`` left (less the swath of ``gone``, legs
    ((M, 2, 2)) sailed since that ``after`` may have lost). ``parts`` less the swath of the legs
    ``after`` has and ``before`` has not (either way round), and back the water only the legs it
    lost swept (those of ``before`` and ``gone`` it has not, but the ones it sweeps all the same:
    :func:`alongside` within ``close``, and where :func:`off_lanes` says lanes do), less the swath of its legs near that
    water (in runs of consecutive legs, as :func:`~gbnn_mission.path.swath_long.distinct_runs`).
    The same set as the water less the swath of ``after`` (to within ``close`` of the swath's
    edge), to the polygons of round ends; a valid MultiPolygon's polygons."""
    before = np.asarray(before, float).reshape(-1, 2)
    after = np.asarray(after, float).reshape(-1, 2)
    new = distinct_runs(after, chunk, before=before) if len(before) > 1 else distinct_runs(after, chunk)
    if len(new):
        parts = take_off_each(parts, shapely.buffer(new, r, quad_segs=8))
    lost = legs_of(before)
    if gone is not None and len(gone):
        lost = np.concatenate([lost, np.asarray(gone, float).reshape(-1, 2, 2)])
    if not len(lost) or len(after) < 2:
        return parts
    own = leg_keys(lost.reshape(-1, 2))[0::2]   # each lost leg's key, its two ends in one order
    lost = lost[~np.isin(own, leg_keys(after)) & np.any(np.abs(lost[:, 0] - lost[:, 1]) > EPS, axis=1)]
    legs = legs_of(after)
    tree = shapely.STRtree(shapely.linestrings(legs))
    if len(lost) and close:
        at, of = tree.query(shapely.linestrings(lost), predicate="dwithin", distance=close)
        lost = np.delete(lost, alongside(lost, at, legs[of], close), axis=0)
    off = off_lanes(lost, legs, r) if len(lost) else []
    if not off:
        return parts
    # the lost legs' swaths where the lanes do not hold them
    k, ua, ub = (np.asarray(z) for z in zip(*off))
    sw = shapely.buffer(shapely.linestrings(lost), r, quad_segs=8)
    lo, hi = lost[:, :, 1].min(axis=1) - 2 * r, lost[:, :, 1].max(axis=1) + 2 * r
    bits = shapely.intersection(sw[k], shapely.box(ua, lo[k], ub, hi[k]))
    back = polygons_of(shapely.intersection(water, shapely.union_all(bits)))
    if swept is not None and not swept.is_empty and len(back):
        back = polygons_of(shapely.difference(shapely.multipolygons(back), swept))
    if not len(back):
        return parts
    near = np.unique(tree.query(back, predicate="dwithin", distance=r)[1])
    if len(near):
        back = take_off_each(back, shapely.buffer(runs_of(after, near, chunk), r, quad_segs=8))
    if not len(back):
        return parts
    # joined with the pieces they touch (water only a lost leg swept may share an edge with the
    # water left beside it), so that the polygons stay a valid MultiPolygon's
    touch = np.zeros(len(parts), bool)
    if len(parts):
        touch[np.unique(shapely.STRtree(parts).query(back, predicate="intersects")[1])] = True
    return np.r_[parts[~touch], polygons_of(shapely.union_all(np.r_[parts[touch], back]))]


def alongside(lost: np.ndarray, at: np.ndarray, near: np.ndarray, close: float) -> np.ndarray:
    """The indices of the legs ``lost`` ((M, 2, 2)) that lie along others all their length: the
    legs ``near`` ((K, 2, 2), each near lost leg ``at``) with both ends within ``close`` of its
    line cover it from end to end (their stretches along it meeting, to within ``close``)."""
    if not len(at):
        return np.zeros(0, np.int64)
    p, q = lost[at, 0], lost[at, 1]
    d = q - p
    n2 = np.einsum("ij,ij->i", d, d)
    ln = np.sqrt(n2)
    a, b = near[:, 0], near[:, 1]
    ta = np.einsum("ij,ij->i", a - p, d) / n2
    tb = np.einsum("ij,ij->i", b - p, d) / n2
    off = np.maximum(np.abs(_cross(d, a - p)), np.abs(_cross(d, b - p))) / ln
    on = off <= close
    k, lo, hi, slack = at[on], np.minimum(ta, tb)[on], np.maximum(ta, tb)[on], (close / ln)[on]
    o = np.lexsort((lo, k))
    k, lo, hi, slack = k[o], lo[o], hi[o], slack[o]
    out = []
    for i, s, e in _groups(k):
        reach = np.maximum.accumulate(hi[s:e])   # how far along the stretches so far reach
        gaps = lo[s + 1:e] > reach[:-1] + slack[s]
        if lo[s] <= slack[s] and reach[-1] >= 1.0 - slack[s] and not gaps.any():
            out.append(i)
    return np.asarray(out, np.int64)


def off_lanes(lost: np.ndarray, legs: np.ndarray, r: float) -> list[tuple[int, float, float]]:
    """Where the swath (grown by ``r``) of each leg of ``lost`` ((M, 2, 2)) may leave the
    rectangles of the lanes among ``legs`` (the legs along v, those of one u that meet joined; a
    lane's rectangle is its swath without its round ends, r either side of it): (leg, u from,
    u to), the stretches of the swath's span of u outside the bands (r either side) of the lanes
    that hold its span of v there. Spans of v are compared to a micrometre, on the lanes' side."""
    p, q = lost[:, 0], lost[:, 1]
    u0, u1 = np.minimum(p[:, 0], q[:, 0]) - r, np.maximum(p[:, 0], q[:, 0]) + r
    x, v0, v1 = _lanes(legs)
    if not len(x) or not len(lost):
        return [(i, float(u0[i]), float(u1[i])) for i in range(len(lost))]
    cols, ci = np.unique(x, return_inverse=True)
    base = float(min(v0.min(), lost[:, :, 1].min())) - r - 2.0   # every v of a key or a query above it
    keys = ci.astype(np.int64) << 40 | np.floor((v0 - base) * 1e6).astype(np.int64)
    # every (lost leg, lane column) pair within reach: columns [a, b) of each leg
    a = np.searchsorted(cols, u0 - r, side="left")
    b = np.searchsorted(cols, u1 + r, side="right")
    n = np.maximum(b - a, 0)
    m = np.repeat(np.arange(len(lost)), n)
    j = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(a, n)
    c = cols[j]
    # the swath's span of v over the band [c - r, c + r]: the leg's over [c - 2r, c + 2r], and r
    pm, qm = p[m], q[m]
    du = qm[:, 0] - pm[:, 0]
    flat = np.abs(du) <= EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(flat, 0.0, np.clip((c - 2 * r - pm[:, 0]) / du, 0.0, 1.0))
        tb = np.where(flat, 1.0, np.clip((c + 2 * r - pm[:, 0]) / du, 0.0, 1.0))
    va, vb = pm[:, 1] + ta * (qm[:, 1] - pm[:, 1]), pm[:, 1] + tb * (qm[:, 1] - pm[:, 1])
    lo, hi = np.minimum(va, vb) - r, np.maximum(va, vb) + r
    # the lane of that column starting last at or below lo (to a micrometre below), and whether
    # it reaches hi
    k = np.searchsorted(keys, j.astype(np.int64) << 40 | np.floor((lo - base) * 1e6 - 1.0).astype(np.int64),
                        side="right") - 1
    ok = (k >= 0) & (ci[np.maximum(k, 0)] == j) & (v1[np.maximum(k, 0)] >= hi)
    # each leg's span of u less the bands of the lanes that hold its swath there
    out = []
    m, c = m[ok], c[ok]
    cut = np.searchsorted(m, np.arange(len(lost) + 1))
    for i in range(len(lost)):
        cur = u0[i]
        for cc in c[cut[i]:cut[i + 1]].tolist():
            if cc - r > cur + EPS:
                out.append((i, cur, cc - r))
            cur = max(cur, cc + r)
        if cur < u1[i] - EPS:
            out.append((i, cur, u1[i]))
    return out


def _lanes(legs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lanes among ``legs`` (those along v): (u, v from, v to) each, sorted by u and then
    v; a lane of one u that starts where the one before it ends (or before) joined with it."""
    a, b = legs[:, 0], legs[:, 1]
    along = (np.abs(a[:, 0] - b[:, 0]) <= EPS) & (np.abs(a[:, 1] - b[:, 1]) > EPS)
    x = a[along, 0]
    v0 = np.minimum(a[along, 1], b[along, 1])
    v1 = np.maximum(a[along, 1], b[along, 1])
    o = np.lexsort((v0, x))
    x, v0, v1 = x[o], v0[o], v1[o]
    if not len(x):
        return x, v0, v1
    # a new lane where the u changes or the one before ends short of it (a lane inside the one
    # before it is then a lane of its own: fewer joined, never a wrong join)
    start = np.flatnonzero(np.r_[True, (np.diff(x) > EPS) | (v0[1:] > v1[:-1] + EPS)])
    return x[start], v0[start], np.maximum.reduceat(v1, start)


def _groups(k: np.ndarray):
    """(value, start, end) of each run of equal values of the sorted ``k``."""
    if not len(k):
        return
    at = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    for s, e in zip(at.tolist(), np.r_[at[1:], len(k)].tolist()):
        yield int(k[s]), s, e


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 2-D cross products of the rows of ``a`` and ``b``."""
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
