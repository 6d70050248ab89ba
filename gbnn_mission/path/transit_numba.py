"""Line of sight and string pulling compiled with numba: path/transit.py's engine when the C
library (gbnn_mission/native/transit.c, the same statements) is not built.

path/transit.py's documentation, as it was written for this code:

A deadlock escape (planner/gbnn.py) is a shortest path of 8-neighbour moves over covered cells.
Sailed as such it zigzags in 45 degree steps; the vehicle can instead sail straight wherever it
sees the next cell over navigable water. A leg between two cell centres is "in sight" when every
cell whose closed square the leg touches is passable: navigable squares never touch a grown
obstacle (geo/gridding.py), so such a leg keeps every clearance, and corner contacts count as
touches, which is the planner's no-corner-cutting rule for legs of any length.

Compiled with numba (cached): string pulling a long escape on a million-cell map costs
O(escape length x leg length) cell tests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Contacts within this distance (in cells) of a cell edge count as touching it (conservative).
EPS = 1e-9


@njit(cache=True)
def in_sight(passable, ax, ay, bx, by):
    """True if the leg from the centre of cell (ax, ay) to the centre of (bx, by) touches only
    passable cells (closed squares: a leg through a corner touches all four cells there)."""
    h, w = passable.shape
    x0, y0, x1, y1 = ax + 0.5, ay + 0.5, bx + 0.5, by + 0.5
    if x0 > x1:
        x0, y0, x1, y1 = x1, y1, x0, y0
    i_lo = int(math.floor(x0 + EPS)) if x0 == x1 else int(math.ceil(x0 - EPS)) - 1
    i_hi = int(math.floor(x1 + EPS))
    for i in range(i_lo, i_hi + 1):
        if x0 == x1:
            ya, yb = y0, y1
            # a vertical leg on a column edge touches both columns
            if i < math.floor(x0 - EPS) or i > math.floor(x0 + EPS):
                continue
        else:
            s0 = max(float(i), x0)
            s1 = min(float(i + 1), x1)
            if s0 > s1 + EPS:
                continue
            ya = y0 + (s0 - x0) * (y1 - y0) / (x1 - x0)
            yb = y0 + (s1 - x0) * (y1 - y0) / (x1 - x0)
        lo, hi = min(ya, yb), max(ya, yb)
        for j in range(int(math.ceil(lo - EPS)) - 1, int(math.floor(hi + EPS)) + 1):
            if i < 0 or j < 0 or i >= w or j >= h or not passable[j, i]:
                return False
    return True


@njit(cache=True)
def pull(passable, xs, ys):
    """Indices of the vertices of the taut version of the cell path (xs, ys): from each kept
    vertex, the farthest later cell still in sight (greedy). First and last are always kept."""
    n = xs.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    a = 0
    while a < n - 1:
        b = a + 1
        while b + 1 < n and in_sight(passable, xs[a], ys[a], xs[b + 1], ys[b + 1]):
            b += 1
        keep[m] = b
        m += 1
        a = b
    return keep[:m]
