"""Cell path -> route: the legs a vehicle sails, with transits pulled taut and straight runs merged.

The planner's path is a sequence of neighbour moves. A surveyor's track is a sequence of legs:
sweeping legs along and across the lanes (kept as the planner made them: they are the coverage)
and transits (deadlock escapes over covered water), which need not follow the cells: they are
pulled taut (path/transit.py) into any-angle legs in sight over passable cells. Collinear
consecutive legs then merge, so only turning points remain as vertices.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass
from itertools import repeat
from typing import Callable

import numpy as np

from gbnn_mission.planner.result import MOVE_KINDS, unit_step_codes

#: Move kinds (planner/result.py MOVE_KINDS) that are transits rather than sweeping.
TRANSIT_KINDS = frozenset({"landscape", "geodesic"})
#: Moves into and up a lane's extension (planner/base.py EXTENSION_CELLS): the way back down
#: sweeps those cells again, so the way up may be one straight leg (a lane-to-lane connection).
EXTENSION_KIND = "extension"
#: kind -> 1 (transit), 2 (extension), 0 (any other kind)
_KIND_CODE = {**{k: 1 for k in TRANSIT_KINDS}, EXTENSION_KIND: 2}
#: the transit kinds' codes (indices into MOVE_KINDS, as PlanResult.move_kind_codes holds them)
_TRANSIT_CODES = tuple(i for i, k in enumerate(MOVE_KINDS) if k in TRANSIT_KINDS)


@dataclass(frozen=True)
class Route:
    """Vertices (cell centres, (M, 2) int x, y) and, per leg, whether it is a transit.

    ``length`` is in cells (one cell = one lane spacing); ``path_index[i]`` is the index in the
    planner's path of vertex i, so a route can be related back to the moves that made it.
    """

    cells: np.ndarray
    transit: np.ndarray
    path_index: np.ndarray

    @property
    def legs(self) -> int:
        return max(len(self.cells) - 1, 0)

    @property
    def length(self) -> float:
        if len(self.cells) < 2:
            return 0.0
        return float(np.hypot(*np.diff(self.cells, axis=0).T.astype(float)).sum())

    @property
    def transit_length(self) -> float:
        if len(self.cells) < 2:
            return 0.0
        d = np.hypot(*np.diff(self.cells, axis=0).T.astype(float))
        return float(d[self.transit].sum())

    def turns(self, min_deg: float = 1.0) -> int:
        """Heading changes of more than ``min_deg`` between consecutive legs."""
        return int(np.count_nonzero(turn_angles(self.cells) > np.radians(min_deg)))


def turn_angles(points: np.ndarray) -> np.ndarray:
    """The turn (radians, 0..pi) at each interior vertex of a polyline (zero-length legs skipped)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.diff(p, axis=0)
    d = d[np.any(d != 0, axis=1)]
    if len(d) < 2:
        return np.zeros(0)
    a = np.arctan2(d[:, 1], d[:, 0])
    return np.abs(np.remainder(np.diff(a) + np.pi, 2 * np.pi) - np.pi)


def _straight(d: np.ndarray, transit: np.ndarray) -> np.ndarray:
    """For each interior vertex of a polyline whose legs are ``d`` ((M, 2) int steps) of kinds
    ``transit``: whether the route goes straight on there (the legs either side in the same
    direction and of the same kind)."""
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = d[:-1, 0] * d[1:, 0] + d[:-1, 1] * d[1:, 1]
    return (cross == 0) & (dot > 0) & (transit[:-1] == transit[1:])


def _straight_moves(d: np.ndarray, code: np.ndarray | None, transit: np.ndarray) -> np.ndarray:
    """:func:`_straight` for the legs ``d`` of a cell path (a million moves, none of zero
    length): with their :func:`unit_step_codes` ``code``, two legs go the same way exactly when they
    are the same step, so one comparison of small codes (step and kind) decides; else the cross
    and dot products of :func:`_straight`. The same answer either way."""
    if len(d) < 2:
        return np.zeros(0, dtype=bool)
    if code is None:
        return _straight(d, transit)
    code = code + transit.view(np.int8) * 9   # -4..4 sweeping, 5..13 transit
    return code[1:] == code[:-1]


def merge_collinear(cells: np.ndarray, transit: np.ndarray, index: np.ndarray):
    """Drop vertices where the route goes straight on (same direction, same leg kind)."""
    if len(cells) <= 2:
        return cells, transit, index
    straight = _straight(np.diff(cells, axis=0), transit)
    keep = np.r_[True, ~straight, True]
    leg_keep = keep[:-1]  # a leg is kept when its start vertex is
    # the kind of a merged leg is the kind of the legs it merges (equal by construction)
    return cells[keep], transit[np.flatnonzero(leg_keep)], index[keep]


