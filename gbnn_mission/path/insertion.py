"""Where the edge stage's passes are sailed (path/swath.py :func:`~gbnn_mission.path.swath.complete_edges`
step 3): each pass in place of a transit leg, after the last vertex, or out and back from the
nearest point of a leg, the cheapest that stays inside the sail area; and the track with them.

The candidates' costs are computed for every pass at once (arrays over the pairs of a pass and a
leg near it); only the choice, pass by pass in order (a leg takes one pass in its place, or
detours), and its exact check against the sail area are made one at a time.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def _length(p: np.ndarray) -> float:
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def insertions(track: np.ndarray, transit: np.ndarray, passes, safe, spacing: float, *,
               at_end: bool, transits: bool):
    """For each pass, where it costs least: (leg index, position along the leg 0..1, points to
    sail from there, replace-the-leg flag). Candidates: in place of a transit leg (either way
    round), after the last vertex (``at_end``), or out and back from the point of a leg nearest
    either end of the pass, among the legs whose box comes within 4 spacings of the pass's box;
    then, pass by pass in order, the cheapest (ties: in that order, leg by leg in the tree's
    order) whose legs stay inside ``safe`` (checked exactly) is taken."""
    n = len(track)
    if not passes or not n:
        return []
    m = len(passes)
    a_all, b_all = track[:-1], track[1:]
    lens = np.array([_length(ps) for ps in passes])
    npts = np.array([len(ps) for ps in passes])
    pj, pk = np.zeros(0, np.int64), np.zeros(0, np.int64)
    if n > 1:
        tree = shapely.STRtree(shapely.linestrings(np.stack([a_all, b_all], axis=1)))
        bb = np.array([[*ps.min(axis=0), *ps.max(axis=0)] for ps in passes]) + np.array([-1, -1, 1, 1]) * 4 * spacing
        pj, pk = tree.query(shapely.box(bb[:, 0], bb[:, 1], bb[:, 2], bb[:, 3]))
        o = np.argsort(pj, kind="stable")
        pj, pk = pj[o], pk[o]
    per = np.bincount(pj, minlength=m)
    pos = (np.arange(len(pj)) - np.r_[0, np.cumsum(per)[:-1]][pj]) * 6.0
    # the pass's two ends, as sailed (e = 0) and reversed (e = 1, a pass of more than one point)
    first = np.array([ps[0] for ps in passes])
    last = np.array([ps[-1] for ps in passes])
    cols = []   # (pass, cost, order, kind, leg, t, end); kind 0 in place of the leg, 1 a detour
    # from it, 2 out and back along the pass, 3 after the end
    a, b = a_all[pk], b_all[pk]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    lab = np.sqrt(ll)
    plen = lens[pj]
    for e in (0, 1):
        ok = (e == 0) | (npts[pj] > 1)
        q0 = (first if e == 0 else last)[pj]
        q1 = (last if e == 0 else first)[pj]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(ll > 0, np.clip(np.einsum("ij,ij->i", ab, q0 - a) / ll, 0.0, 1.0), 0.0)
        x = a + ab * t[:, None]
        dxq = np.hypot(*(x - q0).T)
        ee = np.full(len(pj), float(e))
        if transits:
            cost = np.hypot(*(a - q0).T) + plen + np.hypot(*(q1 - b).T) - lab
            k = ok & transit[pk]
            cols.append(np.column_stack([pj, cost, pos + e, np.zeros(len(pj)), pk, np.zeros(len(pj)), ee])[k])
        cost = dxq + plen + np.hypot(*(x - q1).T)
        cols.append(np.column_stack([pj, cost, pos + 2 + 2 * e, np.ones(len(pj)), pk, t, ee])[ok])
        k = ok & (npts[pj] > 2)   # out along the pass and back along it (its far end may not see x)
        cols.append(np.column_stack([pj, 2 * (dxq + plen), pos + 3 + 2 * e, np.full(len(pj), 2.0), pk, t, ee])[k])
    if at_end:   # one pass after the end (while no pass has taken that place)
        cols += [np.array([[j, math.dist(track[-1], q[0]) + lens[j], 6 * per[j] + e, 3, n - 1, 1.0, e]])
                 for j, ps in enumerate(passes) for e, q in enumerate([ps, ps[::-1]] if len(ps) > 1 else [ps])]
    c = np.vstack(cols) if cols else np.zeros((0, 7))
    c = c[np.lexsort((c[:, 2], c[:, 1], c[:, 0]))]
    bounds = np.searchsorted(c[:, 0], np.arange(m + 1))
    used, detours = set(), set()   # legs a pass replaces / legs with a detour: one or the other
    out = []
    for j, ps in enumerate(passes):
        ends = [ps, ps[::-1]] if len(ps) > 1 else [ps]
        best = None
        for row in c[bounds[j]:bounds[j + 1]].tolist():
            kind, k, t, q = int(row[3]), int(row[4]), row[5], ends[int(row[6])]
            if k in used or (kind == 0 and k in detours):
                continue
            repl = kind == 0 or k == n - 1   # after the end: nothing may follow on that "leg"
            if kind == 0:
                pts = np.vstack([track[k][None], q, track[k + 1][None]])
            elif k == n - 1:
                pts = np.vstack([track[k][None], q])
            else:
                x = track[k] + (track[k + 1] - track[k]) * t
                q = np.vstack([q, x[None]]) if kind == 1 else np.vstack([q, q[-2::-1], x[None]])
                pts = np.vstack([x[None], q])
            if len(pts) > 1 and not safe.covers(shapely.LineString(pts)):
                continue
            best = (k, t if kind else 0.0, q, repl)
            break
        if best is not None:
            (used if best[3] else detours).add(best[0])
            out.append(best)
    return out


def apply(track: np.ndarray, transit: np.ndarray, ins) -> tuple[np.ndarray, np.ndarray]:
    """The track with the insertions made (in track order), and each new leg's transit flag."""
    by_leg: dict[int, list] = {}
    for k, t, q, repl in ins:
        by_leg.setdefault(k, []).append((t, q, repl))
    n = len(track)
    pts, tr = [track[:1]], []   # runs of points; the flag of the leg into each
    done = 0                     # the last vertex of the track emitted
    for k in sorted(by_leg):
        pts.append(track[done + 1:k + 1])
        tr.append(transit[done:k])
        here = sorted(by_leg[k], key=lambda x: x[0])
        for t, q, repl in here:
            if k < n - 1 and not repl:   # out from the point x of the leg (its end returns to x)
                pts.append((track[k] + (track[k + 1] - track[k]) * t)[None])
                tr.append(transit[k:k + 1])
            pts.append(np.asarray(q, float).reshape(-1, 2))
            tr.append(np.zeros(len(pts[-1]), bool))
        if k + 1 < n:
            replaced = any(r for _, _, r in here)
            pts.append(track[k + 1:k + 2])
            tr.append(np.array([False if replaced else bool(transit[k])]))
            done = k + 1
        else:
            done = n - 1
    pts.append(track[done + 1:])
    tr.append(transit[done:])
    p = np.vstack(pts)
    t_arr = np.concatenate(tr).astype(bool)
    keep = np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-9]
    return p[keep], t_arr[keep[1:]]
