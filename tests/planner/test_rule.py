import math

import pytest

from gbnn_mission.planner.rule import choose, turn_angle, turn_term


def test_turn_angle_is_wrapped_into_0_pi():
    # heading 135 deg, move to -135 deg: the plain atan2 difference is 270 deg, the turn is 90 deg
    assert turn_angle((-1, 1), (-1, -1)) == pytest.approx(math.pi / 2)
    assert turn_angle((1, 0), (1, 0)) == 0.0
    assert turn_angle((1, 0), (-1, 0)) == pytest.approx(math.pi)
    assert turn_angle((-1, 0), (-1, -1)) == pytest.approx(math.pi / 4)
    for h in [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]:
        for m in [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]:
            assert 0.0 <= turn_angle(h, m) <= math.pi
            assert turn_angle(h, m) == pytest.approx(turn_angle(m, h))


def test_turn_term_eq6():
    assert turn_term((0, 1), (0, 1)) == 1.0
    assert turn_term((0, 1), (0, -1)) == pytest.approx(0.0)
    assert turn_term((0, 1), (1, 0)) == pytest.approx(0.5)


def test_eq5_prefers_activity_then_straight():
    # equal activities: straight on wins; a higher activity beats a better heading
    cands = [(5, (1, 0), 1.0), (3, (0, 1), 1.0)]
    assert choose(cands, (0, 1), 0.5, (1, 0))[0] == 3
    cands = [(5, (1, 0), 1.0), (3, (0, 1), 0.4)]
    assert choose(cands, (0, 1), 0.5, (1, 0))[0] == 5


def test_ties_are_broken_towards_the_sweep_advance_then_by_index():
    # heading up, left and right are both 90 deg turns with activity 1: right advances the sweep
    cands = [(1, (-1, 0), 1.0), (5, (1, 0), 1.0)]
    assert choose(cands, (0, 1), 0.5, (1, 0))[0] == 5
    assert choose(cands, (0, 1), 0.5, (-1, 0))[0] == 1
    # same advance: lowest paper index
    cands = [(7, (0, -1), 1.0), (3, (0, 1), 1.0)]
    assert choose(cands, (1, 0), 0.5, (1, 0))[0] == 3
    assert choose([], (1, 0), 0.5, (1, 0)) is None
