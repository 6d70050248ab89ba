"""The GBNN planner, fast mode: the faithful mode's decisions without its per-move network update.

Why it can skip the update (spec, "Choosing the next cell"): an uncovered cell's activity is
exactly 1 after any update (input E >= 1 saturates g), and base.CoveragePlanner's rule ranks the
uncovered neighbours only, so while one exists Eq. 5 is 1 + c y_k: a local choice, whatever the
parameters. The only exception is a cell freed (obstacle removed, or made reachable) since the
last update: its activity is still the old one; such a move is scored with the replayed landscape.
The landscape decides only at deadlocks, among the moves of the shortest-path DAG (planner/gbnn.py).
There the activities are replayed on a window around the DAG from the log of input changes
(planner/window.py), and advanced one update per escape move, as the faithful mode does.

How much to replay (window margin R, history T) grows with the escape depth D, because a covered
cell D cells from the frontier holds about 0.16^D and its neighbours' order must come out right
to the last bit. Sources R cells beyond the nearest weigh 0.16^R relative, and the part of an
activity older than T updates at most 0.43^T / 0.16^D, so R = D + 20 and T = 2.5 D + 48 reach
below float64 rounding (1e-16); on small maps the window is the whole map and the history
complete, which is exact. (Measured: with R = D + 4, T = D + 10 the paths still match on the
test maps; with R = 1, T = 1 they do not.) A work budget caps R and T
on long escapes of big maps; there the far end of an escape follows an approximate landscape
(every candidate is still a shortest-path move, so the escape's length is unchanged), and the C
loop decides the moves of the windows taken near the frontier from bounds of that landscape
(CAPPED_BOUND_LEFT), replaying the window only when they do not.
On the C engine most escapes replay no landscape at all: Eq. 1-2 in floating point is monotone
(positive weights; g, [.]^+ and rounding never decrease), so a replay started from, and padded
with, values below the faithful ones stays below them at every update, and one from values above
stays above (kernels.c gbnn_replay_bound: covered cells from 0 and from beta sum W). Those two
bounds need neither the margin nor the history that the last bit needs, only enough to tell the
candidates apart: a move is made when the best candidate's lower bound is above every other's
upper bound (or they are known exactly and tie), which is the faithful choice whatever the bits
(kernels.c gbnn_escape_certified: margin D + 6, history 0.8 D + 6, replayed around the vehicle as
it moves, once more twice as long when they do not decide). When they do not (a near tie), the
landscape is replayed as above, on the window and history the escape started with (plus the moves
made since), which is the window the numba kernels replay: the moves are theirs, to the last
near tie. Window updates skip the cells the escape can no longer read (within 2 D' + 2 of the
vehicle with D' moves at most to go), which changes no move either.
Inner loops are compiled with numba (planner/kernels.py); per move there is no O(map) work. On
the C engine, :meth:`FastGBNNPlanner.run` (without ``max_steps``) runs the loop itself in C too
(native/driver.c: the sweeps and each whole escape, the same kernel calls as the Python loop below),
which spares the Python bookkeeping and the ctypes calls of each escape; ``step`` and
``run(max_steps=...)``, and the moves after a map change until its freed cells are behind, run the
Python loop (an escape there may stop at the step limit and go on at the next call).
The kernels are loaded once per process, when the first planner is built, and that time is
reported as ``kernel_load_seconds``, apart from ``planning_seconds`` (:func:`_load_kernels`). On
small maps the fast mode runs on numpy instead (planner/__init__.py ENGINES).
"""

from __future__ import annotations

import functools
import time
from typing import Callable

import numpy as np

from gbnn_mission.errors import PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import NEIGHBOURS
from gbnn_mission.planner import rule, templates
from gbnn_mission.planner.base import EXTENSION_CELLS, SWEEPS, CoveragePlanner
from gbnn_mission.planner.landscape import COVERED, OBSTACLE
from gbnn_mission.planner.params import GBNNParams
from gbnn_mission.planner.result import MOVE_KINDS, Deadlock, LazyTuple, Move, PlanResult
from gbnn_mission.planner.window import CODE, WindowLandscape

Cell = tuple[int, int]

