"""What every coverage planner shares: the map state, the vehicle, moves, dynamic changes.

A planner is steppable: :meth:`CoveragePlanner.step` makes one move and returns it (None once every
reachable cell is covered). Between moves the caller may add obstacle cells or free obstacle cells
(the paper's Sec. 3.2), and coverage then completes on the new map. Subclasses supply the activity
landscape and what to do at a deadlock.
"""

from __future__ import annotations

import time
from typing import Callable, Iterable

import numpy as np

from gbnn_mission.errors import ParameterError, PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import (
    NEIGHBOURS,
    allowed_neighbours,
    move_allowed,
    reachable_mask,
)
from gbnn_mission.planner import rule, templates
from gbnn_mission.planner.landscape import COVERED, OBSTACLE, UNCOVERED, UNREACHABLE
from gbnn_mission.planner.result import Deadlock, Move, PlanResult, count_turns

Cell = tuple[int, int]


#: Sweeps: "lanes" (survey-grade: sweeping moves along and across the lanes only, the 4
#: lane-aligned neighbours; escapes still use all 8) and "paper" (the paper's 8-neighbour rule).
SWEEPS = ("lanes", "paper")
#: Indices (into NEIGHBOURS) of the lane-aligned moves: left, up, right, down.
LANE_MOVES = (1, 3, 5, 7)
#: The "lanes" sweep's extension template: at a lane end, when the next lane reaches at most this
#: many cells beyond it, sail that extension first and back down over it (to the cell below the
#: lane change: at most this many cells + 1) instead of leaving it as a pocket to escape to later
#: (docs/planner.md, Survey-grade paths).
EXTENSION_CELLS = 5


def sweep_moves(sweep: str) -> tuple[int, ...]:
    """The neighbour indices a sweep may move to while an uncovered one is in reach.
    Raises :class:`ParameterError` for an unknown sweep."""
    if sweep == "paper":
        return tuple(range(8))
    if sweep == "lanes":
        return LANE_MOVES
    raise ParameterError(f"sweep {sweep!r} is unknown; use one of {', '.join(SWEEPS)} "
                         "(lanes: survey-grade lanes, paper: the paper's 8-neighbour rule)")


def default_heading(grid: GridMap, start: Cell) -> tuple[int, int]:
    """First-move heading: along the lane axis (y), towards the farther map edge."""
    return (0, -1) if start[1] >= (grid.height - 1) / 2 else (0, 1)


def default_advance(grid: GridMap, start: Cell) -> int:
    """Sweep advance along x: towards the farther map edge (+1 right, -1 left)."""
    return 1 if start[0] <= (grid.width - 1) / 2 else -1


