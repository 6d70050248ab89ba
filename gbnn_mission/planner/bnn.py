"""The BNN baseline of the seed paper's Sec. 3.3: Yang & Luo's shunting network (IEEE T-SMC-B, 2004).

Each cell holds a neuron whose activity follows Grossberg's shunting equation (Yang & Luo's Eq. 1-3,
the seed paper's ref. 13)::

    dx_i/dt = -A x_i + (B - x_i) ([I_i]^+ + sum_j w_ij [x_j]^+) - (D + x_i) [I_i]^-     (S1)
    w_ij = mu / |i - j|   over the 8 neighbours (|i - j| = 1 or sqrt 2, both < R = 2)  (S2)
    I_i = +E uncovered, -E obstacle, 0 covered   (as GBNN's Eq. 4)                     (S3)

with the seed paper's parameters A = 20, mu = 0.7, B = D = 1, R = 2, E = 100 (Sec. 3.3).

Integration (the scheme and step are ours; neither paper states one). With the excitation
``S_e = [I]^+ + sum w [x]^+`` and inhibition ``S_i = [I]^-`` frozen over a step of length ``h``,
(S1) is linear in x_i, ``dx/dt = -lam x + B S_e - D S_i`` with ``lam = A + S_e + S_i``, and is
solved exactly: ``x <- x_inf + (x - x_inf) exp(-lam h)``, ``x_inf = (B S_e - D S_i) / lam``
(exponential Euler). Each update is a convex combination of x and x_inf, both in [-D, B], so the
activity stays in [-D, B] for any h: the scheme cannot blow up, unlike forward Euler, which needs
h < 2 / (A + E) ~ 0.017 here. Its equilibria are those of (S1) exactly (they reproduce Table 2's
+-0.8333 = +-E / (A + E)); the only error is the explicit lateral term, O(h). The default h is
0.005 (lam h <= 0.63); halving it or doubling it changes paper-like-30's step count by < 0.5%.

Engines (:data:`ENGINES`): the steps run in C (gbnn_mission/native/bnn.c) when the optional C
library is built, else in numpy, with the same bits: the same operations in the same order, and
numpy's own exp (found in numpy's library and checked against ``np.exp`` at load time). The C
step recomputes only the cells whose value can change (bnn.c's header says why that is exact).

The vehicle makes one move per ``move_time`` of network time, default 0.05 = 1/A, the passive
decay's time constant (ten steps of h). Neither paper gives a figure, and the number of stays
scales with 1/move_time: docs/bnn.md measures the sensitivity.
Next cell: the base class's Fig. 3 templates and Eq. 5 rule while an uncovered neighbour exists.
At a deadlock (none uncovered), Yang & Luo's behaviour as the seed paper describes it (Sec. 3.3,
Table 2): the vehicle STAYS in its cell while the cell's own activity is at least that of every
allowed neighbour, and each stay is a step (an overlapping one, Table 3); once a neighbour's
activity is larger it moves to the largest one, and may meet a new deadlock on the way (the
paper's (10,22) after (11,21)), which gets its own record. Stays are bounded: where the landscape
is flat around the vehicle (underflowed to 0, so it can never point a way out), after
``max_stays`` stays at one cell, or after ``max_escape_moves`` moves of one escape, the escape
falls back to a shortest point-to-point path to the nearest uncovered cell, recorded as a
"geodesic" escape in the metrics. (Elsewhere a stay always ends: with I = 0 a covered cell relaxes
to x_inf = B S / (A + S) with S <= sum w * max_j x_j = 4.78 max_j x_j, and x_inf < max_j x_j since
sum w = 4.78 < A = 20, so the cell's own activity falls below its largest neighbour's.)
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from gbnn_mission import native
from gbnn_mission.errors import ParameterError, PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import NEIGHBOURS, geodesic_path
from gbnn_mission.planner import rule
from gbnn_mission.planner.base import CoveragePlanner
from gbnn_mission.planner.landscape import UNCOVERED, UNDERFLOW, external_input

Cell = tuple[int, int]


@dataclass(frozen=True)
class BNNParams:
    """Parameters of the shunting network (S1-S3) and of the planner around it.

    Attributes:
        A: passive decay rate; B, D: upper and lower activity bounds; mu: lateral gain (S2);
            E: external input (S3). Paper Sec. 3.3: 20, 1, 1, 0.7, 100.
        c: turn weight of the Eq. 5 rule (as GBNN's, 0.5).
        dt: integration step h of the exponential-Euler scheme (network time).
        move_time: network time per vehicle move (a stay included); a multiple of ``dt``.
        warmup: network time integrated from rest before the first move.
        max_stays: stays at one deadlock cell before falling back to a point-to-point path.
        max_escape_moves: moves of one escape before the same fallback (0: 4 * (width + height)).
    """

    A: float = 20.0
    B: float = 1.0
    D: float = 1.0
    mu: float = 0.7
    E: float = 100.0
    c: float = 0.5
    dt: float = 0.005
    move_time: float = 0.05
    warmup: float = 0.05
    max_stays: int = 1000
    max_escape_moves: int = 0

    def __post_init__(self) -> None:
        for name in ("A", "B", "D", "mu", "E", "dt", "move_time"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ParameterError(f"BNN parameter {name}={v!r} is invalid: it must be a positive number")
        if not (isinstance(self.c, (int, float)) and math.isfinite(self.c) and self.c >= 0):
            raise ParameterError(f"BNN parameter c={self.c!r} is invalid: it must be >= 0 (paper: 0.5)")
        if not (math.isfinite(self.warmup) and self.warmup >= 0):
            raise ParameterError(f"BNN parameter warmup={self.warmup!r} is invalid: it must be >= 0")
        if self.substeps < 1 or abs(self.substeps * self.dt - self.move_time) > 1e-9 * self.move_time:
            raise ParameterError(
                f"BNN move_time={self.move_time} must be a whole multiple of dt={self.dt}")
        for name in ("max_stays", "max_escape_moves"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParameterError(f"BNN parameter {name}={v!r} is invalid: it must be an integer >= 0")

    @property
    def substeps(self) -> int:
        return int(round(self.move_time / self.dt))

    def weights(self) -> list[tuple[int, int, float]]:
        """The lateral connections (dx, dy, w) of (S2): mu for the 4 sides, mu / sqrt 2 corners."""
        return [(dx, dy, self.mu / math.hypot(dx, dy)) for dx, dy in NEIGHBOURS]

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


#: The network's engines: "c" is gbnn_mission/native/bnn.c, "numpy" the code below; "auto" takes
#: C when the library is built and loaded. Both give the same bits (tests/planner/test_bnn.py).
ENGINES = ("auto", "c", "numpy")

# How bnn.c computes exp(-lam h) (its GBNN_BNN_EXP_*), or None: numpy does it between two C calls.
_EXP_LIBM, _EXP_VEC8 = 0, 1


@dataclass(frozen=True)
class _NativeStep:
    """bnn.c's functions with their argument types set, and the exp that equals numpy's."""

    advance: object
    prepare: object
    finish: object
    exp_kind: int | None
    exp_fn: int | None


def _numpy_vec8_exp() -> int | None:
    """The address of the AVX-512 exp numpy calls for float64 (Intel SVML's, exported by numpy's
    core library), or None when numpy has none."""
    try:
        from numpy._core import _multiarray_umath as core
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as core
    try:
        return ctypes.cast(ctypes.CDLL(core.__file__).__svml_exp8_ha, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None


def _exp_probe() -> np.ndarray:
    """Arguments on which the exps are compared: the network's lam * -h for h = 0.005 lies in
    [-0.63, -0.1]; the wider range covers other parameters. glibc's exp and SVML's differ in the
    last bit on about 4% of these, so a wrong choice cannot pass."""
    rng = np.random.default_rng(13)
    return np.concatenate([-rng.uniform(0.0, 1.0, 1 << 16), -rng.uniform(0.0, 50.0, 1 << 14),
                           np.linspace(-1.0, 0.0, 4097)])


def _choose_exp(lib, probe: np.ndarray) -> tuple[int | None, int | None]:
    """The first of bnn.c's exps that gives numpy's bits on every value of ``probe``, as
    (kind, function address); (None, None) when none does (numpy then computes the exp)."""
    want = probe.copy()
    np.exp(want, out=want)  # as ShuntingNetwork.step calls it: in place, contiguous
    candidates = [(_EXP_LIBM, None)]
    vec8 = _numpy_vec8_exp()
    if vec8 is not None and lib.gbnn_bnn_vec8_usable():
        candidates.insert(0, (_EXP_VEC8, vec8))  # the one numpy calls when it has it
    got = np.empty_like(probe)
    for kind, fn in candidates:
        if lib.gbnn_bnn_exp(probe.size, probe.ctypes.data, got.ctypes.data, kind, fn) == 0 \
                and np.array_equal(got.view(np.int64), want.view(np.int64)):
            return kind, fn
    return None, None


@functools.lru_cache(maxsize=1)
def _native_step() -> tuple[_NativeStep | None, str | None]:
    """bnn.c's functions, or None and why they are not available."""
    lib = native.library()
    if lib is None:
        return None, native.why_unavailable()
    P, I, D, L = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double, ctypes.c_longlong
    signatures = {
        "gbnn_bnn_vec8_usable": ([], L),
        "gbnn_bnn_exp": ([I, P, P, L, P], L),
        "gbnn_bnn_advance": ([I, I, P, P, P, P, P, P, P, P, P, P, P, P, P, D, D, D, D, D, I, L,
                              L, P], L),
        "gbnn_bnn_prepare": ([I, I, P, P, P, P, P, P, D, D, D, D, P, P], None),
        "gbnn_bnn_finish": ([I, P, P, P, D], None),
    }
    fns = {}
    for name, (args, res) in signatures.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            return None, (f"the C library has no {name} (built without gbnn_mission/native/bnn.c): "
                          "rebuild it with `make venv` (or `python setup.py build_ext --inplace`)")
        fn.argtypes, fn.restype = args, res
        fns[name] = fn
    kind, fn = _choose_exp(lib, _exp_probe())
    return _NativeStep(fns["gbnn_bnn_advance"], fns["gbnn_bnn_prepare"], fns["gbnn_bnn_finish"],
                       kind, fn), None


class ShuntingNetwork:
    """The activity array ``x[y, x]`` of (S1) and its exponential-Euler integration.

    ``engine`` (:data:`ENGINES`): "c" runs the steps in gbnn_mission/native/bnn.c (an error when
    the library is not built), "numpy" in numpy, "auto" in C when it loads; the same bits. Each
    step makes a new array ``x`` (an array taken from it is never changed)."""

    def __init__(self, shape: tuple[int, int], params: BNNParams, *, engine: str = "auto"):
        if engine not in ENGINES:
            raise ParameterError(f"BNN engine {engine!r} is unknown: use one of {', '.join(ENGINES)}")
        self._c, why = (None, None) if engine == "numpy" else _native_step()
        if engine == "c" and self._c is None:
            raise PlanningError(f"BNN engine 'c' is not available: {why}")
        self.engine = "numpy" if self._c is None else "c"
        self.params = params
        self.x = np.zeros(shape)
        self._w = params.weights()
        self._pad = np.zeros((shape[0] + 2, shape[1] + 2))  # border 0: no neuron outside the map
        # work arrays: the same operations in the same order as written out in step(), without
        # a new array for every intermediate (the BNN baseline runs 10 steps a move)
        self._s, self._t = np.zeros(shape), np.zeros(shape)
        self._lam, self._xinf = np.zeros(shape), np.zeros(shape)
        if self._c is not None:
            self._init_c(shape)

    def lateral(self) -> np.ndarray:
        """sum_j w_ij [x_j]^+ for every cell; cells outside the map have no neuron."""
        h, w = self.x.shape
        pad = self._pad
        np.maximum(self.x, 0.0, out=pad[1:h + 1, 1:w + 1])
        s, t = self._s, self._t
        s.fill(0.0)
        for dx, dy, wt in self._w:
            np.multiply(pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w], wt, out=t)  # wt * [x_j]^+
            s += t
        return s

    def step(self, I: np.ndarray, h: float, *, pos: np.ndarray | None = None,
             neg: np.ndarray | None = None) -> None:
        """One exponential-Euler step of length ``h`` (module doc) with external input ``I``
        (``pos``/``neg``: [I]^+ and [-I]^+ when the caller has them; the C engine takes them
        from ``I``)."""
        if self._c is not None:
            self._advance_c(I, h, 1)
            return
        p = self.params
        pos = np.maximum(I, 0.0) if pos is None else pos
        s_i = np.maximum(-I, 0.0) if neg is None else neg
        s_e = self.lateral()
        np.add(pos, s_e, out=s_e)                       # s_e = [I]^+ + lateral
        lam = np.add(p.A, s_e, out=self._lam)
        lam += s_i                                      # lam = A + s_e + s_i
        x_inf = np.multiply(p.B, s_e, out=self._xinf)
        x_inf -= p.D * s_i
        x_inf /= lam                                    # x_inf = (B s_e - D s_i) / lam
        e = np.multiply(lam, -h, out=self._t)
        np.exp(e, out=e)                                # exp(-lam h)
        x = self.x - x_inf
        x *= e
        x += x_inf                                      # x_inf + (x - x_inf) exp(-lam h)
        x[np.abs(x) < UNDERFLOW] = 0.0  # no denormals (see landscape.UNDERFLOW)
        self.x = x

    def advance(self, I: np.ndarray, duration: float) -> None:
        """Integrate for ``duration`` of network time in steps of ``params.dt``."""
        n = int(round(duration / self.params.dt))
        if self._c is not None:
            self._advance_c(I, self.params.dt, n)
            return
        pos, neg = np.maximum(I, 0.0), np.maximum(-I, 0.0)  # I is constant over the advance
        for _ in range(n):
            self.step(I, self.params.dt, pos=pos, neg=neg)

    # -- the C engine (gbnn_mission/native/bnn.c) -----------------------------------------------

    def _init_c(self, shape: tuple[int, int]) -> None:
        rows, cols = shape
        if any(abs(dx) > 1 or abs(dy) > 1 for dx, dy, _ in self._w):
            raise PlanningError("internal error: bnn.c takes neighbours at most one cell away")
        self._dx = np.array([d[0] for d in self._w], dtype=np.int64)
        self._dy = np.array([d[1] for d in self._w], dtype=np.int64)
        self._wt = np.array([d[2] for d in self._w], dtype=np.float64)
        # bnn.c's state between calls (gbnn_bnn_advance): x and I of the last call, the columns
        # of each row that changed in the last step
        self._cx, self._Iprev = np.zeros(shape), np.zeros(shape)
        self._cpad = np.zeros((rows + 2, cols + 2))  # [x]^+ of _cx, border 0
        self._lo, self._hi = np.zeros(rows, dtype=np.int64), np.zeros(rows, dtype=np.int64)
        self._need, self._work = np.zeros(2 * rows, dtype=np.int64), np.zeros(3 * cols)
        self._bind_c()

    def _bind_c(self) -> None:
        """The addresses bnn.c is given, kept (a lookup costs more than a move's other work);
        the arrays behind them are held by this object, so they stay valid."""
        self._ptrs = tuple(a.ctypes.data for a in (
            self._cx, self._Iprev, self._cpad, self._lo, self._hi, self._need, self._work,
            self._dx, self._dy, self._wt))
        self._key = None  # what, when it changes, makes bnn.c recompute every cell
        self._given = self._given_ptr = self._I_in = self._I_ptr = None

    def __getstate__(self) -> dict:
        # functions and addresses are this process's and this object's: copies bind their own
        state = dict(self.__dict__)
        for k in ("_c", "_ptrs", "_given", "_given_ptr", "_I_in", "_I_ptr"):
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._c = None
        if self.engine == "c":
            self._c, why = _native_step()
            if self._c is None:
                raise PlanningError(f"BNN engine 'c' is not available: {why}")
            self._bind_c()

    def _advance_c(self, I: np.ndarray, h: float, n: int) -> None:
        """``n`` steps in bnn.c: the numpy step's operations in its order, cell by cell, into a
        new array x."""
        c, p = self._c, self.params
        x = self.x
        if x is self._given:  # the array of the last call (bnn.c finds any change made to it)
            X = self._given_ptr
        else:
            x = np.ascontiguousarray(x, dtype=np.float64)
            X = x.ctypes.data
        I = np.ascontiguousarray(I, dtype=np.float64)
        if I is not self._I_in:
            self._I_in, self._I_ptr = I, I.ctypes.data
        if not x.shape == I.shape == self._s.shape:
            raise PlanningError(f"internal error: BNN arrays x {x.shape} and I {I.shape} for a "
                                f"network of {self._s.shape}")
        rows, cols = x.shape
        out = np.empty_like(self._cx)
        O = out.ctypes.data
        if c.exp_kind is not None:
            key = (h, p.A, p.B, p.D)
            reset, self._key = key != self._key, key
            status = c.advance(rows, cols, X, self._ptrs[0], O, self._I_ptr, *self._ptrs[1:],
                               p.A, p.B, p.D, h, UNDERFLOW, n, reset, c.exp_kind, c.exp_fn)
            if status != 0:
                raise PlanningError(f"internal error: gbnn_bnn_advance failed ({status})")
        else:  # no exp of bnn.c gives numpy's bits: numpy's between the two halves of each step
            out[...] = x
            xinf, e = self._xinf, self._t
            Xi, E = xinf.ctypes.data, e.ctypes.data
            pad, dx, dy, wt = self._ptrs[2], *self._ptrs[7:]
            for _ in range(n):
                c.prepare(rows, cols, O, self._I_ptr, pad, dx, dy, wt, p.A, p.B, p.D, h, Xi, E)
                np.exp(e, out=e)
                c.finish(out.size, O, Xi, E, UNDERFLOW)
        self.x, self._given, self._given_ptr = out, out, O


