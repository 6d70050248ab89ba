"""The water a long track leaves unswept (path/swath.py :func:`~gbnn_mission.path.swath.unswept`).

A track of thousands of vertices is buffered in pieces (one buffer of a track that crosses or
doubles back on itself costs many times the buffers of its pieces). Two ways to take them off
the water, both the same set as the water less the whole swath:

- :func:`take_off` (the default): each piece's buffer off the water its predecessors left, only
  off the pieces of that water within its bounds. Where little is left (a finished track: the
  exported one, or the route after its lane ends) most of the water is gone after the first
  pieces and the rest is cheap; no union of the pieces' buffers (GEOS merging their long shared
  edges) is made. Each leg is buffered once: a leg sailed before, either way (the way back of an
  out-and-back), adds no water, and buffering a line that doubles back on itself is slow.
- ``in_strips``: the water cut in strips across the lanes, and in each strip the union of the
  buffers of the lines within reach of it off its water (the strips on two threads; each leg
  once, as above). Quicker where much is left that every piece touches (the route before its
  lane ends: the band of water along each edge past the lanes' ends is one long piece each
  buffer would cut again), and than one union of every buffer, whose long shared edges GEOS
  merges slowly. The result comes in pieces cut at the strips' edges.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

#: Strips of the water across the lanes for a route's swath (:func:`_unswept_strips`): 12 took
#: 0.050-0.055 s on the 2 km survey's route at 2 m, against 0.09 s for one union of its buffers
#: (two halves on two threads either way).
STRIPS = 12


def leg_keys(p: np.ndarray) -> np.ndarray:
    """Each leg of ``p`` as 32 bytes: its two ends in one order (either way round the same;
    + 0.0: -0.0 is 0.0)."""
    a, b = p[:-1], p[1:]
    swap = ((a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1])))[:, None]
    key = np.ascontiguousarray(np.hstack([np.where(swap, b, a), np.where(swap, a, b)]) + 0.0)
    return key.view(np.dtype((np.void, 32))).ravel()


def distinct_runs(p: np.ndarray, chunk: int, *, before: np.ndarray | None = None) -> np.ndarray:
    """The lines of track ``p`` ((N, 2)) with each leg once: a leg whose two ends (either way
    round) a leg before it had is left out, as are legs of no length and, with ``before`` (a
    track), the legs it has; what is left in runs of consecutive legs, at most ``chunk`` legs a
    line (without ``before``, a track of one point over and over is that point)."""
    if len(p) < 2:
        return np.zeros(0, dtype=object)
    a, b = p[:-1], p[1:]
    key = leg_keys(p)
    _, first = np.unique(key, return_index=True)
    keep = np.zeros(len(a), bool)
    keep[first] = True
    keep &= np.any(a != b, axis=1)
    if before is not None and len(before) > 1:
        keep &= ~np.isin(key, leg_keys(np.asarray(before, float)))
    idx = np.flatnonzero(keep)
    if not len(idx):   # no leg of any length: the track is one point, over and over
        return np.array([shapely.Point(p[0])], dtype=object) if before is None else np.zeros(0, dtype=object)
    return runs_of(p, idx, chunk)


def runs_of(p: np.ndarray, idx: np.ndarray, chunk: int) -> np.ndarray:
    """The legs ``idx`` (sorted, unique) of track ``p`` as lines, a run of consecutive legs a
    line of at most ``chunk`` legs."""
    if not len(idx):
        return np.zeros(0, dtype=object)
    brk = np.r_[True, np.diff(idx) != 1]
    run = np.cumsum(brk) - 1
    brk |= (np.arange(len(idx)) - np.flatnonzero(brk)[run]) % chunk == 0
    starts = np.flatnonzero(brk)
    ends = np.r_[starts[1:], len(idx)]
    # each run's vertices, from its first leg's start to its last leg's end, in one array
    first, last = idx[starts], idx[ends - 1] + 1
    n = last - first + 1
    at = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(first, n)
    return shapely.linestrings(p[at], indices=np.repeat(np.arange(len(n)), n))


def polygons_of(g) -> np.ndarray:
    """The polygons of ``g`` (a geometry or an array of them), none empty."""
    parts = shapely.get_parts(g)
    return parts[(shapely.get_type_id(parts) == 3) & ~shapely.is_empty(parts)]


def take_off(parts: np.ndarray, bufs) -> np.ndarray:
    """The polygons ``parts`` less each of ``bufs`` in turn: each buffer off only the parts whose
    bounds meet its own (as one MultiPolygon). Returns the polygons left."""
    bnd = shapely.bounds(parts).reshape(-1, 4)
    for b in bufs:
        if not len(parts):
            break
        x0, y0, x1, y1 = shapely.bounds(b)
        near = (bnd[:, 0] <= x1) & (bnd[:, 2] >= x0) & (bnd[:, 1] <= y1) & (bnd[:, 3] >= y0)
        if not near.any():
            continue
        new = polygons_of(shapely.difference(shapely.multipolygons(parts[near]), b))
        parts = np.r_[parts[~near], new]
        bnd = np.r_[bnd[~near], shapely.bounds(new).reshape(-1, 4)]
    return parts


def take_off_each(parts: np.ndarray, bufs: np.ndarray) -> np.ndarray:
    """The polygons ``parts`` less the union of ``bufs``: each part less, one after the other, the
    buffers that meet it, for all parts at once (for many small parts and buffers: the pieces of
    water a round of passes was for, less the swaths of its new legs). Returns the polygons left,
    each part's in its place."""
    if not len(parts) or not len(bufs):
        return parts
    pi, bi = shapely.STRtree(bufs).query(parts, predicate="intersects")
    if not len(pi):
        return parts
    o = np.argsort(pi, kind="stable")
    pi, bi = pi[o], bi[o]
    per = np.bincount(pi, minlength=len(parts))
    nth = np.arange(len(pi)) - np.r_[0, np.cumsum(per)[:-1]][pi]   # pairs come by part
    out = parts.astype(object)
    for j in range(int(per.max())):
        k = nth == j
        out[pi[k]] = shapely.difference(out[pi[k]], bufs[bi[k]])
    return polygons_of(out)


