import numpy as np

from gbnn_mission.service.coverage import CoverageTracker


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
