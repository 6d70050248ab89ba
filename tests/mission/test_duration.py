"""The duration model against what the ArduSub SITL measured (gbnn_mission/mission/duration.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.mission.duration import descent_time_s, estimate_duration_s, leg_times_s

#: (points after a run-up leg, speed, measured seconds of the last leg) from the SITL, vehicle clock
MEASURED_LEGS = [
    ([(0, 0), (0, 30)], 1.0, 37.96),                         # 30 m from rest, straight on
    ([(0, 0), (0, 100)], 1.0, 107.56),                       # 100 m
    ([(0, 0), (0, 30), (4, 30)], 1.0, 7.33),                  # 4 m cross leg after 90 degrees
    ([(0, 0), (0, 30), (4, 30), (4, 0)], 1.0, 41.29),         # 30 m lane after 90 degrees
    ([(0, 30), (0, 15), (0, 0)], 1.0, 18.98),                # 15 m straight on through a waypoint
    ([(0, 0), (0, 30), (4, 30), (4, 0)], 2.0, 27.30),         # at 2 m/s
    ([(0, 0), (0, 30), (4, 30), (4, 0)], 0.5, 68.60),         # at 0.5 m/s
    ([(0, 0), (10, 10), (20, 10), (10, 20), (10, 0)], 1.0, 30.97),  # 20 m after 135 degrees
]


@pytest.mark.parametrize("points, speed, measured", MEASURED_LEGS)
def test_legs_as_measured_on_the_sitl(points, speed, measured):
    got = leg_times_s(np.array(points, float), speed_m_s=speed)[-1]
    assert got == pytest.approx(measured, rel=0.10)


def test_a_whole_measured_mission_within_5_percent():
    # home + 9 waypoints at 3 m, 30 m lanes, 4 m cross legs, a straight pass-through: 192.5 s
    track = [(0, 0), (0, 0), (0, 30), (4, 30), (4, 0), (8, 0), (8, 30), (12, 30), (12, 15), (12, 0)]
    assert estimate_duration_s(track, depth_m=3.0) == pytest.approx(192.5, rel=0.05)


def test_every_waypoint_costs_time_even_straight_on():
    one = estimate_duration_s([(0, 0), (0, 30)])
    two = estimate_duration_s([(0, 0), (0, 15), (0, 30)])
    assert two > one + 2.0  # ArduSub stops at the middle waypoint


def test_sharper_turns_cost_more():
    times = [leg_times_s([(0, -20), (0, 0), (20 * math.sin(math.radians(a)), 20 * math.cos(math.radians(a)))])[-1]
             for a in (0, 45, 90, 135)]
    assert times == sorted(times) and times[-1] > times[0] + 5


def test_descent_runs_alongside_the_first_leg():
    assert estimate_duration_s([(0, 0), (0, 0)], depth_m=3.0) == pytest.approx(descent_time_s(3.0))
    assert descent_time_s(3.0) == pytest.approx(5.65, abs=0.5) and descent_time_s(10.0) == pytest.approx(11.0, abs=0.5)
    long_first = [(0, 0), (0, 50), (4, 50)]
    assert estimate_duration_s(long_first, depth_m=3.0) == pytest.approx(estimate_duration_s(long_first))
    assert estimate_duration_s([(0, 0), (0, 1)], depth_m=10.0) == pytest.approx(descent_time_s(10.0))


def test_zero_length_legs_and_short_tracks():
    assert estimate_duration_s(np.zeros((0, 2))) == 0.0
    assert estimate_duration_s([(5, 5)], depth_m=2.0) == pytest.approx(descent_time_s(2.0))
    assert estimate_duration_s([(0, 0), (0, 10), (0, 10)]) == pytest.approx(estimate_duration_s([(0, 0), (0, 10)]))


@pytest.mark.parametrize("speed", [0.0, -1.0, math.nan, math.inf])
def test_bad_speed_refused(speed):
    with pytest.raises(ValueError, match="speed_m_s"):
        estimate_duration_s([(0, 0), (0, 10)], speed_m_s=speed)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=2, max_size=40),
       st.floats(0.2, 3.0))
def test_never_faster_than_the_speed_allows(points, speed):
    p = np.array(points)
    legs = np.hypot(*np.diff(p, axis=0).T)
    length = float(legs[legs > 1e-9].sum())  # a leg of 1e-9 m or less is none (it takes no time)
    t = estimate_duration_s(p, speed_m_s=speed)
    assert math.isfinite(t) and t >= length / speed - 1e-9