def unswept_long(p: np.ndarray, water: BaseGeometry, r: float, chunk: int, *,
                 in_strips: float | None = None) -> BaseGeometry:
    """``water`` less track ``p`` grown by ``r`` (round joins and ends), for a long track (module
    doc): the pieces' buffers made in two halves, one on a thread of its own (GEOS runs without
    the GIL); ``in_strips`` (the lanes' spacing, for a track whose lanes run along v): in strips
    across them (:func:`_unswept_strips`). A MultiPolygon, or an empty Polygon when nothing is left."""
    # imported here, not at the top: this module needs numpy and shapely only
    from gbnn_mission.geo.gridding import Beside
    lines = distinct_runs(p, chunk)
    if in_strips:
        return _unswept_strips(lines, water, r, Beside, in_strips)
    # the two halves of about as many vertices each
    nv = np.cumsum(shapely.get_num_coordinates(lines))
    half = int(np.searchsorted(nv, nv[-1] / 2)) if len(nv) else 0
    other = Beside(shapely.buffer, lines[half:], r, quad_segs=8)
    left = take_off(polygons_of(water), shapely.buffer(lines[:half], r, quad_segs=8))
    left = take_off(left, other.result())
    return shapely.multipolygons(left) if len(left) else shapely.Polygon()


def _unswept_strips(lines: np.ndarray, water: BaseGeometry, r: float, beside, pitch: float) -> BaseGeometry:
    """``water`` less ``lines`` grown by ``r``, in :data:`STRIPS` strips across u (the lanes run
    along v, a ``pitch`` apart; the strips' edges lie on lanes, never on the cells' edges): each
    strip's water less the union of the buffers of the lines clipped to it (grown by ``r``), the
    strips in two alternate halves on two threads (``beside``: geo/gridding.py ``Beside``), and
    the pieces cut by a strip's edge joined again. The same set as the water less the whole
    swath; quicker where much water is left that every lane's buffer touches (the route before
    its lane ends run on) than one union of every buffer. A MultiPolygon, or an empty Polygon
    when nothing is left."""
    x0, y0, x1, y1 = water.bounds
    cuts = (np.round(np.linspace(x0, x1, STRIPS + 1)[1:-1] / pitch - 0.5) + 0.5) * pitch
    cuts = np.unique(cuts[(cuts > x0) & (cuts < x1)])
    edges = np.r_[x0 - 1.0, cuts, x1 + 1.0]

    def strip(a: float, b: float) -> np.ndarray:
        part = shapely.intersection(water, shapely.box(a, y0 - 1.0, b, y1 + 1.0))
        near = shapely.clip_by_rect(lines, a - r - 1e-3, y0 - r - 1.0, b + r + 1e-3, y1 + r + 1.0)
        near = near[~shapely.is_empty(near)]
        if part.is_empty or not len(near):
            return polygons_of(part)
        return polygons_of(shapely.difference(part, shapely.union_all(shapely.buffer(near, r, quad_segs=8))))

    def strips(ks) -> list:
        return [strip(edges[k], edges[k + 1]) for k in ks]

    ks = np.arange(len(edges) - 1)
    other = beside(strips, ks[1::2])
    left = np.concatenate(strips(ks[0::2]) + other.result())
    if len(left) and len(cuts):   # the pieces on a strip's edge, joined across it
        b = shapely.bounds(left)
        cut = ((b[:, 0, None] <= cuts + 1e-9) & (b[:, 2, None] >= cuts - 1e-9)).any(axis=1)
        if cut.any():
            left = np.r_[left[~cut], polygons_of(shapely.union_all(left[cut]))]
    return shapely.multipolygons(left) if len(left) else shapely.Polygon()
