"""The fast mode's kernels on the C library (gbnn_mission/native/kernels.c), with the numba
kernels' signatures and results (planner/kernels.py documents each), so planner/fast.py runs on
either: ``FastGBNNPlanner(engine="c")``. The C functions take pointers and sizes; arrays are
checked to be C-contiguous and of the kernels' dtypes, since the kernels write into them.
"""

from __future__ import annotations

import ctypes
import os
import weakref

import numpy as np

from gbnn_mission.errors import ParameterError, PlanningError
from gbnn_mission.native import library, why_unavailable

#: Kernel exit statuses and move kinds: the same numbers as planner/kernels.py.
LIMIT, DONE, DEADLOCK, ADJACENT, STUCK, EDGE, FRONTIER = 0, 1, 2, 3, 4, 5, 6
#: escape_bounded only: the bounds do not decide the next move
UNCERTAIN = 7
#: replay_bound: which bound
LOWER, UPPER = 1, 2
RULE, TEMPLATE, LANDSCAPE, GEODESIC, EXTENSION = 0, 1, 2, 3, 4
ERR_MEMORY = -1

_P, _I, _D = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
_SIGNATURES = {
    "gbnn_sweep": [_P, _I, _I, _P, _I, _I, _I, _P, _I, _P, _P, _P, _I, _P, _P, _P, _P, _P, _I, _I,
                   _P, _I, _I],
    "gbnn_replay": [_P, _I, _I, _P, _I, _I, _I, _I, _I, _I, _I, _I, _I, _P, _P, _P, _I, _D, _D, _P,
                    _P],
    "gbnn_replay_escape": [_P, _I, _I, _P, _I, _I, _I, _I, _I, _I, _I, _I, _I, _P, _P, _P, _I, _D, _D,
                           _P, _P, _P, _I, _I],
    "gbnn_replay_bound": [_P, _I, _I, _P, _I, _I, _I, _I, _I, _I, _I, _I, _I, _P, _P, _P, _I, _D, _D,
                          _P, _P, _I],
    "gbnn_escape_certified": [_P, _I, _I, _P, _P, _I, _I, _I, _I, _I, _I, _P, _P, _P, _I, _D, _D, _P,
                              _P, _P, _P, _P, _P, _I, _I, _P, _P, _P, _P],
    "gbnn_escape": [_P, _I, _I, _P, _P, _I, _I, _I, _I, _P, _P, _I, _I, _I, _I, _P, _I, _P, _P, _P,
                    _I, _D, _D, _P, _P, _P, _P, _P, _P, _I, _I, _P, _P, _P, _I],
    "gbnn_dag_search": [_P, _I, _I, _I, _I, _P, _P, _P, _P],
    "gbnn_dag_fill": [_I, _P, _I, _P, _P, _P, _I, _I, _I, _P, _I, _I],
    "gbnn_path_turns": [_P, _P, _I, _I],
    "gbnn_run": [_P, _I, _I, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _I, _P, _I, _I, _P, _P,
                 _P, _P, _P, _I, _P, _P, _P],
}


def _bind():
    lib = library()
    if lib is None:
        raise PlanningError(f"engine 'c' is not available: {why_unavailable()}")
    fns = {}
    for name, args in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.argtypes = args
        fn.restype = None if name == "gbnn_dag_fill" else ctypes.c_int64
        fns[name] = fn
    return fns


def threads_wanted() -> int:
    """GBNN_MISSION_THREADS if set, else 1 (no helper threads). Helpers pay on an idle machine
    (docs/fast-mode.md, Engines) and cost time on a busy one, where a helper that is not running holds
    up the update it has started; so they are asked for, not assumed."""
    raw = os.environ.get("GBNN_MISSION_THREADS", "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            raise ParameterError(f"GBNN_MISSION_THREADS={raw!r} is not a whole number; set it to 1 "
                                 "or more (1: no helper threads), or unset it") from None
        if n < 1:
            raise ParameterError(f"GBNN_MISSION_THREADS={raw!r} must be 1 or more (1: no helper threads)")
        return n
    return 1


def set_threads(n: int) -> int:
    """Share each big window's update among ``n`` threads (1: the caller alone); the number set
    (at most 8). The activities are the same bits with any number (kernels.c, threads.c)."""
    return int(library().gbnn_set_threads(int(n)))


