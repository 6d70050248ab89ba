"""The route code build_route replaced (gbnn_mission/path/route.py before the codes and the
pre-merged sweeping runs, commit 950080e), kept verbatim as the reference the new code must
match move for move: the same vertices, kinds and path indices."""

from __future__ import annotations

from bisect import bisect_left
from itertools import repeat
from typing import Callable

import numpy as np

from gbnn_mission.path.route import _KIND_CODE, Route


def merge_collinear(cells: np.ndarray, transit: np.ndarray, index: np.ndarray):
    """Drop vertices where the route goes straight on (same direction, same leg kind)."""
    if len(cells) <= 2:
        return cells, transit, index
    d = np.diff(cells, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = d[:-1, 0] * d[1:, 0] + d[:-1, 1] * d[1:, 1]
    straight = (cross == 0) & (dot > 0) & (transit[:-1] == transit[1:])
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
                see_through: np.ndarray | None = None) -> Route:
    """The route of a plan: ``path`` (N, 2) cells, ``kinds`` the N - 1 move kinds, ``overlaps``
    (optional) for each move whether its cell was covered already.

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
    """
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(path) == 0:
        return Route(path, np.zeros(0, bool), np.zeros(0, np.int64))
    # zero-length moves (BNN's stays) are no legs
    moving = np.r_[True, np.any(path[1:] != path[:-1], axis=1)]
    idx = np.flatnonzero(moving)
    kinds = kinds if isinstance(kinds, (list, tuple)) else list(kinds)
    # one C-level pass over a million moves (no Python frame per move): 1 transit, 2 extension
    code = np.fromiter(map(_KIND_CODE.get, kinds, repeat(0)), dtype=np.int8, count=len(kinds))
    all_transit, all_ext = code == 1, code == 2
    if len(idx) == len(path):  # no stays (GBNN): no copies of the million moves (the route's
        cells, is_transit, is_ext = path, all_transit, all_ext   # are indexed copies, below)
    else:
        moves = idx[1:] - 1
        cells = path[idx]
        is_transit, is_ext = all_transit[moves], all_ext[moves]
    wide = passable
    if passable is not None and see_through is not None and leg_ok is not None:
        wide = passable | see_through
    if overlaps is not None and len(idx) > 1:
        fresh = ~_bools(overlaps)
        fresh = fresh if len(idx) == len(path) else fresh[idx[1:] - 1]
    else:
        fresh = np.zeros(len(is_transit), dtype=bool)
    out_v, out_t = [np.zeros(1, np.int64)], []   # out_v[k + 1] holds the vertices of legs out_t[k]
    pending = []   # (slot in out_t, from, to, transit) of the pulled legs leg_ok must decide
    i, n = 0, len(cells) - 1
    special = (np.flatnonzero(is_transit | is_ext) if passable is not None else np.zeros(0, np.int64)).tolist()
    # bytes: the move loop below reads single flags, far faster than from numpy arrays
    tr_b, ext_b, fresh_b = is_transit.tobytes(), is_ext.tobytes(), fresh.tobytes()
    si = 0
    while i < n:
        si = bisect_left(special, i, si)
        nxt = special[si] if si < len(special) else n
        if nxt > i:  # sweeping moves up to the next transit or extension: kept as they are
            out_v.append(np.arange(i + 1, nxt + 1))
            out_t.append(is_transit[i:nxt])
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
    r_cells, r_t, r_i = merge_collinear(cells[v], t, idx[v])
    return Route(r_cells, r_t, r_i)