#: Replay sizing (module doc): margin R = D + MARGIN, history T = 2.5 D + HISTORY.
MARGIN, HISTORY = 20, 48
#: Most window-cell updates one escape may cost before R and T are capped.
BUDGET = 3e7
#: Past the budget: window margin and history of the replays that follow the vehicle.
CAP_MARGIN, CAP_HISTORY = 64, 160
#: Bounds of the landscape (C engine, module doc): margin depth + BOUND_MARGIN, history
#: BOUND_SLOPE * depth + BOUND_HISTORY; used when the two cost BOUND_GAIN times less than the
#: landscape's replay (0.5: nearly always, since most escapes need no replay of the landscape
#: after them). Tuned on the 1000x1000 map and the 2 km survey by the cells updated (a build
#: with -DGBNN_COUNT counts them): 5, 0.8, 5 with one retry at 3.5 times (below) took 585 M and
#: 242 M; 6, 0.8, 6 with a retry at 2 times 680 M and 247 M, and the landscape replayed at every
#: escape and updated on its whole window 1,181 M and 368 M.
BOUND_MARGIN, BOUND_SLOPE, BOUND_HISTORY, BOUND_GAIN = 5, 0.8, 5, 0.5
#: The bounds are replayed around the vehicle when a move it weighs is this close to their edge.
BOUND_EDGE = 3
#: When the bounds do not decide a move: replay them this many times more, each time with this
#: factor on their margin and history, before the landscape is replayed. Most undecided moves
#: are 3-4 moves from the frontier, between candidates whose activities differ by 1e-6 to 1e-10
#: of their value (measured on the 1000x1000 map): a bound resolves that with about 25 updates
#: of history, which a retry at 2 times did not reach.
BOUND_TRIES, BOUND_RETRY = 1, 3.5
#: Escapes past the work budget (capped windows), C loop only (native/driver.c): a window taken
#: this close to the frontier (the DAG's depth left, in moves) is first tried on bounds of its
#: landscape (kernels.c gbnn_escape_capped, the bounds' sizes above), and replayed only when they
#: do not decide; one farther out is replayed. Nearer the frontier the bounds decide most moves
#: on boxes much smaller than the window (on the 2 km survey 30 or 35 took the fewest cells: 147.5 M
#: in all against 150.2 M at 25 and 153.6 M at 45; none on bounds 161.5 M; docs/fast-mode.md).
CAPPED_BOUND_LEFT = 32
#: Whether the C loop tries capped windows on bounds at all (CAPPED_BOUND_LEFT).
CAPPED_BOUNDED = True
#: Below this many cells x moves, landscape snapshots replay the whole history (exact).
EXACT_SNAPSHOT = 5e7
#: Moves between progress reports of :meth:`FastGBNNPlanner.run`.
CHUNK = 1 << 18
#: Deadlock records the C loop (native/driver.c) writes per call before it returns to Python.
DEADLOCK_RECORDS = 512


#: The warm-up map of :func:`_load_kernels`: a pocket, so that an escape replays its landscape.
_WARM_UP_MAP = "..#..\nS.#..\n.....\n..#.."


#: The compiled engines of the fast mode: the C library (planner/ckernels.py) and numba
#: (planner/kernels.py), the same kernels with the same results.
COMPILED = ("c", "numba")


@functools.lru_cache(maxsize=2)
def _kernels(engine: str = "numba"):
    """The kernels of a compiled ``engine``: "c" loads the C library, "numba" imports numba."""
    if engine == "c":
        from gbnn_mission.planner import ckernels
        return ckernels
    from gbnn_mission.planner import kernels
    return kernels


@functools.lru_cache(maxsize=2)
def _load_kernels(engine: str = "numba") -> None:
    """Load every kernel the planner calls, once per process, by planning a small map with a
    deadlock in both sweeps (with a snapshot): numba loads a kernel from its on-disk cache, or
    compiles it after an edit, at its first call, which would otherwise be timed as planning.
    The C library is loaded whole with its module (planner/ckernels.py): nothing to warm up."""
    if engine == "c":
        return
    for sweep in SWEEPS:
        FastGBNNPlanner(GridMap.from_text(_WARM_UP_MAP), sweep=sweep, engine=engine,
                        _warm_up=True).run(snapshot_step=1)


