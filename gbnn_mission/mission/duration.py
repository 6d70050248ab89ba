"""How long ArduSub takes to sail a waypoint track: a model measured on the real SITL.

Measured on ArduSub 4.7.0-dev SITL (``../shared/sitl``, vectored frame, default parameters:
WPNAV_SPEED 100 cm/s, WPNAV_RADIUS 200 cm), speed-up 5 and 10 (the same to 0.7 s a leg), from
the vehicle's own clock (time_boot_ms at each MISSION_ITEM_REACHED); 47 legs of 4-100 m at
0.5, 0.8, 1 and 2 m/s (DO_CHANGE_SPEED), turns of 0, 45, 90 and 135 degrees, depths 3 and 10 m
(``bench/sitl_duration.py`` flies whole missions against it; ``bench/duration_legs.py`` flies
legs again into ``bench/data/sitl_legs.json`` and ``bench/duration_fit.py`` scores and refits the
model on them). What the SITL does:

- **It stops at every waypoint**, a straight pass-through too (ArduSub's AUTO gives the
  navigation no next waypoint, so each leg is an S-curve from rest to rest). A waypoint costs
  time whatever its turn angle.
- **The speed approaches WPNAV_SPEED slowly**: about 0.7 of it within 2 s of starting a leg,
  then the last 30 % over some 20 s (the velocity controller's integrator winding up against
  the hull's drag): a 30 m leg at 1 m/s takes 38 s from rest, a 100 m leg 107.6 s.
- **A turn costs more** the sharper it is (the vehicle yaws to face the next waypoint and its
  velocity integrator points the old way): after a 90 degree turn a 30 m lane takes 41.3 s, a
  4 m cross leg 7.3-7.7 s (4 s at speed); straight on (0 degrees) a 15 m leg takes 19.0 s,
  after 90 degrees 25.0 s. A lane turn (180 degrees through a 1-cell cross leg) is two 90 degree
  turns: about 3.5 s lost on the 4 m cross leg and 11.3 s on the next 30 m lane.
- **Descent** to depth at the start: 5.3-6.0 s to 3 m, 11.0 s to 10 m (about 1.3 m/s after a
  3.4 s start); the first leg descends while it sails, so it takes the longer of the two.

The model per leg of length L (m) at speed v (m/s), turning theta degrees from the leg before:

    T = L / v + (A + B * min(theta, 135) / 90) * v**P * (1 - exp(-L / LAMBDA)) + C

with the constants below, least-squares fitted to the 47 legs (relative error: median 2.3 %,
largest 16 %, on an 8 m leg after a lane turn); over a whole mission the errors average out.
"""

from __future__ import annotations

import math

import numpy as np

#: seconds lost on a long leg that starts straight on (at 1 m/s)
LOSS_STRAIGHT_S = 5.76
#: extra seconds lost on a long leg per 90 degrees of turn before it (at 1 m/s)
LOSS_PER_90_S = 5.35
#: the loss grows with the leg's length over this scale (m)
LOSS_LENGTH_M = 17.1
#: how the loss scales with speed: (v / 1 m/s) ** LOSS_SPEED_POWER
LOSS_SPEED_POWER = 0.28
#: fixed seconds per waypoint (stopping, settling, starting)
PER_WAYPOINT_S = 1.45
#: turns beyond this count as this (the loss saturates)
MAX_TURN_DEG = 135.0
#: descent at the start: DESCENT_START_S + depth / DESCENT_RATE_M_S
DESCENT_START_S = 3.36
DESCENT_RATE_M_S = 1.31
#: ArduSub's default WPNAV_SPEED (m/s): the speed without a DO_CHANGE_SPEED
DEFAULT_SPEED_M_S = 1.0
#: how far (m) a vehicle may be from where this model's timed track puts it at the same time
#: (fleet/separation.py's TimedTrack: each waypoint at the cumulative leg time, a constant rate
#: between): the 95th percentile over whole missions flown on the SITL, as printed by
#: bench/duration_fit.py (legs in bench/data/sitl_legs.json, flown by bench/duration_legs.py).
#: It is along the track: the flown track stays within 0.7 m of the waypoint polyline.
TRACK_ERROR_M = 5.9
#: how far (m) the model may misjudge the distance between two vehicles at the same time: the 95th
#: percentile of the difference of their errors (error vectors of two different SITL missions), as
#: printed by bench/duration_fit.py: the margin the fleet's separation check needs (docs/fleet.md)
PAIR_TRACK_ERROR_M = 8.2
#: ArduSub keeps to the waypoint polyline within this (m): the most the SITL's flown tracks strayed
#: sideways off it (0.66 m; bench/duration_fit.py, "sideways off the waypoint polyline"). The
#: fleet's separation adds it for each vehicle; serve's replans keep their legs this much farther
#: off every grown obstacle (service/handover.py)
CROSS_TRACK_M = 0.7