def _bools(seq) -> np.ndarray:
    """A sequence of bools (a plan's million overlaps) as a bool array; through ``bytes``, a C
    loop, when every value is 0 or 1 (as ints or bools), else as numpy converts it."""
    if not isinstance(seq, np.ndarray):
        try:
            raw = np.frombuffer(bytes(seq), dtype=np.uint8)
        except (TypeError, ValueError):
            pass
        else:
            if raw.max(initial=0) <= 1:
                return raw.view(bool)
    return np.asarray(seq, dtype=bool)


def _swept_again(seg: np.ndarray, after: np.ndarray, after_transit=b"") -> bool:
    """Every cell of an extension run but its first (the lane end) and last (the top, where the
    way back starts) is sailed again in ``after``: pulling the way up then loses no coverage.
    ``after_transit`` (bytes, one per cell of ``after``): whether the move into it is a transit;
    a cell reached again only by a transit does not count (that transit is pulled taut too, and
    may pass beside it)."""
    again = {tuple(c) for c, t in zip(after.tolist(), after_transit or bytes(len(after))) if not t}
    return all(tuple(c) in again for c in seg[1:-1].tolist())


def build_route(path: np.ndarray, kinds, passable: np.ndarray | None = None, *,
                overlaps=None, leg_ok: Callable[[np.ndarray, np.ndarray], bool] | None = None,
                see_through: np.ndarray | None = None, steps=None) -> Route:
    """The route of a plan: ``path`` (N, 2) cells, ``kinds`` the N - 1 move kinds (strings, or
    an integer array of indices into MOVE_KINDS: PlanResult.move_kind_codes), ``overlaps``
    (optional; bools or a bool array) for each move whether its cell was covered already.

    With ``passable`` ([y, x] bool, the map the transits sail over), every run of transit moves
    is pulled taut over it; ``leg_ok(a, b)`` (cells) may veto a pulled leg (e.g. an exact check
    against the survey polygon), and a vetoed leg is sailed cell by cell as the planner made it.
    A transit move into a cell not covered before (an escape that reaches the frontier by a move
    the sweep may not make) ends its run: that cell stays a vertex, so the track passes over it.
    Without ``overlaps`` every transit move counts as one over covered water (true of the paper's
    sweep). Runs of extension moves are pulled too (the way back sweeps their cells); over
    ``passable | see_through`` when both ``see_through`` (cells whose geometry ``leg_ok`` checks
    exactly, e.g. those outside the survey) and ``leg_ok`` are given, so that a lane-to-lane
    connection along a boundary may cross the squares of cells that are not navigable but whose
    water is. Without ``passable`` the route is the cell path with straight runs merged.
    ``steps``: (the path's N - 1 steps, their :func:`unit_step_codes`) when made already
    (PlanResult.steps and .step_codes, which the plan's metrics read too), else computed here.
    """
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(path) == 0:
        return Route(path, np.zeros(0, bool), np.zeros(0, np.int64))
    if steps is None:
        d = path[1:] - path[:-1]
        steps = (d, unit_step_codes(d))
    d, step = steps
    # zero-length moves (BNN's stays) are no legs
    moved = step != 0 if step is not None else (d[:, 0] != 0) | (d[:, 1] != 0)
    if isinstance(kinds, np.ndarray) and kinds.dtype.kind in "ui":
        # the planner's codes: no pass over a million strings
        all_transit = np.isin(kinds, _TRANSIT_CODES) if len(_TRANSIT_CODES) != 2 else \
            (kinds == _TRANSIT_CODES[0]) | (kinds == _TRANSIT_CODES[1])
        all_ext = kinds == MOVE_KINDS.index(EXTENSION_KIND)
    else:
        kinds = kinds if isinstance(kinds, (list, tuple)) else list(kinds)
        # one C-level pass over a million moves (no Python frame per move): 1 transit, 2 extension
        code = np.fromiter(map(_KIND_CODE.get, kinds, repeat(0)), dtype=np.int8, count=len(kinds))
        all_transit, all_ext = code == 1, code == 2
    idx = None   # the path index of each vertex of ``cells``: themselves when nothing stays
    if moved.all():  # no stays (GBNN): no copies of the million moves (the route's
        cells, is_transit, is_ext = path, all_transit, all_ext   # are indexed copies, below)
    else:
        idx = np.r_[0, np.flatnonzero(moved) + 1]
        moves = idx[1:] - 1
        cells = path[idx]
        is_transit, is_ext = all_transit[moves], all_ext[moves]
        d = d[moved]
        step = step[moved] if step is not None else None
    wide = passable
    if passable is not None and see_through is not None and leg_ok is not None:
        wide = passable | see_through
    if overlaps is not None and len(cells) > 1:
        fresh = ~_bools(overlaps)
        fresh = fresh if idx is None else fresh[idx[1:] - 1]
    else:
        fresh = np.zeros(len(is_transit), dtype=bool)
    # The vertices where the cell path does not go straight on: only these can stay vertices of
    # the runs kept as the planner made them (merge_collinear would drop the others; dropping
    # them first leaves it the same decisions, since a merged leg has its legs' direction).
    turning = (np.flatnonzero(~_straight_moves(d, step, is_transit)) + 1).tolist()
    out_v, out_t = [np.zeros(1, np.int64)], []   # out_v[k + 1] holds the vertices of legs out_t[k]
    pending = []   # (slot in out_t, from, to, transit) of the pulled legs leg_ok must decide
    i, n = 0, len(cells) - 1
    special = (np.flatnonzero(is_transit | is_ext) if passable is not None else np.zeros(0, np.int64)).tolist()
    # memoryviews: the move loop below reads single flags, far faster than from numpy arrays
    # (and without copies of the million flags)
    tr_b, ext_b, fresh_b = (memoryview(np.ascontiguousarray(a)) for a in (is_transit, is_ext, fresh))
    si = 0
    while i < n:
        si = bisect_left(special, i, si)
        nxt = special[si] if si < len(special) else n
        if nxt > i:  # sweeping moves up to the next transit or extension: kept as they are
            a, b = bisect_left(turning, i + 1), bisect_left(turning, nxt)
            v = np.array(turning[a:b] + [nxt], dtype=np.int64)
            out_v.append(v)
            out_t.append(is_transit[v - 1])   # the kind of a merged leg is its last move's
            i = nxt
            continue
        transit_run = bool(tr_b[i])
        kind = tr_b if transit_run else ext_b
        j = i
        while j < n and kind[j]:
            j += 1
            if transit_run and fresh_b[j - 1]:
                break
        seg = cells[i:j + 1]
        if not transit_run and not _swept_again(seg, cells[j + 1:j + len(seg) + 1], tr_b[j:j + len(seg)]):
            # no way back down followed (the lane below was covered): sail it as planned
            out_v.append(np.arange(i + 1, j + 1))
            out_t.append(np.zeros(j - i, bool))
            i = j
            continue
        mask = passable if transit_run else wide
        tr = transit_run
        from gbnn_mission.path.transit import pull_path  # compiled: only for routes with transits
        keep = pull_path(mask, seg)
        for a, b in zip(keep[:-1].tolist(), keep[1:].tolist()):
            if leg_ok is not None and b - a > 1:  # decided below, once every leg is known
                pending.append((len(out_t), i + a, i + b, tr))
                out_v.append(None)
                out_t.append(None)
            else:
                out_v.append(np.array([i + b]))
                out_t.append(np.array([tr]))
        i = j
    if pending:
        pa = np.array([p[1] for p in pending])
        pb = np.array([p[2] for p in pending])
        many = getattr(leg_ok, "many", None)
        ok = many(cells[pa], cells[pb]) if many is not None else \
            [leg_ok(cells[a], cells[b]) for a, b in zip(pa, pb)]
        for (slot, a, b, tr), good in zip(pending, ok):
            if good:
                out_v[slot + 1], out_t[slot] = np.array([b]), np.array([tr])
            else:  # vetoed: sailed cell by cell as the planner made it
                out_v[slot + 1], out_t[slot] = np.arange(a + 1, b + 1), np.full(b - a, tr)
    v = np.concatenate(out_v).astype(np.int64, copy=False)
    t = np.concatenate(out_t).astype(bool, copy=False) if out_t else np.zeros(0, bool)
    r_cells, r_t, r_i = merge_collinear(cells[v], t, v if idx is None else idx[v])
    return Route(r_cells, r_t, r_i)


def route_clear(cells: np.ndarray, passable: np.ndarray) -> bool:
    """True if every leg of a route (vertices ``cells``, (M, 2) x, y) is in sight over
    ``passable`` ([y, x] bool): a route planned before the map changed is still safe to sail."""
    from gbnn_mission.path.transit import in_sight
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    p = np.ascontiguousarray(passable, dtype=np.bool_)
    h, w = p.shape
    if len(c) == 0:
        return True
    x, y = c[0]
    if not (0 <= x < w and 0 <= y < h and p[y, x]):
        return False
    return all(in_sight(p, int(a[0]), int(a[1]), int(b[0]), int(b[1])) for a, b in zip(c[:-1], c[1:]))