@functools.lru_cache(maxsize=64)
def _turn_tables(heading: Cell, c: float) -> tuple[np.ndarray, np.ndarray]:
    """y_k (Eq. 6) and c * y_k for each heading row (the 8 moves, then ``heading``) and move k.
    Shared between planners: read only."""
    rows = [*NEIGHBOURS, heading]
    turn = np.array([[rule.turn_term(hd, m) for m in NEIGHBOURS] for hd in rows])
    cy = np.array([[c * rule.turn_term(hd, m) for m in NEIGHBOURS] for hd in rows])
    return turn, cy


@functools.lru_cache(maxsize=4)
def _template_table(adv: int) -> np.ndarray:
    """The templates of Fig. 3 for kernels.sweep, for advance ``adv``. Shared: read only."""
    rows = []
    for t in templates.TEMPLATES:
        hd = templates.to_grid(t.heading, adv)
        b = templates.to_grid(templates.N[t.blocked], adv)
        k = NEIGHBOURS.index(templates.to_grid(templates.N[t.target], adv))
        f = templates.to_grid(templates.N[t.then], adv) if t.then is not None else (99, 99)
        rows.append((NEIGHBOURS.index(hd), b[0], b[1], k, f[0], f[1],
                     int(t.name in templates.LANE_END_TEMPLATES)))
    return np.array(rows, dtype=np.int64)


