"""Coverage from the vehicle's own track: a cell is covered when the track passes over it.

"Over it" means within ``0.45`` cell of the cell's centre: a lane through the centres covers its
cells, and a diagonal leg between two centres does not claim the two cells beside it (their
centres are 0.71 cell away), so the covered set is what the swath really saw.
"""

from __future__ import annotations

import math

import numpy as np

from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.path.swath import SweptWater
from gbnn_mission.replan.obstacles import survey_share

#: A track point within this many cells of a centre covers that cell.
REACH = 0.45
#: Segments whose box holds more cells than this are tested as arrays (see _segment).
SMALL_BOX_CELLS = 64
#: Two fixes further apart than this on the vehicle's clock (s) are not joined: ArduSub sends one
#: every 1/3 s, so this is a telemetry gap (a lost link), and the chord across it is no track
MAX_GAP_S = 2.0


def fixes_to_cells(grid, lonlat) -> list[tuple[float, float]]:
    """Grid positions in cells (u, v) of fixes ``[(lon, lat), ...]`` of ``grid``
    (a :class:`~gbnn_mission.geo.gridding.SurveyGrid`), in one transform for all of them."""
    if not lonlat:
        return []
    lon, lat = np.array(lonlat, float).T
    u, v = grid.frame.to_grid(*grid.lonlat_to_metres(lon, lat))
    return list(zip((u / grid.cell_size).tolist(), (v / grid.cell_size).tolist()))


def reachable_cells(free: np.ndarray, cells, covered: np.ndarray) -> np.ndarray:
    """The cells of ``free`` some vehicle can reach from its cell of ``cells`` [(x, y)], plus
    those ``covered``: what a coverage rate counts. A vehicle in a cell that is not free (past a
    lane's end in a partly-water cell, beside an obstacle in a cell its clearance blocks) reaches
    what the free cells next to it reach: every replan's part ends in a free cell, but its edge
    passes sail such cells. Every free cell while one is off the grid (at its dock) or has no free
    cell next to it (inside a clearance), or there is none."""
    reach = np.zeros_like(free)
    h, w = free.shape
    for x, y in cells:
        if not (0 <= x < w and 0 <= y < h):
            return free | (covered & free)
        if free[y, x]:
            reach |= reachable_mask(free, (x, y))
            continue
        near = [(i, j) for j in range(max(y - 1, 0), min(y + 2, h)) for i in range(max(x - 1, 0), min(x + 2, w))
                if free[j, i]]
        if not near:
            return free | (covered & free)
        for c in near:
            if not reach[c[1], c[0]]:
                reach |= reachable_mask(free, c)
    return (reach if len(cells) else free.copy()) | (covered & free)


def coverage_counts(grid, free: np.ndarray, covered: np.ndarray, reach: np.ndarray) -> dict:
    """The coverage figures of the service's status: covered, navigable and reachable cells
    (:func:`reachable_cells`), and the coverage rate."""
    cov = covered & reach
    n = int(reach.sum())
    return {"covered_cells": int(cov.sum()), "navigable_cells": int(free.sum()), "reachable_cells": n,
            # nothing reachable (obstacles take every cell): the survey's share covered, not 100 %
            "coverage_rate": float(cov.sum() / n) if n else survey_share(grid, covered)}


