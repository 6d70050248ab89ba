"""bench/duration_fit.py's error figures on synthetic flights whose errors are known."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bench.duration_fit import (
    NAMES,
    Flown,
    figures,
    leg_errors,
    leg_times,
    load,
    mission_errors,
    model_legs,
    model_track,
    off_polyline,
    pair_errors,
    refit,
    report,
    today,
)
from gbnn_mission.mission.duration import leg_times_s

TRACKS = [
    ([(0, 0), (0, 30)], 1.0),
    ([(0, 0), (0, 30), (4, 30), (4, 0)], 2.0),
    ([(0, 0), (10, 10), (20, 10), (10, 20), (10, 0), (10, 0)], 0.5),
    ([(0, 0), (0, 100), (0, 50), (35, 85)], 1.5),
]


def flown_as(points, speed, legs_s, *, t_start=100.0, rate_hz=5.0, name="synthetic") -> Flown:
    """A mission flown at a constant rate along each leg, taking ``legs_s`` seconds for each."""
    p = np.asarray(points, float)
    times = t_start + np.r_[0.0, np.cumsum(legs_s)]
    t = np.arange(t_start, times[-1] + 1e-9, 1.0 / rate_hz)
    track = np.column_stack([t, np.interp(t, times, p[:, 0]), np.interp(t, times, p[:, 1])])
    return Flown(name, p, speed, 0.0, t_start, times[1:], track)


@pytest.mark.parametrize("points, speed", TRACKS)
def test_the_fit_times_legs_as_the_duration_model_does_with_its_constants(points, speed):
    assert leg_times(np.array(points, float), speed, today()) == pytest.approx(
        leg_times_s(np.array(points, float), speed_m_s=speed))


@pytest.mark.parametrize("points, speed", TRACKS)
def test_a_flight_exactly_as_the_model_times_it_has_no_error(points, speed):
    f = flown_as(points, speed, model_legs(flown_as(points, speed, np.ones(len(points) - 1)), today()))
    figs = report([f], today())
    assert figs["leg duration error (s)"] == pytest.approx((0, 0, 0), abs=1e-9)
    assert figures(mission_errors(f, today()))[2] == pytest.approx(0, abs=1e-6)
    assert figures(leg_errors(f, today()))[2] == pytest.approx(0, abs=1e-6)


def test_a_leg_flown_late_is_off_by_what_it_has_not_yet_sailed_when_the_model_has_arrived():
    length, late = 30.0, 4.0
    f0 = flown_as([(0, 0), (0, length)], 1.0, [1.0])
    model_s = float(model_legs(f0, today())[0])
    f = flown_as([(0, 0), (0, length)], 1.0, [model_s + late], rate_hz=1000.0)
    assert report([f], today())["leg duration error (s)"] == pytest.approx((late, late, late))
    err = mission_errors(f, today())
    # the model arrives at model_s; the flight is then length * model_s / (model_s + late) along
    assert err.max() == pytest.approx(length * late / (model_s + late), abs=0.01)
    assert err[0] == pytest.approx(0.0)


def test_along_a_mission_a_late_first_leg_carries_on_while_within_a_leg_it_does_not():
    pts = [(0, 0), (0, 30), (0, 60)]
    legs = model_legs(flown_as(pts, 1.0, [1.0, 1.0]), today())
    f = flown_as(pts, 1.0, [legs[0] + 5.0, legs[1]], rate_hz=50.0)
    along = mission_errors(f, today())
    # on the second leg, until the model has reached its end, the flight is still 5 s behind
    t = f.track[:, 0]
    second = (t > f.reached[0]) & (t < f.t_start + legs[0] + legs[1])
    assert along[second].min() == pytest.approx(30 * 5.0 / legs[1], abs=0.05)
    within = leg_errors(f, today())
    assert within.max() == pytest.approx(30 * 5.0 / (legs[0] + 5.0), abs=0.05)


def test_off_polyline_measures_sideways_from_the_nearest_leg():
    f = Flown("x", np.array([(0, 0), (0, 30), (4, 30)], float), 1.0, 0.0, 0.0, np.array([30.0, 34.0]),
              np.array([[1, 1.0, 10.0], [2, 0.0, 31.5], [3, 2.0, 30.0], [4, -0.5, -0.5]]))
    assert off_polyline(f) == pytest.approx([1.0, 1.5, 0.0, math.hypot(0.5, 0.5)])


def test_refit_recovers_the_constants_the_legs_were_timed_with():
    true = {"LOSS_STRAIGHT_S": 7.0, "LOSS_PER_90_S": 4.0, "LOSS_LENGTH_M": 25.0, "LOSS_SPEED_POWER": 0.1,
            "PER_WAYPOINT_S": 1.2}
    shapes = [[(0, 0), (0, 30), (4, 30), (4, 0), (8, 0)], [(0, 0), (0, 100), (0, 50), (35, 85), (35, 80)],
              [(0, 0), (10, 10), (20, 10), (10, 20), (10, 0), (5, 5)]]
    missions = []
    for speed in (0.5, 1.0, 2.0):
        for pts in shapes:
            g = flown_as(pts, speed, np.ones(len(pts) - 1))
            missions.append(flown_as(pts, speed, model_legs(g, true), rate_hz=1.0))
    got = refit(missions, today())
    assert [got[n] for n in NAMES] == pytest.approx([true[n] for n in NAMES], rel=1e-3)
    assert report(missions, got)["leg duration error (s)"][2] < 1e-6


def test_the_data_file_round_trips_through_load(tmp_path):
    rec = {"name": "m", "speed_m_s": 1.0, "depth_m": 3.0, "from_surface": True, "start_ne": [0, 0],
           "waypoints_ne": [[0, 30], [4, 30]], "t_start_s": 10.0, "reached_s": [48.0, 55.5],
           "track": [[10.0, 0, 0, 0.0], [30.0, 0, 15, -3.0], [55.5, 4, 30, -3.0]]}
    missing = dict(rec, name="not finished", reached_s=[48.0, None])
    path = tmp_path / "legs.json"
    path.write_text(json.dumps({"missions": [rec, missing]}))
    [f] = load(path)
    assert f.name == "m" and f.climb_m == pytest.approx(3.0) and f.legs_s == pytest.approx([38.0, 7.5])
    assert f.track.shape == (3, 3) and model_track(f, today()).points.shape == (3, 2)


def test_a_pair_error_is_the_difference_of_two_missions_errors_never_one_missions_own():
    east, west = np.tile([1.0, 0.0], (50, 1)), np.tile([-1.0, 0.0], (30, 1))
    d = pair_errors([east, west], pairs=2000)
    assert len(d) > 500 and np.all(d == 2.0)  # never 0: a fix is not paired with its own mission
    d3 = pair_errors([east, west, np.tile([1.0, 0.0], (40, 1))], pairs=4000)
    assert set(np.round(d3, 9)) == {0.0, 2.0}
