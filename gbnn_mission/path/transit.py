"""Transits as any-angle legs: line of sight on the grid, and string pulling of escape paths.

A deadlock escape (planner/gbnn.py) is a shortest path of 8-neighbour moves over covered cells.
Sailed as such it zigzags in 45 degree steps; the vehicle can instead sail straight wherever it
sees the next cell over navigable water. A leg between two cell centres is "in sight" when every
cell whose closed square the leg touches is passable: navigable squares never touch a grown
obstacle (geo/gridding.py), so such a leg keeps every clearance, and corner contacts count as
touches, which is the planner's no-corner-cutting rule for legs of any length.

Compiled: string pulling a long escape on a million-cell map costs O(escape length x leg length)
cell tests. The C library (gbnn_mission/native/transit.c) runs it when built, numba
(path/transit_numba.py, the same statements) otherwise; tests/path/test_transit.py runs both.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from gbnn_mission.native import library

#: Contacts within this distance (in cells) of a cell edge count as touching it (conservative).
EPS = 1e-9

_P, _I = ctypes.c_void_p, ctypes.c_int64


@functools.lru_cache(maxsize=1)
def _c():
    """The C functions (in_sight, pull), or None without the library."""
    lib = library()
    if lib is None:
        return None
    sight, pull = lib.gbnn_in_sight, lib.gbnn_pull
    sight.argtypes, sight.restype = [_P, _I, _I, _I, _I, _I, _I], _I
    pull.argtypes, pull.restype = [_P, _I, _I, _P, _P, _I, _P], _I
    return sight, pull


def _passable(passable: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(passable, dtype=np.bool_)


def in_sight(passable: np.ndarray, ax: int, ay: int, bx: int, by: int, *, engine: str = "auto") -> bool:
    """True if the leg from the centre of cell (ax, ay) to the centre of (bx, by) touches only
    ``passable`` ([y, x] bool) cells (closed squares: a leg through a corner touches all four
    cells there). ``engine``: "auto" (C when built), "c" or "numba"."""
    p = _passable(passable)
    fns = _c() if engine != "numba" else None
    if fns is None:
        from gbnn_mission.path.transit_numba import in_sight as nb
        return bool(nb(p, ax, ay, bx, by))
    return bool(fns[0](p.ctypes.data, p.shape[0], p.shape[1], int(ax), int(ay), int(bx), int(by)))


def pull_path(passable: np.ndarray, cells: np.ndarray, *, engine: str = "auto") -> np.ndarray:
    """The taut vertices (indices into ``cells``, (N, 2) x, y) of a cell path over ``passable``
    ([y, x] bool): from each kept vertex, the farthest later cell still in sight (greedy); first
    and last are always kept. Every leg between consecutive kept vertices is :func:`in_sight`."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) <= 2:
        return np.arange(len(cells))
    p = _passable(passable)
    xs, ys = cells[:, 0].copy(), cells[:, 1].copy()
    fns = _c() if engine != "numba" else None
    if fns is None:
        from gbnn_mission.path.transit_numba import pull
        return pull(p, xs, ys)
    keep = np.empty(len(cells), dtype=np.int64)
    m = fns[1](p.ctypes.data, p.shape[0], p.shape[1], xs.ctypes.data, ys.ctypes.data, len(cells),
               keep.ctypes.data)
    return keep[:m]