class FastGBNNPlanner(CoveragePlanner):
    """GBNN complete-coverage planner, fast mode (same decisions as :class:`GBNNPlanner`).

    Same arguments and dynamic interface as :class:`CoveragePlanner`: :meth:`step`, :meth:`run`,
    :meth:`add_obstacles`, :meth:`remove_obstacles`, :meth:`result`. ``budget``: most window-cell
    updates an escape may cost before its replay windows are capped (module doc).

    >>> from gbnn_mission.grid.gridmap import GridMap
    >>> r = FastGBNNPlanner(GridMap.from_text("S..\\n...\\n...")).run()
    >>> r.metrics()["coverage_rate"], r.total_steps, r.overlap_steps
    (1.0, 8, 0)
    """

    algorithm = "gbnn"

    def __init__(self, grid: GridMap, *, params: GBNNParams | None = None, budget: float = BUDGET,
                 engine: str = "numba", _warm_up: bool = False, **kw):
        if engine not in COMPILED:
            raise PlanningError(f"the fast planner's engine {engine!r} is unknown; use one of {', '.join(COMPILED)}")
        t0 = time.perf_counter()
        self.engine = engine
        self._k = _kernels(engine)
        if not _warm_up:  # (the warm-up's own planners: _load_kernels)
            _load_kernels(engine)
        #: seconds this planner spent loading the kernels (0 once loaded in the process)
        self.kernel_load_seconds = time.perf_counter() - t0
        self.params = params or GBNNParams()
        self.budget = budget
        self.c = self.params.c
        self._ready = False
        super().__init__(grid, **kw)
        n_cells = self.state.size
        cap = n_cells + 16
        self._px = np.empty(cap, dtype=np.int32)
        self._py = np.empty(cap, dtype=np.int32)
        self._kinds = np.empty(cap, dtype=np.uint8)
        self._over = np.empty(cap, dtype=np.bool_)
        self._px[0], self._py[0] = self.position
        self._log = np.empty((4, self._uncovered + 16), dtype=np.int32)
        h = tuple(self.heading)
        hi = NEIGHBOURS.index(h) if h in NEIGHBOURS else 8
        self._regs = np.array([*self.position, hi, -1, -1, 0, 0, self._uncovered, self.lane,
                               self.climb, self.ret], dtype=np.int64)
        self._turn, self._cy = _turn_tables(h, self.c)
        self._tmpl = _template_table(self.advance)
        self._sweep_ok = np.array([k in self._sweep_k for k in range(8)], dtype=np.bool_)
        self._lane_cov = self.sweep == "lanes"
        self._win = WindowLandscape(self.params, self._k)
        # the C escape skips the cells that cannot change if it knows E (ckernels.escape)
        self._escape_kw = {"E": float(self.params.E)} if engine == "c" else {}
        # bounds of the landscape (C engine): an uncovered cell saturates at 1 and an obstacle
        # at -1 in one update when E >= 1 and E > sum(W) (kernels.c gbnn_replay_bound)
        p = self.params
        self._bounds_ok = (engine == "c" and p.E >= 1.0 and p.E > p.weight_sum()
                           and all(w > 0 for w in self._win.ow))
        self._bound_shape = np.array([BOUND_MARGIN, BOUND_SLOPE, BOUND_HISTORY, BOUND_EDGE,
                                      BOUND_RETRY, BOUND_TRIES, CAPPED_BOUND_LEFT], dtype=np.float64)
        self._scratch = None
        self._fresh: dict[int, None] = {}
        self._settings = None   # the C loop's (ckernels.Settings), made at its first run
        #: how each escape on bounds of the landscape ended (C engine: the kernel's status; one
        #: of UNCERTAIN fell back to the landscape): which moves the bounds decided, for tests
        self.bound_statuses: list[int] = []
        #: seconds the C loop spent in its sweeps, DAG searches, escapes on bounds, landscape
        #: replays and escapes on the landscape (bench/planner_time.py prints them); then two
        #: counts: the capped escapes' moves decided by bounds, and their windows replayed after
        #: the bounds did not decide (CAPPED_BOUND_LEFT)
        self.c_loop_seconds = np.zeros(7)
        self._ready = True

    # -- buffers that stand for base's lists --------------------------------------------------

    @property
    def n_moves(self) -> int:
        return int(self._regs[5]) if self._ready else 0

    @property
    def path(self) -> list[Cell]:
        n = self.n_moves
        return list(zip(self._px[:n + 1].tolist(), self._py[:n + 1].tolist()))

    @path.setter
    def path(self, value) -> None:  # base.__init__ sets [start]; the buffers hold the rest
        if len(value) != 1:
            raise PlanningError("the fast planner's path is kept in buffers; it cannot be set")

    @property
    def kinds(self) -> list[str]:
        return [MOVE_KINDS[k] for k in self._kinds[:self.n_moves].tolist()]

    @kinds.setter
    def kinds(self, value) -> None:
        if len(value):
            raise PlanningError("the fast planner's move kinds cannot be set")

    @property
    def overlaps(self) -> list[bool]:
        return self._over[:self.n_moves].tolist()

    @overlaps.setter
    def overlaps(self, value) -> None:
        if len(value):
            raise PlanningError("the fast planner's overlaps cannot be set")

    # -- dynamic environment ------------------------------------------------------------------

    def add_obstacles(self, cells) -> int:
        self._before = CODE[self.state]
        return super().add_obstacles(cells)

    def remove_obstacles(self, cells) -> int:
        self._before = CODE[self.state]
        return super().remove_obstacles(cells)

    def _on_map_changed(self) -> None:
        """Log the input changes (Eq. 4) for the next update; note the freed cells."""
        before, self._before = self._before.ravel(), None
        self._regs[7] = self._uncovered
        now = CODE[self.state].ravel()
        idx = np.flatnonzero(before != now)
        t = self.n_moves + 1  # the next update sees the change
        rows = np.stack([np.full(len(idx), t), idx, before[idx], now[idx]], axis=1)
        nlog = int(self._regs[6])
        self._grow_log(len(rows) + self._uncovered + 16)
        self._log[:, nlog:nlog + len(rows)] = rows.T
        self._regs[6] = nlog + len(rows)
        for i in idx[now[idx] == 1].tolist():
            self._fresh[i] = None

    def _sync_out(self) -> None:
        r = self._regs
        self.position = (int(r[0]), int(r[1]))
        self.heading = NEIGHBOURS[r[2]] if r[2] < 8 else self.heading
        self._uncovered = int(r[7])
        self.lane, self.climb, self.ret = int(r[8]), int(r[9]), int(r[10])
        self._pending = None if r[3] < 0 else (int(r[3]), int(r[4]))

    # -- stepping -----------------------------------------------------------------------------

    def step(self) -> Move | None:
        n = self.n_moves
        self._advance(n + 1)
        if self.n_moves == n:
            return None
        return Move((int(self._px[n + 1]), int(self._py[n + 1])), MOVE_KINDS[self._kinds[n]],
                    bool(self._over[n]))

    def run(self, *, max_steps: int | None = None, progress: Callable[[int, int], None] | None = None,
            snapshot_step: int | None = None) -> PlanResult:
        """Step until done (or ``max_steps`` moves); see :meth:`CoveragePlanner.run`.
        ``snapshot_step``: the landscape after that many moves is replayed into the result."""
        limit = self.n_moves + (max_steps if max_steps is not None else 20 * self.state.size + 10)
        chunk = CHUNK
        # the C engine runs the whole loop in C (native/driver.c) when it may finish an escape past
        # a chunk's end: with no max_steps (a chunk's end only times the progress report)
        whole = self.engine == "c" and max_steps is None
        while self.n_moves < limit and not self.done:
            self._advance(min(limit, self.n_moves + chunk), whole=whole)
            if progress is not None:
                reach = int(np.count_nonzero(self._reachable))
                progress(reach - self._uncovered, reach)
        if max_steps is None and not self.done:
            raise PlanningError(f"planner stopped after {limit} moves without finishing coverage")
        snap = None
        if snapshot_step is not None:
            snap = (snapshot_step, self.landscape_at(snapshot_step))
        return self.result(snapshot=snap)

    def _advance(self, limit: int, whole: bool = False) -> None:
        t0 = time.perf_counter()
        try:
            self._advance_inner(limit, whole)
        finally:
            self._sync_out()
            self._elapsed += time.perf_counter() - t0

    def _grow(self, need: int) -> None:
        if need + 2 > len(self._px):
            cap = max(need + 2, int(len(self._px) * 1.5))
            for name in ("_px", "_py", "_kinds", "_over"):
                setattr(self, name, np.resize(getattr(self, name), cap))
        self._grow_log(8)

    def _grow_log(self, extra: int) -> None:
        nlog = int(self._regs[6])
        if nlog + extra > self._log.shape[1]:
            log = np.empty((4, max(nlog + extra, self._log.shape[1] * 5 // 4)), dtype=np.int32)
            log[:, :nlog] = self._log[:, :nlog]
            self._log = log

    def _advance_inner(self, limit: int, whole: bool = False) -> None:
        regs = self._regs
        while regs[7] > 0 and regs[5] < limit:
            if whole and not self._fresh and self._escape is None:
                self._run_c(limit)
                continue
            n = int(regs[5])
            n_max = min(limit, n + 1) if self._fresh else limit
            self._grow(n_max)
            fi, fa = self._fresh_activities()
            st = self._k.sweep(self.state, regs, self.advance, self.use_templates,
                               self._escape is not None, self._tmpl, self._cy, fi, fa,
                               self._px, self._py, self._kinds, self._over, self._log, n_max,
                               self._sweep_ok, self._lane_cov, EXTENSION_CELLS)
            if st == self._k.ADJACENT:
                self._close_escape()
                continue
            if st == self._k.DEADLOCK:
                self._escape_moves(n_max)
            if regs[5] > n:
                self._fresh = {}

    def _run_c(self, limit: int) -> None:
        """:meth:`_advance_inner` in C (native/driver.c gbnn_run, the same calls of the same
        kernels): sweeps and whole escapes until done or ``limit`` moves, with no escape open and
        no freed cell (the caller checks). Escapes may run past ``limit``."""
        k = self._k
        if self._settings is None:
            p, wl = self.params, self._win
            self._settings = k.Settings(
                advance=self.advance, use_templates=int(self.use_templates), ntmpl=self._tmpl.shape[0],
                lane_cov=int(self._lane_cov), ext_cells=EXTENSION_CELLS, r=wl.r, nw=wl.ow.shape[0],
                bounds_ok=int(self._bounds_ok) * (1 + 2 * int(CAPPED_BOUNDED)),  # 2: capped windows too
                margin=MARGIN, history=HISTORY, cap_margin=CAP_MARGIN,
                cap_history=CAP_HISTORY, bound_margin=BOUND_MARGIN, bound_history=BOUND_HISTORY,
                bound_slope=BOUND_SLOPE, bound_gain=BOUND_GAIN, budget=float(self.budget),
                beta=float(p.beta), E=float(p.E))
            self._dead = np.empty((DEADLOCK_RECORDS, 8), dtype=np.int64)
            self._out = np.zeros(5, dtype=np.int64)
        if self._scratch is None:
            n = self.state.size
            self._scratch = (np.full(n, -1, dtype=np.int32), np.empty(n, dtype=np.int32),
                             np.zeros(n, dtype=np.uint8))
        # room for a few moves (the C loop stops where the buffers end, and before an escape
        # that might not fit): grown when nearly full, not to the chunk's end
        self._grow(int(self._regs[5]) + 2)
        wl = self._win
        st = k.run(self.state, self._regs, self._settings, self._tmpl, self._cy, self._turn, wl.ox, wl.oy,
                   wl.ow, self._bound_shape, self._px, self._py, self._kinds, self._over, self._log, limit,
                   self._sweep_ok, *self._scratch, self._dead, self._out, self.c_loop_seconds)
        out = self._out
        for x, y, step, geo, steps, over, turns, bst in self._dead[:int(out[0])].tolist():
            self.deadlocks.append(Deadlock(cell=(x, y), step=step, kind="geodesic" if geo else "landscape",
                                           steps=steps, overlap_steps=over, turns=turns))
            if bst >= 0:
                self.bound_statuses.append(bst)
        if st == k.GROW:   # an escape might not fit in the path buffers or the log
            self._grow(len(self._px))
        elif st == k.NO_PATH:
            raise PlanningError(f"internal error: no path from {(int(out[1]), int(out[2]))} to an uncovered cell")
        elif st == k.LOST:
            raise PlanningError(f"internal error: the escape from {(int(out[1]), int(out[2]))} left its DAG at "
                                f"({out[3]}, {out[4]})")

    def _fresh_activities(self):
        """Activities of freed cells next to the vehicle, as the last update left them."""
        if not self._fresh:
            return np.empty(0, dtype=np.int64), np.empty(0)
        x, y = self.position
        w = self.shape[1]
        near = [i for i in self._fresh if abs(i % w - x) <= 1 and abs(i // w - y) <= 1]
        if not near:
            return np.empty(0, dtype=np.int64), np.empty(0)
        box = self._box(y, x, MARGIN + 16)
        act, _ = self._win.activity(self.state, self._log, int(self._regs[6]), box,
                                    self.n_moves, 4 * MARGIN + HISTORY)
        r = self._win.r
        vals = [act[i // w - box[0] + r, i % w - box[2] + r] for i in near]
        return np.array(near, dtype=np.int64), np.array(vals, dtype=np.float64)

    def _box(self, y, x, margin):
        """The window (y0, y1, x0, x1) of cells within ``margin`` of (x, y), clipped to the map."""
        h, w = self.shape
        return (max(y - margin, 0), min(y + margin + 1, h), max(x - margin, 0), min(x + margin + 1, w))

    def _escape_moves(self, n_max: int) -> None:
        regs = self._regs
        pos = (int(regs[0]), int(regs[1]))
        if self._escape is None:
            self._escape = {"cell": pos, "step": int(regs[5]), "kind": "landscape", "steps": 0,
                            "overlap": 0, "start_index": int(regs[5]), "visited": {pos}, "path": None}
        esc = self._escape
        if esc["path"] is None:
            esc["path"] = self._escape_dag(pos)
        win = esc["path"]
        while True:
            if win["bounded"]:
                st = self._bounded_moves(win, n_max)
                if st is None:
                    continue  # the bounds did not decide: on to the landscape
                if st == self._k.FRONTIER:
                    self._close_escape()
                return
            if win.get("x") is None:
                self._replay(win, (int(regs[0]), int(regs[1])))
            st, moves, geo, x = self._k.escape(
                self.state, regs, win["dag"], win["dy0"], win["dx0"], win["x"], win["ival"],
                win["ly0"], win["lx0"], win["bounds"], self._win.r, self._win.ox, self._win.oy,
                self._win.ow, self.params.beta, self._turn,
                self._px, self._py, self._kinds, self._over, self._log, n_max, self._sweep_ok,
                **self._escape_kw, **({"reach": win["reach"]} if self.engine == "c" else {}))
            win["x"] = x
            esc["steps"] += moves
            esc["overlap"] += moves - (st == self._k.FRONTIER)
            if geo:
                esc["kind"] = "geodesic"
            if st == self._k.FRONTIER:
                self._close_escape()
                return
            if st == self._k.STUCK:
                raise PlanningError(f"internal error: the escape from {esc['cell']} left its DAG at "
                                    f"({regs[0]}, {regs[1]})")
            if st != self._k.EDGE:
                return
            win["x"] = None  # the vehicle nears the window's edge: replay one around it

    def _bounded_moves(self, win: dict, n_max: int):
        """Escape moves decided by bounds of the landscape (kernels.c gbnn_escape_certified); the
        kernel's status, or None once the bounds no longer decide a move: the window is then
        replayed as it would have been at the escape's start (its box then, its history reaching
        as far back), so the moves that follow are the ones the landscape would have made."""
        regs, esc, k = self._regs, self._escape, self._k
        st, moves, geo = k.escape_certified(
            self.state, regs, win["dag"], win["dy0"], win["dx0"], win["depth"], self._win.r,
            self._win.ox, self._win.oy, self._win.ow, self.params.beta, float(self.params.E),
            self._turn, self._px, self._py, self._kinds, self._over, self._log, n_max,
            self._sweep_ok, self._bound_shape, win["reach"])
        esc["steps"] += moves
        esc["overlap"] += moves - (st == k.FRONTIER)
        if geo:
            esc["kind"] = "geodesic"
        if st == k.STUCK:
            raise PlanningError(f"internal error: the escape from {esc['cell']} left its DAG at "
                                f"({regs[0]}, {regs[1]})")
        self.bound_statuses.append(int(st))
        if st != k.UNCERTAIN:
            return st
        win["bounded"] = False
        self._replay(win, win["start"], extra=self.n_moves - win["start_step"])
        return None

    def _escape_dag(self, pos: Cell) -> dict:
        """The shortest-path DAG from ``pos`` to the nearest uncovered cells, and how to replay
        the landscape for it (module doc): exactly on a window holding every cell within
        D + MARGIN of ``pos``, or, past the work budget, on capped windows that follow the vehicle."""
        if self._scratch is None:
            n = self.state.size
            self._scratch = (np.full(n, -1, dtype=np.int32), np.empty(n, dtype=np.int32),
                             np.zeros(n, dtype=np.uint8))
        kw = {"r": self._win.r} if self.engine == "c" else {}  # C: and the DAG's reach
        dag, dy0, dx0, depth, cells, *reach = self._k.escape_dag(self.state, pos[0], pos[1],
                                                                 *self._scratch, **kw)
        if not cells:
            raise PlanningError(f"internal error: no path from {pos} to an uncovered cell")
        win = {"dag": dag, "dy0": dy0, "dx0": dx0, "x": None, "depth": depth,
               "reach": reach[0] if reach else None,
               "margin": depth + MARGIN, "history": 5 * depth // 2 + HISTORY, "inner": 0,
               "bounded": False, "start": pos, "start_step": self.n_moves}
        lbox = self._box(pos[1], pos[0], win["margin"])
        area = (lbox[1] - lbox[0]) * (lbox[3] - lbox[2])
        steps = min(win["history"], self.n_moves + 1)
        if area * (steps + depth) > self.budget:
            win.update(margin=CAP_MARGIN, history=CAP_HISTORY, inner=CAP_MARGIN // 3)
        elif self._bounds_ok:
            bbox = self._box(pos[1], pos[0], depth + BOUND_MARGIN)
            bhist = int(BOUND_SLOPE * depth) + BOUND_HISTORY
            barea = (bbox[1] - bbox[0]) * (bbox[3] - bbox[2])
            if 2 * barea * (min(bhist, self.n_moves + 1) + depth) * BOUND_GAIN < area * (steps + depth):
                win["bounded"] = True
        return win

    def _replay(self, win: dict, pos: Cell, extra: int = 0) -> None:
        """Replay the landscape on the window around ``pos`` that ``win`` asks for (with
        ``extra`` moves more of history)."""
        h, w = self.shape
        box = self._box(pos[1], pos[0], win["margin"])
        if self.engine == "c":  # only the cells the escape can read (kernels.c gbnn_replay_escape)
            x0, y0 = int(self._regs[0]), int(self._regs[1])
            d = int(win["dag"][y0 - win["dy0"], x0 - win["dx0"]])
            wl, p = self._win, self.params
            x, ival = self._k.replay_escape(self.state, self._log, int(self._regs[6]), *box,
                                            self.n_moves, win["history"] + extra, wl.r, wl.ox, wl.oy,
                                            wl.ow, float(p.beta), float(p.E), win["reach"], d)
        else:
            x, ival = self._win.activity(self.state, self._log, int(self._regs[6]), box, self.n_moves,
                                         win["history"] + extra)
        hh, ww = box[1] - box[0], box[3] - box[2]
        k = win["inner"]  # capped windows: replay again before the vehicle nears an inner edge
        bounds = [0 if box[0] == 0 else k, hh if box[1] == h else hh - k,
                  0 if box[2] == 0 else k, ww if box[3] == w else ww - k]
        win.update(x=x, ival=ival, ly0=box[0], lx0=box[2], bounds=np.array(bounds, dtype=np.int64))

    def _close_escape(self) -> None:
        esc, self._escape = self._escape, None
        n = self.n_moves
        si = esc["start_index"]
        turns = self._k.path_turns(self._px, self._py, max(si - 1, 0), n) if n - si >= 1 else 0
        self.deadlocks.append(Deadlock(
            cell=esc["cell"], step=esc["step"], kind=esc["kind"], steps=esc["steps"],
            overlap_steps=esc["overlap"], turns=turns,
        ))

    # -- the landscape, on demand ---------------------------------------------------------------

    def landscape_at(self, step: int | None = None) -> np.ndarray:
        """The landscape after ``step`` moves (default: now), replayed on the whole map: exact when
        the map times the history is small (:data:`EXACT_SNAPSHOT`), else over the last moves."""
        step = self.n_moves if step is None else step
        if not 0 <= step <= self.n_moves:
            raise PlanningError(f"snapshot step {step} is outside 0..{self.n_moves}")
        hist = step + 1 if self.state.size * (step + 1) <= EXACT_SNAPSHOT else 8 * MARGIN + HISTORY
        h, w = self.shape
        x, _ = self._win.activity(self.state, self._log, int(self._regs[6]), (0, h, 0, w), step, hist)
        r = self._win.r
        return x[r:r + h, r:r + w].copy()

    def activity_at(self, cell: Cell) -> float:
        box = self._box(int(cell[1]), int(cell[0]), 4 * MARGIN)
        x, _ = self._win.activity(self.state, self._log, int(self._regs[6]), box, self.n_moves,
                                  12 * MARGIN + HISTORY)
        r = self._win.r
        return float(x[cell[1] - box[0] + r, cell[0] - box[2] + r])

    def activity_copy(self) -> np.ndarray:
        return self.landscape_at()

    def params_dict(self) -> dict:
        return {**self.params.as_dict(), "mode": "fast", "engine": self.engine, "templates": self.use_templates}

    def _path_array(self, n: int) -> np.ndarray:
        """The path's n + 1 cells as an (n + 1, 2) int64 array, written column by column (no
        int32 copy of it first)."""
        path = np.empty((n + 1, 2), dtype=np.int64)
        path[:, 0] = self._px[:n + 1]
        path[:, 1] = self._py[:n + 1]
        return path

    def result(self, *, snapshot=None) -> PlanResult:
        """The plan so far. The fast mode keeps no landscape: ``activity`` is None unless a
        ``snapshot`` (step, array) is given, e.g. ``(n, self.landscape_at())``."""
        n = self.n_moves
        free = self.state != OBSTACLE
        covered = self.state == COVERED
        reachable = (self._reachable | covered) & free
        if snapshot is None:
            snapshot = (n, None)
        codes, flags = self._kinds[:n].copy(), self._over[:n].copy()
        return PlanResult(
            path=self._path_array(n),
            kinds=LazyTuple(codes, MOVE_KINDS), overlaps=LazyTuple(flags),
            free=free, covered=covered, reachable=reachable,
            deadlocks=tuple(self.deadlocks), activity=snapshot[1], activity_step=snapshot[0],
            planning_seconds=self._elapsed, params=self.params_dict(), algorithm=self.algorithm,
            kernel_load_seconds=self.kernel_load_seconds,
            kind_codes=codes, overlap_flags=flags,
        )