_F = _bind()
library().gbnn_set_threads.argtypes, library().gbnn_set_threads.restype = [_I], _I
set_threads(threads_wanted())
_sweep, _replay, _escape = _F["gbnn_sweep"], _F["gbnn_replay"], _F["gbnn_escape"]
_replay_bound, _escape_certified = _F["gbnn_replay_bound"], _F["gbnn_escape_certified"]
_replay_escape = _F["gbnn_replay_escape"]
_dag_search, _dag_fill, _path_turns = _F["gbnn_dag_search"], _F["gbnn_dag_fill"], _F["gbnn_path_turns"]
_run = _F["gbnn_run"]

#: run's statuses besides DONE and LIMIT (native/driver.c): the deadlock records are full; the
#: path buffers or the log must grow before the next escape; no path to an uncovered cell; an
#: escape left its DAG
FULL, GROW, NO_PATH, LOST = 10, 11, 12, 13


class Settings(ctypes.Structure):
    """native/driver.c Settings: the planner's sizes and constants, as run takes them."""

    _fields_ = [(name, ctypes.c_int64) for name in (
        "advance", "use_templates", "ntmpl", "lane_cov", "ext_cells", "r", "nw", "bounds_ok", "margin",
        "history", "cap_margin", "cap_history", "bound_margin", "bound_history")] + [
        (name, ctypes.c_double) for name in ("bound_slope", "bound_gain", "budget", "beta", "E")]


#: id -> (weak reference to the array, pointer) of the arrays seen: a planner passes the same
#: buffers at every call, and ``ndarray.ctypes.data`` costs microseconds (a tenth of a second on
#: a million-cell plan). The reference is weak, so that a finished plan's buffers (34 MB on a
#: million cells) are freed with it, and its entry goes when the array does (an id is reused
#: only after that; the check that the reference is the array's covers the rest).
_POINTERS: dict[int, tuple[weakref.ref, int]] = {}


def _forget(key: int):
    """The callback that drops the entry of ``key`` when its array goes (not a newer entry)."""
    def gone(ref: weakref.ref) -> None:
        hit = _POINTERS.get(key)
        if hit is not None and hit[0] is ref:
            del _POINTERS[key]
    return gone


def _ptr(a: np.ndarray, dtype) -> int:
    """The data pointer of ``a``, which the kernel reads or writes in place."""
    key = id(a)
    hit = _POINTERS.get(key)
    if hit is not None and hit[0]() is a:
        return hit[1]
    if a.dtype != dtype or not a.flags.c_contiguous:
        raise PlanningError(f"internal error: a kernel array is {a.dtype}, "
                            f"{'' if a.flags.c_contiguous else 'not '}C-contiguous; expected {np.dtype(dtype)}")
    p = a.ctypes.data
    _POINTERS[key] = (weakref.ref(a, _forget(key)), p)
    return p


def _check(status: int, what: str) -> int:
    if status == ERR_MEMORY:
        raise PlanningError(f"out of memory in the C kernel {what}")
    return status


def sweep(state, regs, advance, use_templates, escape_open, tmpl, cy, fresh_idx, fresh_act,
          px, py, kinds, overlaps, log, n_max, sweep_ok, lane_cov, ext_cells):
    h, w = state.shape
    return _sweep(_ptr(state, np.uint8), h, w, _ptr(regs, np.int64), int(advance), int(use_templates),
                  int(escape_open), _ptr(tmpl, np.int64), tmpl.shape[0], _ptr(cy, np.float64),
                  _ptr(fresh_idx, np.int64), _ptr(fresh_act, np.float64), fresh_idx.shape[0],
                  _ptr(px, np.int32), _ptr(py, np.int32), _ptr(kinds, np.uint8),
                  _ptr(overlaps, np.bool_), _ptr(log, np.int32), log.shape[1], int(n_max),
                  _ptr(sweep_ok, np.bool_), int(lane_cov), int(ext_cells))


def replay(state, log, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, beta, E):
    h, w = state.shape
    hh, ww = y1 - y0, x1 - x0
    x = np.empty((hh + 2 * r, ww + 2 * r))
    ival = np.empty((hh, ww))
    _check(_replay(_ptr(state, np.uint8), h, w, _ptr(log, np.int32), log.shape[1], int(nlog), y0, y1,
                   x0, x1, int(t), int(history), int(r), _ptr(ox, np.int64), _ptr(oy, np.int64),
                   _ptr(ow, np.float64), ow.shape[0], float(beta), float(E), x.ctypes.data,
                   ival.ctypes.data), "replay")
    return x, ival


