"""Moves on the grid: the 8-neighbourhood, the no-corner-cutting rule, reachability, geodesics.

Neighbours are numbered as in the paper's Fig. 3, clockwise from the bottom-left (index 0 here is
the paper's cell 1): bottom-left, left, top-left, top, top-right, right, bottom-right, bottom.
"""

from __future__ import annotations

import ctypes
import functools
from collections import deque

import numpy as np

Cell = tuple[int, int]

#: (dx, dy) of the paper's neighbours 1..8 (index 0..7), clockwise from the bottom-left.
NEIGHBOURS: tuple[tuple[int, int], ...] = (
    (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1),
)


def move_allowed(passable: np.ndarray, cell: Cell, d: tuple[int, int]) -> bool:
    """True if the vehicle may move from ``cell`` by ``d`` on ``passable[y, x]``.

    The target must be inside and passable; a diagonal move also needs both cells it cuts past to
    be passable (no corner cutting: a real vehicle's leg would clip the obstacle's corner).
    """
    h, w = passable.shape
    x, y = cell
    nx, ny = x + d[0], y + d[1]
    if not (0 <= nx < w and 0 <= ny < h) or not passable[ny, nx]:
        return False
    if d[0] != 0 and d[1] != 0:
        return bool(passable[y, nx]) and bool(passable[ny, x])
    return True


def allowed_neighbours(passable: np.ndarray, cell: Cell) -> list[tuple[int, Cell]]:
    """(index, cell) of every neighbour the vehicle may move to, in the paper's order."""
    x, y = cell
    return [
        (k, (x + d[0], y + d[1]))
        for k, d in enumerate(NEIGHBOURS)
        if move_allowed(passable, cell, d)
    ]


#: Maps up to this many cells: :func:`reachable_mask` floods in Python (no scipy import).
SMALL_FILL = 20_000


def reachable_mask(passable: np.ndarray, start: Cell) -> np.ndarray:
    """Cells reachable from ``start`` by allowed moves (8-connected, no corner cutting).

    A diagonal move needs both cells beside it passable, so it can always be replaced by two
    orthogonal ones: the reachable set is the 4-connected component of ``start``, which
    the C library floods (gbnn_mission/native/grid.c; a million cells in milliseconds). Without it,
    scipy.ndimage.label finds it in one linear pass, and maps of at most :data:`SMALL_FILL` cells
    are flooded in Python: importing scipy costs more than their whole plan (docs/cli.md,
    Start-up).
    """
    h, w = passable.shape
    seen = np.zeros((h, w), dtype=bool)
    if not (0 <= start[0] < w and 0 <= start[1] < h) or not passable[start[1], start[0]]:
        return seen
    lib = _native()
    if lib is not None:
        p = np.ascontiguousarray(passable, dtype=np.bool_)
        if lib.gbnn_flood4(p.ctypes.data, h, w, int(start[0]), int(start[1]), seen.ctypes.data) < 0:
            raise MemoryError(f"no memory to flood a {w} x {h} map")
        return seen
    if h * w <= SMALL_FILL:
        return _flood4(passable, start)
    from scipy import ndimage

    labels, _ = ndimage.label(passable)  # default structure: the 4-neighbourhood
    return labels == labels[start[1], start[0]]


@functools.lru_cache(maxsize=1)
def _native():
    """The C library's flood fill (gbnn_mission/native/grid.c), or None without the library."""
    from gbnn_mission.native import library
    lib = library()
    if lib is not None:
        p, i = ctypes.c_void_p, ctypes.c_int64
        lib.gbnn_flood4.argtypes, lib.gbnn_flood4.restype = [p, i, i, i, i, p], i
    return lib


def _flood4(passable: np.ndarray, start: Cell) -> np.ndarray:
    """The 4-connected component of ``start`` (a passable cell): a flood fill on flat lists."""
    h, w = passable.shape
    free = passable.ravel().tolist()
    seen = [False] * (h * w)
    s = start[1] * w + start[0]
    seen[s] = True
    stack = [s]
    while stack:
        i = stack.pop()
        x = i % w
        for n, ok in ((i - 1, x > 0), (i + 1, x < w - 1), (i - w, i >= w), (i + w, i < h * w - w)):
            if ok and free[n] and not seen[n]:
                seen[n] = True
                stack.append(n)
    return np.array(seen, dtype=bool).reshape(h, w)


def geodesic_path(passable: np.ndarray, start: Cell, targets: np.ndarray) -> list[Cell] | None:
    """Shortest allowed-move path from ``start`` to the nearest cell where ``targets`` is True.

    Breadth-first search, every move costing one step (the step count the paper's metrics use).
    Neighbours are expanded in the paper's order, so the result is deterministic.
    Returns the cells after ``start`` up to and including the target, or None if none is reachable.
    """
    h, w = passable.shape
    sx, sy = start
    if targets[sy, sx]:
        return []
    parent = np.full(h * w, -1, dtype=np.int64)
    start_i = sy * w + sx
    parent[start_i] = start_i
    queue: deque[int] = deque([start_i])
    while queue:
        i = queue.popleft()
        cell = (i % w, i // w)
        for d in NEIGHBOURS:
            if not move_allowed(passable, cell, d):
                continue
            j = (cell[1] + d[1]) * w + cell[0] + d[0]
            if parent[j] != -1:
                continue
            parent[j] = i
            if targets[j // w, j % w]:
                path = []
                while j != start_i:
                    path.append((j % w, j // w))
                    j = int(parent[j])
                return path[::-1]
            queue.append(j)
    return None


def shortest_path_dag(passable: np.ndarray, start: Cell, targets: np.ndarray):
    """Every cell on some shortest allowed-move path from ``start`` to its nearest target cells.

    Breadth-first from ``start`` until the first layer holding a target (depth D), then back from
    those targets layer by layer. Returns ``(depth, on_path)``: a dict cell -> depth for the cells
    on shortest paths (start at 0, the nearest targets at D), or None if no target is reachable.
    """
    h, w = passable.shape
    if targets[start[1], start[0]]:
        return {start: 0}
    layers: list[list[Cell]] = [[start]]
    depth = {start: 0}
    found: list[Cell] = []
    while layers[-1] and not found:
        nxt: list[Cell] = []
        for cell in layers[-1]:
            for d in NEIGHBOURS:
                if not move_allowed(passable, cell, d):
                    continue
                n = (cell[0] + d[0], cell[1] + d[1])
                if n in depth:
                    continue
                depth[n] = len(layers)
                nxt.append(n)
                if targets[n[1], n[0]]:
                    found.append(n)
        layers.append(nxt)
    if not found:
        return None
    on = {c: depth[c] for c in found}
    frontier = found
    for k in range(len(layers) - 2, -1, -1):
        prev = []
        for cell in frontier:
            for d in NEIGHBOURS:
                n = (cell[0] + d[0], cell[1] + d[1])
                if depth.get(n) == k and n not in on and move_allowed(passable, cell, d):
                    on[n] = k
                    prev.append(n)
        frontier = prev
    return on
