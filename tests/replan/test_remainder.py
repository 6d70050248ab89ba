import numpy as np
import pytest
from shapely.geometry import LineString, Point, box

from gbnn_mission.replan.remainder import (
    NoClearLeg,
    _start,
    clear_entry,
    nearest_free,
    plan_remaining,
    snap_heading,
)
from tests.checkers import check_complete, check_moves


class _Grid:
    """cell_to_metres of a 1 m grid at the origin (what clear_entry needs)."""

    def cell_to_metres(self, cells):
        return np.asarray(cells, float) + 0.5


def test_plan_keeps_covered_cells_and_starts_at_the_vehicle():
    free = np.ones((6, 8), bool)
    covered = np.zeros_like(free)
    covered[:, :4] = True
    path, cell, blocked, remaining, unreachable, _ = plan_remaining(free, covered, 3.5, 2.5, heading=(0, 1))
    assert cell == (3, 2) and not blocked and remaining == 24 and unreachable == 0
    assert tuple(path[0]) == (3, 2)
    check_moves(path, free)
    visited = np.zeros_like(free)
    visited[path[:, 1], path[:, 0]] = True
    assert (visited | covered).all()
    assert visited[:, :4].sum() < 8  # it does not sail the covered half again


def test_blocked_vehicle_starts_at_the_nearest_clear_cell():
    free = np.ones((5, 5), bool)
    free[2, 2] = False
    path, cell, blocked, *_ = plan_remaining(free, np.zeros_like(free), 2.5, 2.5)
    assert blocked and cell != (2, 2) and max(abs(cell[0] - 2), abs(cell[1] - 2)) == 1
    check_complete(path, free)


def test_clear_entry_avoids_other_obstacles_on_the_first_leg():
    free = np.ones((10, 10), bool)
    free[:, 3] = False  # a wall of cells at x = 3
    wall = box(3, 0, 4, 10)
    here = (5.5, 5.5)
    free[5, 5] = False  # the vehicle's own cell is blocked by the obstacle it is inside
    inside = Point(here).buffer(0.8)
    cell = clear_entry(_Grid(), free, *here, wall.union(inside))
    leg = LineString([here, (cell[0] + 0.5, cell[1] + 0.5)])
    assert not wall.intersects(leg) and cell[0] >= 4
    assert nearest_free(free, 5.5, 5.5) in [(4, 5), (6, 5), (5, 4), (5, 6)]


def test_nothing_left_and_unreachable():
    free = np.ones((3, 6), bool)
    free[:, 3] = False
    covered = np.zeros_like(free)
    covered[:, :3] = True
    path, cell, blocked, remaining, unreachable, _ = plan_remaining(free, covered, 0.5, 0.5)
    assert remaining == 0 and unreachable == 6 and len(path) == 0


def test_snap_heading():
    assert snap_heading(0.0) == (1, 0) and snap_heading(np.pi / 2) == (0, 1)
    assert snap_heading(-np.pi / 4 + 0.1) == (1, -1) and snap_heading(None) is None


def test_a_vehicle_with_no_clear_first_leg_is_never_sent_across_a_hazard():
    # inside a ring of obstacles: every leg out crosses one; before, the nearest free cell was
    # taken anyway (an unchecked leg across the ring)
    free = np.ones((12, 12), bool)
    free[4:8, 4:8] = False  # the ring's cells and the vehicle's own
    ring = Point(6.0, 6.0).buffer(2.0).difference(Point(6.0, 6.0).buffer(1.2))
    inside = Point(6.0, 6.0).buffer(0.5)  # the clearance the vehicle is inside (ignored for its own leg)
    hazards = ring.union(inside)
    with pytest.raises(NoClearLeg, match="no clear first leg"):
        _start(free, 6.0, 6.0, lambda f: clear_entry(_Grid(), f, 6.0, 6.0, hazards))
    # with no hazard known the nearest free cell is still taken
    cell, blocked = _start(free, 6.0, 6.0, None)
    assert blocked and cell is not None