class CoveragePlanner:
    """Shared mechanics of grid coverage planners (GBNN, BNN).

    Args:
        grid: the map; its ``start`` is used unless ``start`` is given.
        start: the start cell (x, y).
        heading: the heading before the first move (default: along the lanes, see
            :func:`default_heading`).
        advance: +1 or -1, the direction lanes advance in (default: :func:`default_advance`).
        use_templates: apply the obstacle-edge templates of Fig. 3.
        covered: cells already covered (e.g. by the vehicle before a replan), [y, x] bool.
        sweep: "paper" (default here: the paper's rule over the 8 neighbours) or "lanes" (sweeping
            moves only to the 4 lane-aligned neighbours; a cell with none uncovered is a deadlock,
            escaped over all 8). See :data:`SWEEPS`.
    """

    algorithm = "base"

    def __init__(self, grid: GridMap, *, start: Cell | None = None, heading=None,
                 advance: int | None = None, use_templates: bool = True,
                 covered: np.ndarray | None = None, sweep: str = "paper"):
        self.sweep = sweep
        self._sweep_k = frozenset(sweep_moves(sweep))
        if start is None:
            if grid.start is None:
                raise PlanningError(f"{grid.name}: the map has no start cell 'S'; give a start (x, y)")
            start = grid.start
        start = grid.check_start(start)
        self.grid_name = grid.name
        self.state = np.where(grid.free, UNCOVERED, OBSTACLE).astype(np.uint8)
        if covered is not None:
            if covered.shape != self.state.shape:
                raise PlanningError(f"covered mask shape {covered.shape} != map shape {self.state.shape}")
            self.state[covered & grid.free] = COVERED
        self.position: Cell = start
        self.heading = tuple(heading) if heading is not None else default_heading(grid, start)
        #: dy of the last move along the lanes (+1 / -1; 0 before any): the "lanes" sweep's memory
        self.lane = int(self.heading[1]) if self.heading[0] == 0 else 0
        self.climb = 0   # lanes: sailing up a lane's extension, in this dy (0: not)
        self.ret = 0     # lanes: sailing back down over the extension, in this dy (0: not)
        self.advance = advance if advance is not None else default_advance(grid, start)
        self.use_templates = use_templates
        self.path: list[Cell] = [start]
        self.kinds: list[str] = []
        self.overlaps: list[bool] = []
        self.deadlocks: list[Deadlock] = []
        self._pending: Cell | None = None       # template follow-up (a, b)
        self._escape: dict | None = None        # the deadlock escape in progress
        self._elapsed = 0.0
        self.state[start[1], start[0]] = COVERED
        self._refresh_reachability()

    # -- map queries ------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        return self.state.shape

    @property
    def passable(self) -> np.ndarray:
        """[y, x] bool: not an obstacle (kept between map changes; read only)."""
        return self._passable

    def is_blocked(self, cell: Cell) -> bool:
        x, y = cell
        h, w = self.state.shape
        return not (0 <= x < w and 0 <= y < h) or self.state[y, x] == OBSTACLE

    def remaining(self) -> int:
        """Reachable cells still uncovered (kept as a count: O(1) per move)."""
        return self._uncovered

    @property
    def done(self) -> bool:
        return self.remaining() == 0

    def _refresh_reachability(self) -> None:
        """Mark free uncovered cells that the vehicle cannot reach as UNREACHABLE (and back)."""
        st = self.state
        st[st == UNREACHABLE] = UNCOVERED
        self._passable = st != OBSTACLE  # moves only cover cells: obstacles change here alone
        reach = reachable_mask(self._passable, self.position)
        st[(st == UNCOVERED) & ~reach] = UNREACHABLE
        self._reachable = reach
        self._uncovered = int(np.count_nonzero(st == UNCOVERED))

    # -- dynamic environment (Sec. 3.2) ------------------------------------------------------

    def add_obstacles(self, cells: Iterable[Cell]) -> int:
        """Cells that become obstacles (input -E). Returns how many changed.

        Raises :class:`PlanningError` if the vehicle's own cell is among them: the caller must
        move the vehicle out (or shrink the obstacle) first.
        """
        changed = 0
        for x, y in cells:
            if not (0 <= x < self.shape[1] and 0 <= y < self.shape[0]):
                continue
            if (x, y) == self.position:
                raise PlanningError(
                    f"cell ({x}, {y}) is the vehicle's own cell; it cannot become an obstacle "
                    "while the vehicle is in it"
                )
            if self.state[y, x] != OBSTACLE:
                self.state[y, x] = OBSTACLE
                changed += 1
        if changed:
            self._map_changed()
        return changed

    def remove_obstacles(self, cells: Iterable[Cell]) -> int:
        """Obstacle cells that become free again, and uncovered (input +E). Returns how many."""
        changed = 0
        for x, y in cells:
            if 0 <= x < self.shape[1] and 0 <= y < self.shape[0] and self.state[y, x] == OBSTACLE:
                self.state[y, x] = UNCOVERED
                changed += 1
        if changed:
            self._map_changed()
        return changed

    def _map_changed(self) -> None:
        self._refresh_reachability()
        self._escape = None if self._escape is None else {**self._escape, "path": None}
        self._on_map_changed()

    def _on_map_changed(self) -> None:
        """Hook for subclasses (e.g. refresh the external input of the network)."""

    # -- stepping ----------------------------------------------------------------------------

    def step(self) -> Move | None:
        """Make one move; None once every reachable cell is covered."""
        t0 = time.perf_counter()
        try:
            if self.done:
                return None
            cell, kind = self._choose()
            return self._apply(cell, kind)
        finally:
            self._elapsed += time.perf_counter() - t0

    def run(self, *, max_steps: int | None = None, progress: Callable[[int, int], None] | None = None,
            snapshot_step: int | None = None) -> PlanResult:
        """Step until done (or ``max_steps`` moves). ``progress(covered, reachable)`` is called
        now and then. ``snapshot_step``: keep the landscape as it was after that many moves."""
        limit = max_steps if max_steps is not None else 20 * self.state.size + 10
        snap = None
        if snapshot_step == 0:
            snap = (0, self.activity_copy())
        n = 0
        while n < limit:
            if self.step() is None:
                break
            n += 1
            if snapshot_step is not None and len(self.kinds) == snapshot_step:
                snap = (snapshot_step, self.activity_copy())
            if progress is not None and n % 1000 == 0:
                progress(int(np.count_nonzero(self.state == COVERED)), int(np.count_nonzero(self._reachable)))
        else:
            if max_steps is None and not self.done:  # (as the fast planner: max_steps is a bound)
                raise PlanningError(f"planner stopped after {limit} moves without finishing coverage")
        if progress is not None:  # the last word: where the plan ended
            progress(int(np.count_nonzero(self.state == COVERED)), int(np.count_nonzero(self._reachable)))
        return self.result(snapshot=snap)

    def _apply(self, cell: Cell, kind: str) -> Move:
        x, y = cell
        st = self.state[y, x]
        if st == OBSTACLE:  # never: every candidate is an allowed move
            raise PlanningError(f"internal error: move into obstacle cell {cell}")
        overlap = st == COVERED
        if st == UNCOVERED:
            self._uncovered -= 1
        px, py = self.position
        self.heading = (x - px, y - py)
        if x == px and y != py:
            self.lane = y - py
        self.position = cell
        self.state[y, x] = COVERED
        self.path.append(cell)
        self.kinds.append(kind)
        self.overlaps.append(bool(overlap))
        if self._escape is not None:
            self._escape["steps"] += 1
            self._escape["overlap"] += int(overlap)
        self._after_move(cell)
        if self._escape is not None and not overlap:
            # the escape reached the frontier itself: a diagonal step into an uncovered cell that
            # no lane move reaches (sweep "lanes"; with all 8 moves the escape ends beside it)
            self._close_escape()
        return Move(cell, kind, bool(overlap))

    def _after_move(self, cell: Cell) -> None:
        """Hook for subclasses: update the network after the vehicle moved into ``cell``."""

    def _extension_kind(self, pos: Cell, cell: Cell) -> str:
        """"extension" into and up an extension (the route may pull these legs taut: the way
        back sweeps the cells), "template" back down over it."""
        return "template" if self.ret or (cell[0] == pos[0] and not self.climb) else "extension"

    def _extension_move(self, pos: Cell, passable: np.ndarray, *, start: bool) -> Cell | None:
        """The "lanes" sweep's extension template (:data:`EXTENSION_CELLS`), or None: the next
        move up or back down an extension, or (``start``) the move into one."""
        x, y = pos
        h, w = self.state.shape
        st = self.state
        if self.ret:
            d = self.ret
            if move_allowed(passable, pos, (0, d)):
                if st[y + d, x] == UNCOVERED:
                    self.ret = 0
                return (x, y + d)
            self.ret = 0
        if self.climb:
            d = self.climb
            if move_allowed(passable, pos, (0, d)) and st[y + d, x] == UNCOVERED:
                return (x, y + d)
            self.climb = 0
            yy = y - d  # back over the extension to the lane's first uncovered cell
            while 0 <= yy < h and st[yy, x] == COVERED:
                yy -= d
            if 0 <= yy < h and st[yy, x] == UNCOVERED and abs(yy - y) <= EXTENSION_CELLS + 1:
                self.ret = -d
                return self._extension_move(pos, passable, start=False)
        hx, hy = self.heading
        if not start or hx != 0 or hy == 0:
            return None
        ahead = (x, y + hy)
        if not (self.is_blocked(ahead) or st[ahead[1], ahead[0]] == COVERED):
            return None
        r = (x + self.advance, y)
        if not (move_allowed(passable, pos, (self.advance, 0)) and st[r[1], r[0]] == UNCOVERED):
            return None
        n, cy = 0, r[1] + hy  # the next lane's uncovered cells beyond this lane's end
        while 0 <= cy < h and st[cy, r[0]] == UNCOVERED and n <= EXTENSION_CELLS:
            n += 1
            cy += hy
        if not 0 < n <= EXTENSION_CELLS:
            return None
        self.climb = hy
        self._pending = None
        return r

    def _choose(self) -> tuple[Cell, str]:
        pos = self.position
        passable = self.passable
        extension = self.sweep == "lanes" and self.use_templates
        if extension and self._escape is None:
            ext = self._extension_move(pos, passable, start=False)
            if ext is not None:
                return ext, self._extension_kind(pos, ext)
        cands = allowed_neighbours(passable, pos)
        uncovered = [(k, c) for k, c in cands
                     if k in self._sweep_k and self.state[c[1], c[0]] == UNCOVERED]
        if uncovered:
            if self._escape is not None:  # an escape that reached the frontier by a rule move
                self._close_escape()
            if extension:
                ext = self._extension_move(pos, passable, start=True)
                if ext is not None:
                    return ext, self._extension_kind(pos, ext)
            if self.use_templates:
                t = self._template_move(pos, passable)
                if t is not None:
                    return t, "template"
            self._pending = None
            return self._rule_move(pos, uncovered), "rule"
        self._pending = None
        if self._escape is None:
            self._escape = {"cell": pos, "step": len(self.kinds), "kind": "landscape", "steps": 0,
                            "overlap": 0, "start_index": len(self.path) - 1, "visited": {pos},
                            "path": None}
        return self._deadlock_move(pos, cands)

    def _template_move(self, pos: Cell, passable: np.ndarray) -> Cell | None:
        pend, self._pending = self._pending, None
        if pend is not None:
            d = (pend[0] - pos[0], pend[1] - pos[1])
            if max(abs(d[0]), abs(d[1])) == 1 and NEIGHBOURS.index(d) in self._sweep_k \
                    and move_allowed(passable, pos, d) \
                    and self.state[pend[1], pend[0]] == UNCOVERED:
                return pend

        def uncovered_target(m):
            if NEIGHBOURS.index(m) not in self._sweep_k or not move_allowed(passable, pos, m):
                return False
            return self.state[pos[1] + m[1], pos[0] + m[0]] == UNCOVERED

        lane_end = self._lane_end if self.sweep == "lanes" else None
        hit = templates.match(pos, self.heading, self.advance, self.is_blocked, uncovered_target,
                              lane_end=lane_end)
        if hit is None:
            return None
        _, move, follow = hit
        self._pending = follow
        return (pos[0] + move[0], pos[1] + move[1])

    def _lane_end(self, c: Cell) -> bool:
        """The "lanes" sweep ends a lane (templates a, b) at an obstacle, the edge or covered water."""
        return self.is_blocked(c) or self.state[c[1], c[0]] == COVERED

    def _rule_move(self, pos: Cell, cands) -> Cell:
        """Eq. 5 over the allowed uncovered neighbours.

        The paper takes the argmax over all free neighbours; at its parameters an uncovered one
        always wins (activity 1 + c y >= 1 > beta sum(W) + c, see GBNNParams.choice_is_local), so
        restricting to them changes nothing there, and for parameters where it would (c large)
        it keeps the planner from circling over covered cells: the landscape is consulted at
        deadlocks, where no uncovered neighbour exists.
        """
        act = self.activity_at
        best = rule.choose(
            ((k, NEIGHBOURS[k], act(c)) for k, c in cands),
            self.heading, self.c, (self.advance, 0),
            lane=self.lane if self.sweep == "lanes" else None,
        )
        k = best[0]
        return (pos[0] + NEIGHBOURS[k][0], pos[1] + NEIGHBOURS[k][1])

    def _close_escape(self) -> None:
        esc, self._escape = self._escape, None
        seg = np.array(self.path[esc["start_index"]:], dtype=np.int64)
        # turns on the escape leg, counting the turn into it from the lane it left
        first = max(esc["start_index"] - 1, 0)
        seg_turns = np.array(self.path[first:], dtype=np.int64)
        self.deadlocks.append(Deadlock(
            cell=esc["cell"], step=esc["step"], kind=esc["kind"], steps=esc["steps"],
            overlap_steps=esc["overlap"], turns=count_turns(seg_turns) if len(seg) > 1 else 0,
        ))

    # -- subclass interface ------------------------------------------------------------------

    c: float = 0.5

    def activity_at(self, cell: Cell) -> float:
        raise NotImplementedError

    def activity_copy(self) -> np.ndarray | None:
        return None

    def _deadlock_move(self, pos: Cell, cands) -> tuple[Cell, str]:
        raise NotImplementedError

    def params_dict(self) -> dict:
        return {}

    def result(self, *, snapshot=None) -> PlanResult:
        """The plan so far as a :class:`PlanResult`."""
        free = self.state != OBSTACLE
        covered = self.state == COVERED
        reachable = (self._reachable | covered) & free
        step, act = snapshot if snapshot is not None else (len(self.kinds), self.activity_copy())
        return PlanResult(
            path=np.array(self.path, dtype=np.int64).reshape(-1, 2),
            kinds=tuple(self.kinds), overlaps=tuple(self.overlaps),
            free=free, covered=covered, reachable=reachable,
            deadlocks=tuple(self.deadlocks), activity=act, activity_step=step,
            planning_seconds=self._elapsed, params=self.params_dict(), algorithm=self.algorithm,
        )
