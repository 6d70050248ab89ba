"""Timed tracks and the separation check: exact closest approach, presence, launch delays, the
duration model's error (model_clearance) and the service's launch delays (hold_delay, until)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import PlanningError
from gbnn_mission.fleet.separation import (
    CROSS_TRACK_M,
    TimedTrack,
    closest_approach,
    delay_steps,
    fleet_closest,
    hold_delay,
    holding_delays,
    items_track,
    model_clearance,
    resting_track,
    separate,
    until,
)
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.mission.duration import (
    PAIR_TRACK_ERROR_M,
    descent_time_s,
    estimate_duration_s,
)
from gbnn_mission.mission.items import MissionItem

#: the separation of the launch-delay tests (m)
SEP = 5.0


def line(a, b, t1, *, waits=True, stays=False):
    return TimedTrack(np.array([a, b], float), np.array([0.0, t1]), stays=stays, waits=waits)


def track(points, times, stays=True):
    return TimedTrack(np.asarray(points, float), np.asarray(times, float), stays)


def sampled_min(a, b, da, db, dt=0.01):
    """The closest approach by brute force: both tracks sampled every ``dt`` seconds."""
    lo = max(da, db)
    hi = min(da + a.duration_s if not a.stays else math.inf, db + b.duration_s if not b.stays else math.inf)
    hi = min(hi, max(da + a.duration_s, db + b.duration_s))
    t = np.append(np.arange(lo, hi, dt), hi)
    return float(np.min(np.hypot(*(a.at(t, da) - b.at(t, db)).T)))


def test_crossing_at_the_same_time_is_zero_and_a_delay_opens_it():
    a = track([(0, 0), (20, 0)], [0, 20])        # east along y = 0 at 1 m/s
    b = track([(10, -10), (10, 10)], [0, 20])    # north along x = 10: both at (10, 0) at t = 10
    d, t = closest_approach(a, b)
    assert d == pytest.approx(0, abs=1e-9) and t == pytest.approx(10)
    d5, _ = closest_approach(a, b, delay_b=5.0)  # b reaches the crossing at 15 s, a is at (15, 0) ... by then
    assert d5 == pytest.approx(sampled_min(a, b, 0, 5.0), abs=1e-3)
    assert d5 == pytest.approx(5 / math.sqrt(2), rel=1e-6)   # relative motion (1, -1) from (-5, 5)... min 5/sqrt 2


def test_parallel_tracks_keep_their_offset():
    a = track([(0, 0), (50, 0)], [0, 50])
    b = track([(0, 6), (50, 6)], [0, 50])
    assert closest_approach(a, b)[0] == pytest.approx(6)


def test_a_vehicle_on_the_dock_is_not_counted_and_a_surfaced_one_neither():
    a = track([(0, 0), (30, 0)], [0, 30], stays=False)   # surfaces at (30, 0) at 30 s
    b = track([(0, 0), (30, 0)], [0, 30], stays=False)
    # b launches from the same point 10 s later: 10 m behind all the way; a is gone when b arrives
    assert closest_approach(a, b, delay_b=10)[0] == pytest.approx(10)
    # a loitering vehicle stays at its last point: b arriving there meets it
    a_holds = track([(0, 0), (30, 0)], [0, 30], stays=True)
    b_holds = track([(0, 0), (30, 0)], [0, 30], stays=True)
    assert closest_approach(a_holds, b_holds, delay_b=10)[0] == pytest.approx(0, abs=1e-9)


def test_a_vehicle_holding_for_its_launch_in_the_water_is_counted():
    # a re-division: b holds at (5, 0) while a sails past it; delaying b does not help
    a = TimedTrack.from_points([(0, 0), (30, 0)], stays=False)
    b_dock = TimedTrack.from_points([(5, 0), (5, 40)], stays=False)
    b_holds = TimedTrack.from_points([(5, 0), (5, 40)], stays=False, waits=True)
    late = a.duration_s + 1
    assert closest_approach(a, b_dock, delay_b=late)[0] == math.inf     # out of the water till then
    assert closest_approach(a, b_holds, delay_b=late)[0] == pytest.approx(0, abs=1e-9)


def test_timed_track_ends_at_the_duration_models_estimate():
    pts = np.array([(0, 0), (0, 30), (4, 30), (4, 0), (8, 0), (8, 30)], float)
    t = TimedTrack.from_points(pts, speed_m_s=0.8, depth_m=3)
    assert t.duration_s == pytest.approx(estimate_duration_s(pts, speed_m_s=0.8, depth_m=3))
    assert np.all(np.diff(t.times) > 0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=2, max_size=6),
       st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=2, max_size=6),
       st.floats(0, 20), st.booleans())
def test_closest_approach_is_the_sampled_minimum(pa, pb, delay, stays):
    a = TimedTrack.from_points(pa, stays=stays)
    b = TimedTrack.from_points(pb, stays=stays)
    d, _ = closest_approach(a, b, delay_b=delay)
    if not math.isfinite(d):
        assert not stays and delay > a.duration_s    # never in the water together
        return
    s = sampled_min(a, b, 0.0, delay, dt=0.02)
    assert d <= s + 1e-6            # exact: never above a sampled distance
    assert d >= s - 0.03            # and the sampled minimum is within a step of it (speed <= ~1 m/s)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=2, max_size=5),
       st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=1, max_size=5),
       st.floats(-10, 20))
def test_model_clearance_is_the_closest_approach_over_every_timing_within_the_models_error(pa, pb, delay):
    # the pair's timing error as a shift of one's clock against the other's, up to the time the
    # measured error takes to sail: brute force over finely sampled shifts and times
    a, b = TimedTrack.from_points(pa), TimedTrack.from_points(pb)
    slack, d, _, need = model_clearance(a, b, 5.0, delay_b=delay)
    shift = PAIR_TRACK_ERROR_M
    worst = min(sampled_min(a, b, 0.0, delay + r, dt=0.05) for r in np.linspace(-shift, shift, 165))
    step = 2 * shift / math.ceil(2 * shift)
    assert worst - 0.06 <= d <= worst + 0.06 + 0.5 * step      # a step of the shifts misses at most that
    assert need == pytest.approx(5.0 + 2 * CROSS_TRACK_M + 0.5 * step)
    assert slack == pytest.approx(d - need)


def test_a_lane_past_a_vehicle_at_rest_for_good_needs_no_timing_margin_but_a_crossing_does():
    lane = TimedTrack.from_points([(-30, 0), (30, 0)])
    still = TimedTrack.from_points([(0, 8)])
    assert model_clearance(lane, still, 5.0)[0] > 0            # 8 m off its polyline, whenever it passes
    assert model_clearance(lane, still, 7.0)[0] < 0            # not with 7 m and the sideways errors
    cross = TimedTrack.from_points([(0, -30), (0, 30)], stays=False)
    t_lane, t_cross = (float(np.interp(0.0, tr.points[:, k], tr.times)) for tr, k in ((lane, 0), (cross, 1)))
    behind = t_lane - t_cross + 8.0                            # the crossing comes 8 s after the lane
    assert closest_approach(lane, cross, delay_b=behind)[0] > 5.0
    assert model_clearance(lane, cross, 5.0, delay_b=behind)[0] < 0   # within the model's error
    assert model_clearance(lane, cross, 5.0, delay_b=behind + 20.0)[0] > 0


def test_separate_delays_the_second_launch_until_the_first_is_clear():
    a = TimedTrack.from_points([(0, 0), (0, 100)])
    b = TimedTrack.from_points([(0, 0), (100, 0)])
    delays, c = separate([a, b], 8.0)
    assert delays[0] == 0 and delays[1] > 0
    assert c.distance_m >= 8.0
    assert closest_approach(a, b, delay_b=delays[1])[0] >= 8.0
    # the delay found is the shortest step that works
    earlier = [d for d in delay_steps(8.0, 1.0, 600) if d < delays[1]]
    assert all(closest_approach(a, b, delay_b=d)[0] < 8.0 for d in earlier)


def test_separate_refuses_tracks_that_cannot_be_kept_apart():
    # both hold for ever at the same last point: no delay separates them
    a = TimedTrack.from_points([(0, 0), (50, 0)], stays=True)
    b = TimedTrack.from_points([(50, 50), (50, 0)], stays=True)
    with pytest.raises(PlanningError, match=r"--separation.*fewer --vehicles"):
        separate([a, b], 8.0, max_delay_s=300)


def test_fleet_closest_names_the_pair():
    far = TimedTrack.from_points([(0, 0), (0, 10)])
    near1 = TimedTrack.from_points([(100, 0), (100, 10)])
    near2 = TimedTrack.from_points([(103, 0), (103, 10)])
    c = fleet_closest([far, near1, near2], [0, 0, 0])
    assert c.pair == (1, 2) and c.distance_m == pytest.approx(3)


# -- hold_delay (the service's launch delays) on constructed tracks -------------------------------------------------------

def test_a_track_that_crosses_another_at_the_same_time_gets_the_shortest_delay_that_clears_it():
    mine = line((0, -20), (0, 20), 20.0)        # north through (0, 0) at t = 10 s
    other = line((-20, 0), (20, 0), 20.0)       # east through (0, 0) at t = 10 s
    assert closest_approach(mine, other)[0] < 1.0
    d, c = hold_delay(mine, [(other, 0.0)], SEP)
    assert d is not None and d > 0
    assert closest_approach(mine, other, delay_a=d)[0] >= SEP
    assert c[1] >= SEP
    # the shortest: one delay step (1 s here) less is not enough
    assert closest_approach(mine, other, delay_a=d - 1.0)[0] < SEP


def test_a_track_that_crosses_another_at_another_time_or_far_away_gets_no_delay():
    mine = line((0, -20), (0, 20), 20.0)
    later = line((-20, 0), (20, 0), 20.0)
    assert hold_delay(mine, [(later, 30.0)], SEP)[0] == 0.0          # the other passes 30 s later
    far = line((-20, 50), (20, 50), 20.0)
    assert hold_delay(mine, [(far, 0.0)], SEP)[0] == 0.0
    assert hold_delay(mine, [], SEP) == (0.0, None)


def test_a_vehicle_at_rest_on_the_track_blocks_it_for_any_delay():
    mine = line((0, -20), (0, 20), 20.0)
    parked = TimedTrack(np.array([[0.0, 5.0]]), np.zeros(1), stays=True, waits=True)
    d, c = hold_delay(mine, [(parked, 0.0)], SEP, max_delay_s=120.0)
    assert d is None
    assert c[0] == 0 and c[1] < SEP


# -- the service's check, on vehicles set by hand --------------------------------------------


def test_a_silent_vehicle_is_kept_clear_of_only_until_its_failsafe_has_stopped_it():
    # its track as far as it can sail before its GCS failsafe (no HEARTBEAT of ours reaches it)
    # and its rise: after that a share crossing where it was is not held for it for ever
    still = TimedTrack(np.array([[0.0, 0.0]]), np.zeros(1), stays=True, waits=True)
    lane = TimedTrack(np.array([[-10.0, 0.0], [90.0, 0.0]]), np.array([0.0, 100.0]), stays=False)
    assert hold_delay(lane, [(still, 0.0)], 5.0)[0] is None, "at rest for ever: no delay clears it"
    d, _ = hold_delay(lane, [(until(still, 20.0), 0.0)], 5.0)
    assert d is not None and 15.0 <= d <= 60.0, d  # it reaches the point 10 s in: after the 20 s
    assert hold_delay(lane, [(until(still, 4.0), 0.0)], 5.0)[0] == 0.0, "gone before it gets there"
    cut = until(TimedTrack(np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([0.0, 100.0]), stays=True), 30.0)
    assert cut.duration_s == 30.0 and not cut.stays and np.allclose(cut.points[-1], [30.0, 0.0])


class _Metres:
    """lonlat_to_metres of a plane where a degree is a metre (lon east, lat north)."""

    def lonlat_to_metres(self, lon, lat):
        return np.asarray(lon, float), np.asarray(lat, float)


def test_items_track_times_a_mission_as_divide_times_its_plans():
    items = [MissionItem.waypoint(k + 1, lat, lon, -3.0) for k, (lat, lon) in enumerate([(0, 10), (0, 10), (20, 10)])]
    opts = MissionOptions(depth=3.0, speed=1.0, end="loiter")
    tr = items_track(_Metres(), opts, (0.0, 0.0), items, surfaced=True, waits=False)
    # the repeated waypoint is dropped; the first leg takes the descent at least
    assert tr.points.tolist() == [[0.0, 0.0], [10.0, 0.0], [10.0, 20.0]] and tr.stays and not tr.waits
    assert tr.times.tolist() == TimedTrack.from_points(tr.points, speed_m_s=1.0, depth_m=3.0).times.tolist()
    # at depth no descent; with a surface end it rises at its last point, gone after that
    deep = items_track(_Metres(), MissionOptions(depth=3.0, speed=1.0, end="surface"), (0.0, 0.0), items,
                       surfaced=False, waits=True)
    assert not deep.stays and deep.waits and deep.points[-1].tolist() == deep.points[-2].tolist()
    assert math.isclose(deep.times[-1] - deep.times[-2], descent_time_s(3.0))
    assert math.isclose(deep.times[-2], TimedTrack.from_points(tr.points, speed_m_s=1.0).duration_s)
    rest = resting_track(_Metres(), (2.0, 5.0))
    assert rest.points.tolist() == [[5.0, 2.0]] and rest.stays and rest.waits and rest.duration_s == 0.0


def test_holding_delays_keep_the_vehicles_holding_in_the_water_apart():
    # a holds at (0, 0) and sails east through (10, 0) at t = 10; b holds at (10, -10) and sails
    # north through it at the same time: the later in order is delayed until it is clear
    a = line((0.0, 0.0), (20.0, 0.0), 20.0, waits=False)
    b = line((10.0, -10.0), (10.0, 10.0), 20.0, waits=False)
    delays, changes = holding_delays([a, b], [0.0, 0.0], SEP)
    (k, before, d, other, _), = changes
    assert before == 0.0 and d > 0 and other == 1 - k and delays[k] == d and delays[other] == 0.0
    tracks = [replace(a, waits=True), replace(b, waits=True)]
    assert closest_approach(tracks[k], tracks[other], delay_a=d)[0] >= SEP - 1e-6
    # apart already: nothing changes
    assert holding_delays([a, line((0.0, 50.0), (20.0, 50.0), 20.0)], [0.0, 3.0], SEP) == ([0.0, 3.0], [])
