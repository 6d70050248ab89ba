"""Reusable invariant checkers, shared by many tests.

Each raises AssertionError with a message naming the offending step or cell.
"""

from __future__ import annotations

import numpy as np

from gbnn_mission.grid.moves import reachable_mask


def check_moves(path, free: np.ndarray, *, allow_stay: bool = False) -> None:
    """Every move goes to an 8-neighbour (or stays, if allowed), never into an obstacle, and
    never cuts a corner (a diagonal needs both side cells free)."""
    p = np.asarray(path)
    h, w = free.shape
    for i in range(1, len(p)):
        (x0, y0), (x1, y1) = p[i - 1], p[i]
        dx, dy = int(x1 - x0), int(y1 - y0)
        if (dx, dy) == (0, 0):
            assert allow_stay, f"move {i}: stays in place at ({x1}, {y1})"
            continue
        assert max(abs(dx), abs(dy)) == 1, f"move {i}: ({x0},{y0})->({x1},{y1}) is not to a neighbour"
        assert 0 <= x1 < w and 0 <= y1 < h, f"move {i}: ({x1},{y1}) is off the map"
        assert free[y1, x1], f"move {i}: ({x1},{y1}) is an obstacle"
        if dx and dy:
            assert free[y0, x1] and free[y1, x0], (
                f"move {i}: ({x0},{y0})->({x1},{y1}) cuts the corner of an obstacle")


def check_complete(path, free: np.ndarray, start=None) -> None:
    """Every free cell reachable from the start is on the path."""
    p = np.asarray(path)
    start = tuple(p[0]) if start is None else start
    reach = reachable_mask(free, start)
    visited = np.zeros_like(free)
    visited[p[:, 1], p[:, 0]] = True
    missed = reach & ~visited
    ys, xs = np.nonzero(missed)
    assert not len(xs), f"{len(xs)} reachable cells not covered, e.g. ({xs[0]}, {ys[0]})"


def check_metrics(result) -> None:
    """The reported metrics agree with the path (static maps)."""
    m = result.metrics()
    p = np.asarray(result.path)
    assert m["total_steps"] == len(p) - 1
    seen = set()
    overlaps = 0
    for i, c in enumerate(map(tuple, p)):
        if c in seen and i > 0:
            overlaps += 1
        seen.add(c)
    assert m["overlap_steps"] == overlaps, (m["overlap_steps"], overlaps)
    assert m["covered_cells"] == len({tuple(c) for c in p} & set(zip(*np.nonzero(result.reachable.T))))
    assert m["total_steps"] >= m["reachable_cells"] - 1
    d = np.diff(p, axis=0)
    turns = int(np.count_nonzero(np.any(d[1:] != d[:-1], axis=1))) if len(d) > 1 else 0
    assert m["turns"] == turns
    assert m["deadlocks"] == m["escapes"]["landscape"] + m["escapes"]["geodesic"]
    rate = m["overlap_steps"] / m["total_steps"] if m["total_steps"] else 0.0
    assert abs(m["overlap_rate"] - rate) < 1e-12


def check_plan(result, free=None) -> None:
    """All grid-plan invariants at once."""
    free = result.free if free is None else free
    check_moves(result.path, free)
    check_complete(result.path, free)
    check_metrics(result)
    assert result.metrics()["coverage_rate"] == 1.0
