"""What a plan is: the cell path, how each move was chosen, and the paper's Table 4 metrics."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

Cell = tuple[int, int]

#: How a move was chosen.
MOVE_KINDS = ("rule", "template", "landscape", "geodesic", "extension")


class LazyTuple(Sequence):
    """A tuple made from an array the first time it is read, not before: the fast planner's
    ``kinds`` and ``overlaps`` (a million moves' worth of Python objects, which the route and the
    report do not read: they read the arrays). It compares equal to the tuple it stands for, and
    its length needs no tuple."""

    __slots__ = ("_codes", "_table", "_tuple")

    def __init__(self, codes: np.ndarray, table=None):
        self._codes, self._table, self._tuple = codes, table, None

    def _items(self) -> tuple:
        if self._tuple is None:
            if self._table is None:
                self._tuple = tuple(self._codes.tolist())
            else:
                self._tuple = tuple(np.array(self._table, dtype=object)[self._codes].tolist())
        return self._tuple

    def __len__(self) -> int:
        return len(self._codes)

    def __getitem__(self, i):
        return self._items()[i]

    def __iter__(self):
        return iter(self._items())

    def count(self, value) -> int:
        return self._items().count(value)

    def __eq__(self, other) -> bool:
        if isinstance(other, LazyTuple):
            other = other._items()
        return self._items() == other if isinstance(other, tuple) else NotImplemented

    def __hash__(self) -> int:
        return hash(self._items())

    def __repr__(self) -> str:
        return repr(self._items())


@dataclass(frozen=True)
class Move:
    """One cell-to-cell move. ``kind`` is one of :data:`MOVE_KINDS`; ``overlap`` is True when the
    target was already covered."""

    cell: Cell
    kind: str
    overlap: bool


@dataclass(frozen=True)
class Deadlock:
    """One deadlock (no uncovered free neighbour) and the escape that left it (Table 3)."""

    cell: Cell
    step: int          # index of the move that left the deadlock cell
    kind: str          # "landscape" or "geodesic" (geodesic if the fallback was needed at all)
    steps: int         # moves of the escape, up to and including the first uncovered cell
    overlap_steps: int  # moves of the escape into covered cells (stays included)
    turns: int
    stays: int = 0     # moves of the escape that stayed in the same cell (BNN only; Table 3)


def count_turns(path: np.ndarray) -> int:
    """Changes of heading along a path of cells (Table 4's turns).

    A stay (a "move" to the same cell, BNN's deadlock wait) has no heading: it is skipped, so
    moving on in the same direction after a wait is no turn.
    """
    path = np.asarray(path)
    if len(path) < 3:
        return 0
    return _turns(path[1:] - path[:-1])


def _moved(d: np.ndarray) -> np.ndarray:
    """For each step of ``d`` ((N, 2) int), whether it moves (column by column: several times
    faster than ``np.any(d != 0, axis=1)`` on a million steps)."""
    return (d[:, 0] != 0) | (d[:, 1] != 0)


def _turns(d: np.ndarray, code: np.ndarray | None = None) -> int:
    """:func:`count_turns` of the path whose steps are ``d`` (and ``code``, their
    :func:`unit_step_codes`, if known: on those a turn is a change of code)."""
    if code is not None:
        if not code.all():
            code = code[code != 0]
        return int(np.count_nonzero(code[1:] != code[:-1])) if len(code) >= 2 else 0
    moved = _moved(d)
    if not moved.all():
        d = d[moved]
    if len(d) < 2:
        return 0
    return int(np.count_nonzero((d[1:, 0] != d[:-1, 0]) | (d[1:, 1] != d[:-1, 1])))


def unit_step_codes(d: np.ndarray) -> np.ndarray | None:
    """The steps ``d`` ((M, 2) int) of a cell path as one int8 code each, dx * 3 + dy (-4..4:
    0 a stay, an even code a diagonal move), when every step is to an 8-neighbour or a stay;
    else None. Two steps are the same exactly when their codes are: one comparison of bytes
    where a step would take two of int64s."""
    if len(d) and (d.min() < -1 or d.max() > 1):
        return None
    d8 = d.astype(np.int8)
    return d8[:, 0] * 3 + d8[:, 1]


@dataclass(frozen=True)
class PlanResult:
    """A finished (or stopped) plan.

    Attributes:
        path: (N, 2) int array of cells (x, y), the start first.
        kinds: how each move (path[i] -> path[i+1]) was chosen.
        overlaps: for each move, whether its target was already covered.
        free: the final map (obstacles added or removed on the way included).
        covered: cells covered by the path on the final map.
        reachable: free cells reachable from the path on the final map (covered ones included).
        deadlocks: one record per deadlock escape.
        activity: the landscape at the end (or at ``snapshot_step`` if that was asked).
        activity_step: the move count at which ``activity`` was taken.
        planning_seconds: time spent planning (choosing and making moves) alone.
        kernel_load_seconds: time spent loading the fast mode's compiled kernels (numba's
            import and cache load, or their compilation after an edit), apart from planning;
            0 when they were loaded already in this process or not used (engine "numpy").
        kind_codes: optional, ``kinds`` as the planner keeps them: a uint8 array of indices
            into :data:`MOVE_KINDS`, one per move; derived from ``kinds`` when not given.
        overlap_flags: optional, ``overlaps`` as a bool array; derived when not given.

    The arrays (:attr:`move_kind_codes`, :attr:`move_overlaps`, :attr:`steps`) are what the
    route and the metrics read on a million-move plan: no pass over a million Python objects.
    """

    path: np.ndarray
    kinds: tuple[str, ...]
    overlaps: tuple[bool, ...]
    free: np.ndarray
    covered: np.ndarray
    reachable: np.ndarray
    deadlocks: tuple[Deadlock, ...]
    activity: np.ndarray | None
    activity_step: int
    planning_seconds: float
    params: dict = field(default_factory=dict)
    algorithm: str = "gbnn"
    kernel_load_seconds: float = 0.0
    kind_codes: np.ndarray | None = None
    overlap_flags: np.ndarray | None = None

    @cached_property
    def move_kind_codes(self) -> np.ndarray:
        """How each move was chosen: uint8 indices into :data:`MOVE_KINDS` (``kinds`` as codes)."""
        if self.kind_codes is not None:
            return np.asarray(self.kind_codes, dtype=np.uint8)
        index = {k: i for i, k in enumerate(MOVE_KINDS)}
        return np.fromiter(map(index.__getitem__, self.kinds), dtype=np.uint8, count=len(self.kinds))

    @cached_property
    def move_overlaps(self) -> np.ndarray:
        """``overlaps`` as a bool array."""
        if self.overlap_flags is not None:
            return np.asarray(self.overlap_flags, dtype=bool)
        try:
            flags = np.frombuffer(bytes(self.overlaps), dtype=np.uint8)  # bools: one C-level pass
        except (TypeError, ValueError):   # not Python bools or 0/1 ints
            return np.asarray(self.overlaps, dtype=bool).reshape(-1)
        return flags.view(bool) if flags.max(initial=0) <= 1 else flags != 0

    @cached_property
    def steps(self) -> np.ndarray:
        """(N - 1, 2) int: the step of each move (``path[i + 1] - path[i]``; 0, 0 for a stay)."""
        p = np.asarray(self.path).reshape(-1, 2)
        return p[1:] - p[:-1]

    @cached_property
    def step_codes(self) -> np.ndarray | None:
        """:func:`unit_step_codes` of :attr:`steps` (None if a step is longer than a neighbour's)."""
        return unit_step_codes(self.steps)

    @property
    def reachable_cells(self) -> int:
        return int(np.count_nonzero(self.reachable))

    @property
    def covered_cells(self) -> int:
        return int(np.count_nonzero(self.covered & self.reachable))

    @property
    def unreachable(self) -> np.ndarray:
        """Free cells that no allowed move sequence from the start reaches."""
        return self.free & ~self.reachable

    @property
    def total_steps(self) -> int:
        return len(self.kinds)

    def _count_kind(self, kind: str) -> int:
        if self.kind_codes is None and "move_kind_codes" not in self.__dict__:
            return self.kinds.count(kind)   # a C loop; building the codes would cost more
        return int(np.count_nonzero(self.move_kind_codes == MOVE_KINDS.index(kind)))

    @property
    def overlap_steps(self) -> int:
        return int(np.count_nonzero(self.move_overlaps))

    @property
    def stay_steps(self) -> int:
        """Moves that stayed in the same cell (BNN's deadlock waits; 0 for GBNN)."""
        if len(self.path) < 2:
            return 0
        code = self.step_codes
        if code is not None:
            return int(len(code) - np.count_nonzero(code))
        return int(len(self.steps) - np.count_nonzero(_moved(self.steps)))

    @property
    def diagonal_steps(self) -> int:
        """Moves to a diagonal neighbour (both coordinates change)."""
        code = self.step_codes
        if code is not None:   # the even codes: the diagonals and the stays
            return int(len(code) - np.count_nonzero(code & 1)) - self.stay_steps
        d = self.steps
        return int(np.count_nonzero((d[:, 0] != 0) & (d[:, 1] != 0)))

    def metrics(self) -> dict:
        """Table 4's rows, as the report carries them."""
        total = self.total_steps
        reach = self.reachable_cells
        covered = self.covered_cells
        overlap = self.overlap_steps
        esc = {"landscape": 0, "geodesic": 0}
        for d in self.deadlocks:
            esc[d.kind] += 1
        unreachable = self.unreachable
        # most plans reach every cell: no pass over the map's million cells for their indices
        uy, ux = np.nonzero(unreachable) if unreachable.any() else (np.zeros(0, np.int64),) * 2
        return {
            "algorithm": self.algorithm,
            "coverage_rate": (covered / reach) if reach else 1.0,
            "reachable_cells": reach,
            "covered_cells": covered,
            "unreachable_cells": int(len(ux)),
            "unreachable": [[int(x), int(y)] for x, y in zip(ux[:1000], uy[:1000])],
            "total_steps": total,
            "overlap_steps": overlap,
            "overlap_rate": (overlap / total) if total else 0.0,
            "turns": _turns(self.steps, self.step_codes) if len(self.path) >= 3 else 0,
            "escape_turns": int(sum(d.turns for d in self.deadlocks)),
            "deadlocks": len(self.deadlocks),
            "stays": self.stay_steps,
            "escapes": esc,
            "template_moves": self._count_kind("template"),
            "planning_seconds": self.planning_seconds,
            "kernel_load_seconds": self.kernel_load_seconds,
        }

    def to_report(self) -> dict:
        """The JSON report of ``plan-grid``: metrics, parameters, deadlocks and the path."""
        rep = self.metrics()
        rep["params"] = dict(self.params)
        rep["deadlock_table"] = [
            {"cell": list(d.cell), "step": d.step, "escape": d.kind, "steps": d.steps,
             "overlap_steps": d.overlap_steps, "turns": d.turns, "stays": d.stays}
            for d in self.deadlocks
        ]
        rep["path"] = self.path.tolist()
        rep["move_kinds"] = list(self.kinds)
        return rep