class BNNPlanner(CoveragePlanner):
    """Yang & Luo's BNN coverage planner with the seed paper's deadlock waits (module doc).

    >>> from gbnn_mission.grid.gridmap import GridMap
    >>> r = BNNPlanner(GridMap.from_text("S..\\n...\\n...")).run()
    >>> r.metrics()["coverage_rate"], r.total_steps, r.stay_steps
    (1.0, 8, 0)
    """

    algorithm = "bnn"

    def __init__(self, grid: GridMap, *, params: BNNParams | None = None, engine: str = "auto",
                 **kw):
        self.params = params or BNNParams()
        self.c = self.params.c
        super().__init__(grid, **kw)
        self.net = ShuntingNetwork(self.state.shape, self.params, engine=engine)
        self._I = external_input(self.state, self.params.E)
        self.net.advance(self._I, self.params.warmup)

    def _on_map_changed(self) -> None:
        self._I = external_input(self.state, self.params.E)

    def _after_move(self, cell: Cell) -> None:
        self._I[cell[1], cell[0]] = 0.0
        self.net.advance(self._I, self.params.move_time)

    def activity_at(self, cell: Cell) -> float:
        return float(self.net.x[cell[1], cell[0]])

    def activity_copy(self) -> np.ndarray:
        return self.net.x.copy()

    def params_dict(self) -> dict:
        return {**self.params.as_dict(), "templates": self.use_templates}

    def _apply(self, cell: Cell, kind: str):
        heading = self.heading
        move = super()._apply(cell, kind)
        if cell == self.path[-2]:
            self.heading = heading  # a stay has no direction: keep the one the vehicle had
        return move

    def _close_escape(self) -> None:
        stays = self._escape.get("stays", 0)
        super()._close_escape()
        self.deadlocks[-1] = replace(self.deadlocks[-1], stays=stays)

    def _open_escape(self, pos: Cell) -> dict:
        # Same record as CoveragePlanner._choose opens, for a deadlock met during an escape.
        self._escape = {"cell": pos, "step": len(self.kinds), "kind": "landscape", "steps": 0,
                        "overlap": 0, "start_index": len(self.path) - 1, "visited": {pos},
                        "path": None}
        return self._escape

    def _deadlock_move(self, pos: Cell, cands) -> tuple[Cell, str]:
        esc = self._escape
        if esc["path"]:  # a point-to-point fallback in progress
            return esc["path"].pop(0), "geodesic"
        x = self.net.x
        best = max(((x[c[1], c[0]], rule.turn_term(self.heading, NEIGHBOURS[k]), -k, c)
                    for k, c in cands), default=None)
        if best is None:
            raise PlanningError(f"internal error: deadlock cell {pos} has no allowed neighbour")
        here = x[pos[1], pos[0]]
        if best[0] <= 0.0:  # flat landscape: it cannot tell a direction (nor ever will)
            return self._fallback(pos)
        if here >= best[0]:
            if pos != esc["cell"] or esc.get("moves", 0):  # a new deadlock met while escaping
                self._close_escape()
                esc = self._open_escape(pos)
            if esc.get("stays", 0) >= self.params.max_stays:
                return self._fallback(pos)
            esc["stays"] = esc.get("stays", 0) + 1
            return pos, "landscape"
        esc["moves"] = esc.get("moves", 0) + 1
        limit = self.params.max_escape_moves or 4 * sum(self.shape)
        if esc["moves"] > limit:
            return self._fallback(pos)
        return best[3], "landscape"

    def _fallback(self, pos: Cell) -> tuple[Cell, str]:
        esc = self._escape
        route = geodesic_path(self.passable, pos, self.state == UNCOVERED)
        if not route:
            raise PlanningError(f"internal error: no path from {pos} to an uncovered cell")
        esc["kind"] = "geodesic"
        esc["path"] = route[1:]
        return route[0], "geodesic"


def plan_grid(grid: GridMap, *, start: Cell | None = None, params: BNNParams | None = None,
              use_templates: bool = True, snapshot_step: int | None = None, **kw):
    """Plan complete coverage of ``grid`` with BNN; returns a :class:`PlanResult`."""
    planner = BNNPlanner(grid, start=start, params=params, use_templates=use_templates, **kw)
    return planner.run(snapshot_step=snapshot_step)
