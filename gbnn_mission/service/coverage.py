"""Coverage from the vehicle's own track: a cell is covered when the track passes over it.

"Over it" means within ``0.45`` cell of the cell's centre: a lane through the centres covers its
cells, and a diagonal leg between two centres does not claim the two cells beside it (their
centres are 0.71 cell away), so the covered set is what the swath really saw.
"""

from __future__ import annotations

import numpy as np

#: A track point within this many cells of a centre covers that cell.
REACH = 0.45


class CoverageTracker:
    """Accumulates covered cells from successive positions in grid coordinates (cells, float)."""

    def __init__(self, shape: tuple[int, int], covered: np.ndarray | None = None):
        self.covered = np.zeros(shape, dtype=bool) if covered is None else covered.copy()
        self._last: tuple[float, float] | None = None
        self.changed = False

    def add(self, u: float, v: float) -> int:
        """Add a fix at grid position (u, v) (cell (x, y) spans [x, x+1) x [y, y+1)). Returns how
        many cells became covered."""
        p = (float(u), float(v))
        a = self._last if self._last is not None else p
        self._last = p
        return self._segment(a, p)

    def break_track(self) -> None:
        """Forget the last fix (after a gap in telemetry, do not join across it)."""
        self._last = None

    def _segment(self, a, b) -> int:
        h, w = self.covered.shape
        x0 = int(np.floor(min(a[0], b[0]) - 1)); x1 = int(np.floor(max(a[0], b[0]) + 1))
        y0 = int(np.floor(min(a[1], b[1]) - 1)); y1 = int(np.floor(max(a[1], b[1]) + 1))
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, w - 1), min(y1, h - 1)
        if x0 > x1 or y0 > y1:
            return 0
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        cx, cy = xs + 0.5, ys + 0.5
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        L2 = dx * dx + dy * dy
        t = np.clip(((cx - ax) * dx + (cy - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else np.zeros_like(cx)
        d2 = (ax + t * dx - cx) ** 2 + (ay + t * dy - cy) ** 2
        hit = d2 <= REACH * REACH
        new = hit & ~self.covered[ys, xs]
        n = int(np.count_nonzero(new))
        if n:
            self.covered[ys[new], xs[new]] = True
            self.changed = True
        return n