def replay_escape(state, log, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, beta, E, reach, d):
    """replay for an escape from a cell of layer ``d`` of its DAG, whose ``reach`` escape_dag
    returned: the cells it can never read are not updated (kernels.c gbnn_replay_escape); the
    moves are replay's."""
    h, w = state.shape
    hh, ww = y1 - y0, x1 - x0
    x = np.empty((hh + 2 * r, ww + 2 * r))
    ival = np.empty((hh, ww))
    _check(_replay_escape(_ptr(state, np.uint8), h, w, _ptr(log, np.int32), log.shape[1], int(nlog), y0,
                          y1, x0, x1, int(t), int(history), int(r), _ptr(ox, np.int64), _ptr(oy, np.int64),
                          _ptr(ow, np.float64), ow.shape[0], float(beta), float(E), x.ctypes.data,
                          ival.ctypes.data, _ptr(reach, np.int64), reach.shape[0] // 4 - 1, int(d)),
           "replay_escape")
    return x, ival


def replay_bound(state, log, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, beta, E, bound):
    """A lower (``bound=LOWER``) or upper (``UPPER``) bound of the faithful landscape on the
    window, as replay returns the landscape (kernels.c gbnn_replay_bound)."""
    h, w = state.shape
    hh, ww = y1 - y0, x1 - x0
    x = np.empty((hh + 2 * r, ww + 2 * r))
    ival = np.empty((hh, ww))
    _check(_replay_bound(_ptr(state, np.uint8), h, w, _ptr(log, np.int32), log.shape[1], int(nlog), y0,
                         y1, x0, x1, int(t), int(history), int(r), _ptr(ox, np.int64), _ptr(oy, np.int64),
                         _ptr(ow, np.float64), ow.shape[0], float(beta), float(E), x.ctypes.data,
                         ival.ctypes.data, int(bound)), "replay_bound")
    return x, ival


def escape_certified(state, regs, dag, dy0, dx0, depth, r, ox, oy, ow, beta, E, turn, px, py, kinds,
                     overlaps, log, n_max, sweep_ok, shape, reach):
    """The escape's moves that bounds of the landscape decide (kernels.c gbnn_escape_certified):
    ``shape`` is (margin, slope, history, edge, retry, tries) of the bounds; returns (status,
    moves, geodesic moves), the status UNCERTAIN when the bounds stopped deciding."""
    h, w = state.shape
    out = np.zeros(2, dtype=np.int64)
    st = _check(_escape_certified(
        _ptr(state, np.uint8), h, w, _ptr(regs, np.int64), _ptr(dag, np.int32), dag.shape[0],
        dag.shape[1], int(dy0), int(dx0), int(depth), int(r), _ptr(ox, np.int64), _ptr(oy, np.int64),
        _ptr(ow, np.float64), ow.shape[0], float(beta), float(E), _ptr(turn, np.float64),
        _ptr(px, np.int32), _ptr(py, np.int32), _ptr(kinds, np.uint8), _ptr(overlaps, np.bool_),
        _ptr(log, np.int32), log.shape[1], int(n_max), _ptr(sweep_ok, np.bool_), _ptr(shape, np.float64),
        out.ctypes.data, _ptr(reach, np.int64)), "escape_certified")
    return st, int(out[0]), int(out[1])


def escape(state, regs, dag, dy0, dx0, x, ival, ly0, lx0, bounds, r, ox, oy, ow, beta, turn,
           px, py, kinds, overlaps, log, n_max, sweep_ok, E=0.0, reach=None):
    """kernels.escape; ``E`` (the input of an uncovered cell, Eq. 4) lets the C update skip the
    cells that cannot change (kernels.c, Active); with the default 0 every cell is updated.
    ``reach`` (escape_dag's) lets it update only the cells the escape can read; by default it is
    computed from ``dag``."""
    if reach is None:
        reach = dag_reach(dag, dy0, dx0, r)
    h, w = state.shape
    out = np.zeros(2, dtype=np.int64)
    st = _check(_escape(
        _ptr(state, np.uint8), h, w, _ptr(regs, np.int64), _ptr(dag, np.int32), dag.shape[0],
        dag.shape[1], int(dy0), int(dx0), _ptr(x, np.float64), _ptr(ival, np.float64),
        ival.shape[0], ival.shape[1], int(ly0), int(lx0), _ptr(bounds, np.int64), int(r),
        _ptr(ox, np.int64), _ptr(oy, np.int64), _ptr(ow, np.float64), ow.shape[0], float(beta),
        float(E), _ptr(turn, np.float64), _ptr(px, np.int32), _ptr(py, np.int32), _ptr(kinds, np.uint8),
        _ptr(overlaps, np.bool_), _ptr(log, np.int32), log.shape[1], int(n_max),
        _ptr(sweep_ok, np.bool_), out.ctypes.data, _ptr(reach, np.int64), reach.shape[0] // 4 - 1), "escape")
    return st, int(out[0]), int(out[1]), x


def escape_dag(state, sx, sy, dist, queue, mark, r=1):
    """kernels.escape_dag, and the DAG's reach for a landscape of radius ``r`` (kernels.c Reach:
    4 (depth + 1) int64), which the C escapes take: ``(dag, y0, x0, depth, cells, reach)``."""
    h, w = state.shape
    info = np.zeros(5, dtype=np.int64)
    n = _dag_search(_ptr(state, np.uint8), h, w, int(sx), int(sy), _ptr(dist, np.int32),
                    _ptr(queue, np.int32), _ptr(mark, np.uint8), info.ctypes.data)
    if n == 0:
        return np.full((1, 1), -1, dtype=np.int32), 0, 0, 0, 0, np.zeros(4, dtype=np.int64)
    ymin, ymax, xmin, xmax, depth = info.tolist()
    dag = np.full((ymax - ymin + 1, xmax - xmin + 1), -1, dtype=np.int32)
    reach = np.empty(4 * (depth + 1), dtype=np.int64)
    _dag_fill(w, queue.ctypes.data, n, dist.ctypes.data, mark.ctypes.data, dag.ctypes.data,
              dag.shape[1], ymin, xmin, reach.ctypes.data, depth, int(r))
    return dag, ymin, xmin, depth, int(n), reach


def dag_reach(dag, dy0, dx0, r=1):
    """The reach of a DAG given as a grid (escape_dag's first three results), in numpy."""
    depth = int(dag.max()) if dag.size else 0
    reach = np.empty(4 * (depth + 1), dtype=np.int64)
    big = np.iinfo(np.int64).max // 4
    reach[0::4], reach[2::4], reach[1::4], reach[3::4] = big, big, -big, -big
    ii, jj = np.nonzero(dag >= 0)
    L = dag[ii, jj].astype(np.int64)
    y, x, rL = ii + dy0, jj + dx0, r * dag[ii, jj].astype(np.int64)
    np.minimum.at(reach, 4 * L, y - rL)
    np.maximum.at(reach, 4 * L + 1, y + rL)
    np.minimum.at(reach, 4 * L + 2, x - rL)
    np.maximum.at(reach, 4 * L + 3, x + rL)
    e = reach.reshape(-1, 4)
    e[:, 0] = np.minimum.accumulate(e[::-1, 0])[::-1]
    e[:, 1] = np.maximum.accumulate(e[::-1, 1])[::-1]
    e[:, 2] = np.minimum.accumulate(e[::-1, 2])[::-1]
    e[:, 3] = np.maximum.accumulate(e[::-1, 3])[::-1]
    return reach


def path_turns(px, py, first, last):
    return int(_path_turns(_ptr(px, np.int32), _ptr(py, np.int32), int(first), int(last)))


def run(state, regs, settings, tmpl, cy, turn, ox, oy, ow, bound_shape, px, py, kinds, overlaps, log,
        soft, sweep_ok, dist, queue, mark, dead, out, secs):
    """native/driver.c gbnn_run: the planner's loop (planner/fast.py _advance_inner with its
    escapes) in C, from a state with no escape open and no freed cell, until done or ``soft``
    moves (with no escape open), or a status of :data:`FULL`, :data:`GROW`, :data:`NO_PATH` or
    :data:`LOST`. ``dead`` ((k, 8) int64) receives the deadlock records; ``out`` (5 int64): their
    number, then the escape's cell and the vehicle's for NO_PATH and LOST; ``secs`` (5 float64):
    the seconds of the sweeps, DAG searches, escapes on bounds, landscape replays and escapes on the
    landscape are added to it. Returns the status."""
    h, w = state.shape
    st = _check(_run(
        _ptr(state, np.uint8), h, w, _ptr(regs, np.int64), ctypes.byref(settings), _ptr(tmpl, np.int64),
        _ptr(cy, np.float64), _ptr(turn, np.float64), _ptr(ox, np.int64), _ptr(oy, np.int64),
        _ptr(ow, np.float64), _ptr(bound_shape, np.float64), _ptr(px, np.int32), _ptr(py, np.int32),
        _ptr(kinds, np.uint8), _ptr(overlaps, np.bool_), px.shape[0], _ptr(log, np.int32), log.shape[1],
        int(soft), _ptr(sweep_ok, np.bool_), _ptr(dist, np.int32), _ptr(queue, np.int32),
        _ptr(mark, np.uint8), _ptr(dead, np.int64), dead.shape[0], _ptr(out, np.int64),
        out[1:].ctypes.data, _ptr(secs, np.float64)), "run")
    return st