class CoverageTracker:
    """Accumulates covered cells from successive positions in grid coordinates (cells, float)."""

    def __init__(self, shape: tuple[int, int], covered: np.ndarray | None = None):
        self.covered = np.zeros(shape, dtype=bool) if covered is None else covered.copy()
        self._last: tuple[float, float] | None = None
        self._last_t: float | None = None
        self.changed = False

    def add(self, u: float, v: float, t: float | None = None) -> int:
        """Add a fix at grid position (u, v) (cell (x, y) spans [x, x+1) x [y, y+1)), taken at
        ``t`` on the vehicle's clock (s; None: unknown). A fix more than :data:`MAX_GAP_S` after
        the last one (or before it: the vehicle restarted) is not joined to it. Returns how many
        cells became covered."""
        p = (float(u), float(v))
        if t is not None and self._last_t is not None and not 0.0 <= t - self._last_t <= MAX_GAP_S:
            self._last = None
        if t is not None:
            self._last_t = t
        a = self._last if self._last is not None else p
        self._last = p
        return self._segment(a, p)

    def break_track(self) -> None:
        """Forget the last fix (after a gap in telemetry, do not join across it)."""
        self._last = None
        self._last_t = None

    def _segment(self, a, b) -> int:
        # plain floats over the few cells of the segment's box (3 x 3 for a fix's step): at a fix
        # each of a sped-up vehicle's 3 a simulated second, numpy's per-call cost was ~10 times
        # this; the same arithmetic in the same order as the array form, so the same cells
        h, w = self.covered.shape
        ax, ay = a
        bx, by = b
        x0 = max(math.floor(min(ax, bx) - 1), 0); x1 = min(math.floor(max(ax, bx) + 1), w - 1)
        y0 = max(math.floor(min(ay, by) - 1), 0); y1 = min(math.floor(max(ay, by) + 1), h - 1)
        if x0 > x1 or y0 > y1:
            return 0
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        if (x1 - x0 + 1) * (y1 - y0 + 1) > SMALL_BOX_CELLS:
            return self._segment_array(a, b, x0, x1, y0, y1)
        r2 = REACH * REACH
        covered = self.covered
        n = 0
        for y in range(y0, y1 + 1):
            cy = y + 0.5
            row = covered[y]
            for x in range(x0, x1 + 1):
                if row[x]:
                    continue
                cx = x + 0.5
                t = min(max(((cx - ax) * dx + (cy - ay) * dy) / L2, 0.0), 1.0) if L2 > 0 else 0.0
                ex, ey = ax + t * dx - cx, ay + t * dy - cy
                if ex * ex + ey * ey <= r2:
                    row[x] = True
                    n += 1
        if n:
            self.changed = True
        return n

    def _segment_array(self, a, b, x0, x1, y0, y1) -> int:
        """The same test over a larger box (a long segment: after a gap between two fixes)."""
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        cx, cy = xs + 0.5, ys + 0.5
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        L2 = dx * dx + dy * dy
        t = np.clip(((cx - ax) * dx + (cy - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else np.zeros_like(cx)
        ex, ey = ax + t * dx - cx, ay + t * dy - cy
        new = (ex * ex + ey * ey <= REACH * REACH) & ~self.covered[ys, xs]
        n = int(np.count_nonzero(new))
        if n:
            self.covered[ys[new], xs[new]] = True
            self.changed = True
        return n


class TrackCoverage:
    """One vehicle's coverage from its own fixes: the cells its track passes over
    (:attr:`tracker`) and the water a swath a cell wide sweeps along it (:attr:`swept`, projected
    metres: a replan's remainder is the water not yet swept, issue 23), neither joined across a
    break nor across a telemetry gap (:data:`MAX_GAP_S` of the vehicle's clock). ``grid``: a
    :class:`~gbnn_mission.geo.gridding.SurveyGrid`."""

    def __init__(self, grid):
        self.grid = grid
        self.tracker = CoverageTracker(grid.navigable.shape)
        self.swept = SweptWater(grid.area_m, grid.cell_size)
        self._t: float | None = None  # the vehicle time of its last fix

    def follow(self, fixes) -> None:
        """``fixes`` [(lon, lat, sailed, vehicle time s or None)], in order: a fix sailed covers
        from the one before it, any other breaks the track."""
        sailed = [f[:2] for f in fixes if f[2]]
        cells = iter(fixes_to_cells(self.grid, sailed))
        if sailed:
            e, n = self.grid.lonlat_to_metres(*np.asarray(sailed, float).T)
            metres = iter(zip(np.atleast_1d(e).tolist(), np.atleast_1d(n).tolist()))
        for _, _, sail, t in fixes:
            if not sail:
                self.break_track()
                continue
            self.tracker.add(*next(cells), t)  # not joined across a telemetry gap
            if t is not None and self._t is not None and not 0.0 <= t - self._t <= MAX_GAP_S:
                self.swept.break_track()  # nor is the swept water
            self._t = t if t is not None else self._t
            self.swept.add(*next(metres))

    def break_track(self) -> None:
        self.tracker.break_track()
        self.swept.break_track()