def leg_times_s(points_m: np.ndarray, *, speed_m_s: float = DEFAULT_SPEED_M_S) -> np.ndarray:
    """Seconds for each leg of the track ``points_m`` ((N, 2) metres, in order), from rest at
    its first point to rest at its last; zero-length legs take no time. The first leg counts as
    straight on (the vehicle faces its first waypoint when it starts)."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    moving = length > 1e-9
    # turn before each leg: the angle to the previous leg that has a length
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.zeros(len(d))
    idx = np.flatnonzero(moving)
    if len(idx) > 1:
        dh = np.diff(heading[idx])
        turn[idx[1:]] = np.degrees(np.abs((dh + math.pi) % (2 * math.pi) - math.pi))
    s = np.minimum(turn, MAX_TURN_DEG) / 90.0
    loss = (LOSS_STRAIGHT_S + LOSS_PER_90_S * s) * speed_m_s ** LOSS_SPEED_POWER \
        * (1.0 - np.exp(-length / LOSS_LENGTH_M))
    return np.where(moving, length / speed_m_s + loss + PER_WAYPOINT_S, 0.0)


def descent_time_s(depth_m: float) -> float:
    """Seconds from the surface to ``depth_m`` (0 for none)."""
    return DESCENT_START_S + depth_m / DESCENT_RATE_M_S if depth_m and depth_m > 0 else 0.0


def estimate_duration_s(points_m: np.ndarray, *, speed_m_s: float | None = None,
                        depth_m: float | None = None) -> float:
    """Seconds ArduSub takes to sail a waypoint track, from its start at the surface (or at
    depth when ``depth_m`` is None) to reaching the last waypoint; the end item (surface,
    loiter) is not counted.

    Args:
        points_m: (N, 2) metres in any local metric frame (east, north or grid x, y): where the
            vehicle starts (the launch point, item 0), then every waypoint in order.
        speed_m_s: the mission's DO_CHANGE_SPEED, or None for WPNAV_SPEED (1 m/s).
        depth_m: the survey depth when the vehicle starts at the surface (the first leg
            descends while it sails: it takes the longer of the two), else None.

    Raises:
        ValueError: for a speed that is not a positive number.

    >>> lane = [(0, 0), (0, 30), (4, 30), (4, 0)]      # two 30 m lanes and a 4 m cross leg
    >>> round(estimate_duration_s(lane))               # 64 m at 1 m/s; the SITL took 86.6 s
    85
    """
    v = DEFAULT_SPEED_M_S if speed_m_s is None else float(speed_m_s)
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"speed_m_s {speed_m_s!r} must be a positive number of m/s")
    legs = leg_times_s(points_m, speed_m_s=v)
    if len(legs) == 0:
        return descent_time_s(depth_m or 0.0)
    first = max(float(legs[0]), descent_time_s(depth_m or 0.0))
    return first + float(legs[1:].sum())


__all__ = ["CROSS_TRACK_M", "PAIR_TRACK_ERROR_M", "TRACK_ERROR_M", "descent_time_s", "estimate_duration_s", "leg_times_s"]
