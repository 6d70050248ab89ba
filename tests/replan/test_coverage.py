import numpy as np

from gbnn_mission.replan.coverage import CoverageTracker


def test_lane_through_centres_covers_its_cells_only():
    t = CoverageTracker((5, 5))
    t.add(0.5, 0.5)
    t.add(0.5, 4.5)
    assert t.covered[:, 0].all() and t.covered.sum() == 5


def test_diagonal_leg_does_not_claim_the_side_cells():
    t = CoverageTracker((3, 3))
    t.add(0.5, 0.5)
    t.add(1.5, 1.5)
    assert t.covered[0, 0] and t.covered[1, 1] and not t.covered[0, 1] and not t.covered[1, 0]


def test_off_centre_pass_still_counts_within_reach():
    t = CoverageTracker((3, 3))
    t.add(0.9, 0.0)
    t.add(0.9, 2.9)
    assert t.covered[:, 0].all()  # 0.4 cell from the centres
    t2 = CoverageTracker((3, 3))
    t2.add(1.0, 0.0)
    t2.add(1.0, 2.9)
    assert not t2.covered.any()  # 0.5 cell from every centre: on the border, not over a cell


def test_break_and_outside_points():
    t = CoverageTracker((4, 4))
    t.add(0.5, 0.5)
    t.break_track()
    t.add(3.5, 3.5)
    assert t.covered.sum() == 2  # no line across the gap
    t.break_track()
    assert t.add(-10, -10) == 0 and t.add(-10, 50) == 0  # a leg wholly off the grid


def test_resume_from_mask():
    m = np.zeros((2, 2), bool)
    m[0, 0] = True
    t = CoverageTracker((2, 2), m)
    assert t.covered[0, 0] and not t.changed


def test_fixes_across_a_telemetry_gap_are_not_joined():
    # a lost link: the last fix before it and the first after it, 10 cells apart and 6 s of the
    # vehicle's clock; the chord between them is no track (before, it was marked swept)
    t = CoverageTracker((3, 20))
    t.add(0.5, 1.5, 10.0)
    t.add(1.5, 1.5, 10.33)
    assert t.covered[1, :2].all()
    t.add(12.5, 1.5, 16.33)
    assert not t.covered[1, 2:12].any() and t.covered[1, 12]
    t.add(13.5, 1.5, 16.66)  # joined again after it
    assert t.covered[1, 12:14].all()
    t.add(15.5, 1.5, 3.0)  # the vehicle's clock went back (it restarted): not joined either
    assert not t.covered[1, 14]


def test_reachable_cells_from_the_vehicles_cells_and_the_covered():
    from gbnn_mission.replan.coverage import reachable_cells
    free = np.ones((4, 7), bool)
    free[:, 3] = False  # a wall: the right side is out of reach from the left
    covered = np.zeros_like(free)
    covered[0, 5] = True
    got = reachable_cells(free, [(0, 0)], covered)
    assert got[:, :3].all() and not got[:, 3].any() and got[0, 5] and got[:, 4:].sum() == 1
    assert (reachable_cells(free, [(0, 0), (6, 3)], covered) == free).all()
    # a vehicle off the free cells (at its dock, inside a clearance), or none: every free cell
    assert (reachable_cells(free, [(0, 0), (3, 1)], covered) == free).all()
    assert (reachable_cells(free, [(0, 0), (-1, 2)], covered) == free).all()
    assert (reachable_cells(free, [], covered) == free).all()
    # a vehicle in a cell that is not free reaches what the free cells next to it reach: beside a
    # wall two cells thick, the near side only; with no free cell next to it, every free cell
    free[:, 4] = False
    covered[:] = False
    got = reachable_cells(free, [(3, 1)], covered)
    assert got[:, :3].all() and not got[:, 3:].any()
    free[:, 1:6] = False
    assert (reachable_cells(free, [(3, 1)], covered) == free).all()


def test_a_track_coverage_is_not_joined_across_a_break_or_a_gap():
    from gbnn_mission.geo.gridding import grid_survey
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.replan.coverage import TrackCoverage
    from tests.conftest import EXAMPLES
    grid = grid_survey(Survey.from_file(EXAMPLES / "harbour.survey.geojson"), cell_size=5)
    ys, xs = np.nonzero(grid.navigable)
    row = ys == ys[len(ys) // 2]
    lane = np.column_stack([xs[row], ys[row]])[:8]
    assert (np.diff(lane[:, 0]) == 1).all()
    a, b = grid.cell_to_lonlat(lane[[0, -1]])
    c = TrackCoverage(grid)
    c.follow([(*a, True, 0.0), (*b, True, 1.0)])  # a lane sailed in a second: every cell of it
    assert c.tracker.covered[lane[:, 1], lane[:, 0]].all() and c.swept.swept.length > 0
    for fixes in ([(*a, True, 0.0), (*b, True, 10.0)],  # a telemetry gap
                  [(*a, True, 0.0), (*b, False, 0.5), (*b, True, 1.0)]):  # not sailed between
        c = TrackCoverage(grid)
        c.follow(fixes)
        assert c.tracker.covered.sum() == 2 and c.swept.swept.area < 2 * grid.cell_size ** 2


def test_coverage_counts_of_the_reachable_cells():
    from gbnn_mission.replan.coverage import coverage_counts
    free = np.ones((2, 5), bool)
    reach = free.copy()
    reach[:, 4] = False
    covered = np.zeros_like(free)
    covered[0, :] = True  # one covered cell is out of reach: not counted
    got = coverage_counts(None, free, covered, reach)
    assert got == {"covered_cells": 4, "navigable_cells": 10, "reachable_cells": 8, "coverage_rate": 0.5}
