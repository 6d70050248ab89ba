"""Safety between vehicles: every pair's planned tracks, at the same estimated time, stay at least
the separation apart over the whole plan; launch delays that make them do so.

Each vehicle's track is timed by the SITL-fitted duration model (``mission/duration.py``): it
reaches waypoint i at the model's cumulative leg time, plus its launch delay, and moves along
each leg at a constant rate between them (the model says how long a leg takes, not how the speed
varies within it). Two timed polylines are linear in time between the union of their
breakpoints, so their distance is checked exactly there: on each interval the relative position
is linear and its minimum norm has a closed form (no sampling, no step to miss a crossing).

Who is in the water when: a vehicle waiting for its launch is on the dock, out of the water, and
is not counted; in a re-division (``waits``) it holds in the water where it is, and is counted. After its last waypoint, with ``end = loiter`` it holds there at depth and is
counted for ever after; with ``surface`` it has left the survey depth (it floats at its last
waypoint, above the others' depth) and with ``rtl`` it is home and recovered: neither is counted.
The check is horizontal (every vehicle sails at the same depth).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from gbnn_mission.errors import PlanningError
from gbnn_mission.mission.duration import (
    CROSS_TRACK_M,
    PAIR_TRACK_ERROR_M,
    descent_time_s,
    leg_times_s,
)


@dataclass(frozen=True)
class TimedTrack:
    """A vehicle's track in projected metres with the estimated time (s, from its own launch) at
    which it reaches each point; ``stays`` is True when it remains at its last point afterwards,
    ``waits`` when it is in the water at its first point before its launch (a vehicle holding
    mid-survey for a re-division, not one on the dock)."""

    points: np.ndarray   # (N, 2) metres
    times: np.ndarray    # (N,) seconds, non-decreasing, times[0] = 0
    stays: bool = True
    waits: bool = False

    @property
    def duration_s(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0

    @classmethod
    def from_points(cls, points_m, *, speed_m_s: float | None = None, depth_m: float | None = None,
                    stays: bool = True, waits: bool = False) -> TimedTrack:
        """Time ``points_m`` (launch point first) with :func:`leg_times_s`; the first leg takes
        at least the descent to ``depth_m`` (None: the vehicle starts at depth), as in
        :func:`~gbnn_mission.mission.duration.estimate_duration_s`, whose total it equals."""
        p = np.asarray(points_m, float).reshape(-1, 2)
        legs = leg_times_s(p, speed_m_s=speed_m_s or 1.0)
        if len(legs):
            legs = legs.copy()
            legs[0] = max(float(legs[0]), descent_time_s(depth_m or 0.0))
        return cls(p, np.r_[0.0, np.cumsum(legs)], stays, waits)

    def at(self, t: np.ndarray, delay_s: float = 0.0) -> np.ndarray:
        """(len(t), 2) positions at fleet times ``t`` (held at the ends)."""
        tt = np.asarray(t, float) - delay_s
        return np.column_stack([np.interp(tt, self.times, self.points[:, 0]),
                                np.interp(tt, self.times, self.points[:, 1])])


@dataclass(frozen=True)
class Closest:
    """The closest approach of two vehicles (indices from 0): distance (m) and fleet time (s)."""

    distance_m: float
    time_s: float
    pair: tuple[int, int]


def _window(a: TimedTrack, da: float, b: TimedTrack, db: float) -> tuple[float, float]:
    end_a = math.inf if a.stays else da + a.duration_s
    end_b = math.inf if b.stays else db + b.duration_s
    lo = max(0.0 if a.waits else da, 0.0 if b.waits else db)  # fleet time 0: now
    hi = min(end_a, end_b)
    if math.isinf(hi):  # both stay: after both have finished nothing moves any more
        hi = max(da + a.duration_s, db + b.duration_s)
    return lo, hi


def closest_approach(a: TimedTrack, b: TimedTrack, *, delay_a: float = 0.0,
                     delay_b: float = 0.0) -> tuple[float, float]:
    """(distance m, fleet time s) of the closest approach of ``a`` and ``b`` launched after
    ``delay_a`` and ``delay_b`` seconds, while both are in the water; (inf, nan) if they never
    are at the same time. Exact for the piecewise-linear timing described in the module."""
    lo, hi = _window(a, delay_a, b, delay_b)
    if hi < lo:
        return math.inf, math.nan
    t = np.concatenate([a.times + delay_a, b.times + delay_b, [lo, hi]])
    t = np.unique(t[(t >= lo) & (t <= hi)])
    r = a.at(t, delay_a) - b.at(t, delay_b)
    if len(t) == 1:
        return float(np.hypot(*r[0])), float(t[0])
    r0, dr = r[:-1], np.diff(r, axis=0)
    den = (dr * dr).sum(axis=1)
    s = np.where(den > 0, np.clip(-(r0 * dr).sum(axis=1) / np.where(den > 0, den, 1.0), 0.0, 1.0), 0.0)
    q = r0 + dr * s[:, None]
    d = np.hypot(q[:, 0], q[:, 1])
    i = int(np.argmin(d))
    return float(d[i]), float(t[i] + s[i] * (t[i + 1] - t[i]))




def model_clearance(a: TimedTrack, b: TimedTrack, separation_m: float, *, delay_a: float = 0.0,
                    delay_b: float = 0.0, speed_m_s: float = 1.0) -> tuple[float, float, float, float]:
    """How far ``a`` and ``b`` stay clear of ``separation_m`` when the duration model times them
    no better than it was measured to: ``(slack m, distance m, fleet time s, needed m)`` at the
    approach that comes the most short (``slack`` = distance - needed, negative when too close);
    ``(inf, inf, nan, needed)`` when they are never in the water together.

    The model's error is along the track (ArduSub keeps to the waypoint polyline, within
    :data:`CROSS_TRACK_M`, but not to the model's pace along it): each vehicle is where the model
    puts it a little earlier or later. So the pair is checked for every shift of one's timing
    against the other's up to the time their measured error takes to sail
    (:data:`~gbnn_mission.mission.duration.PAIR_TRACK_ERROR_M` / ``speed_m_s``), in steps of at
    most a second (what a step may miss is added to what is needed, as are both sideways errors).
    A vehicle at rest is where it is whatever the timing: a lane that passes a vehicle holding
    for good needs only the separation, one that crosses another's lane the model's error too.

    >>> still = TimedTrack(np.array([[0.0, 8.0]]), np.zeros(1), stays=True)
    >>> lane = TimedTrack(np.array([[-20.0, 0], [20, 0]]), np.array([0.0, 40]), stays=True)
    >>> round(model_clearance(lane, still, 5.0)[0], 1)  # passes 8 m off one at rest for good
    1.1
    >>> cross = TimedTrack(np.array([[0.0, -40], [0, 40]]), np.array([0.0, 80]), stays=False)
    >>> round(closest_approach(lane, cross, delay_b=-10.0)[0], 1)  # crosses 10 s after the lane
    7.1
    >>> model_clearance(lane, cross, 5.0, delay_b=-10.0)[0] < 0  # within the model's error
    True
    >>> model_clearance(lane, cross, 5.0)[0] > 0  # 20 s after: clear of it
    True
    """
    shift = PAIR_TRACK_ERROR_M / max(speed_m_s, 1e-9)
    n = math.ceil(2 * shift) + 1
    step = 2 * shift / (n - 1)
    need = separation_m + 2 * CROSS_TRACK_M + 0.5 * step * speed_m_s
    best = (math.inf, math.nan)
    for r in np.linspace(-shift, shift, n):
        d, t = closest_approach(a, b, delay_a=delay_a, delay_b=delay_b + float(r))
        if d < best[0]:
            best = (d, t)
    return best[0] - need, best[0], best[1], need


def hold_delay(track: TimedTrack, others, separation_m: float, *, speed_m_s: float = 1.0,
               max_delay_s: float | None = None, floor_s: float = 0.0, model_error: bool = False):
    """The shortest delay that keeps ``track`` ``separation_m`` clear of every other track (plus
    the duration model's error while they move, with ``model_error``:
    :func:`model_clearance`).

    ``track`` is a vehicle's new mission timed from now (``waits``: it holds at its first point
    until its delay is over, in the water); ``others`` is [(TimedTrack, delay_s)], the other
    vehicles' remaining tracks from now. The delays tried are
    :func:`delay_steps` (those of ``divide``), from ``floor_s``,
    up to ``max_delay_s`` (default: a quarter of the track's duration, at least 10 minutes).

    Returns ``(delay_s, closest)``: ``delay_s`` None when no delay tried keeps it clear;
    ``closest`` (index into ``others``, distance m, time s from now, the distance needed there)
    the approach with that delay (with no delay at all when None) that comes the most short of
    what it needs, or None when there are no others.

    >>> import numpy as np
    >>> a = TimedTrack(np.array([[0.0, -10], [0, 10]]), np.array([0.0, 20]), stays=False, waits=True)
    >>> b = TimedTrack(np.array([[-10.0, 0], [10, 0]]), np.array([0.0, 20]), stays=False)
    >>> hold_delay(a, [(b, 0.0)], 5.0)[0] > 0
    True
    """
    if max_delay_s is None:
        max_delay_s = max(600.0, 0.25 * track.duration_s)
    steps = delay_steps(separation_m, speed_m_s, max_delay_s)
    steps = np.r_[floor_s, steps[steps > floor_s]]

    def closest(d):
        found = []
        for k, (t, db) in enumerate(others):
            if model_error:
                slack, dist, at, need = model_clearance(track, t, separation_m, delay_a=float(d),
                                                        delay_b=float(db), speed_m_s=speed_m_s)
            else:
                dist, at = closest_approach(track, t, delay_a=float(d), delay_b=float(db))
                slack, need = dist - separation_m, separation_m
            found.append((slack, (k, dist, at, need)))
        return min(found, key=lambda f: f[0], default=(math.inf, None))

    for d in steps:
        slack, c = closest(d)
        if c is None or slack >= 0:
            return float(d), c
    return None, closest(floor_s)[1]


def holding_delays(tracks, delays, separation_m: float, *, speed_m_s: float = 1.0):
    """Launch ``delays`` checked again for vehicles that hold in the water where they are until
    their launch (a re-division mid-survey; ``tracks`` are counted as waiting): in the order of
    their delays, each vehicle that comes within ``separation_m`` of another gets the shortest
    longer delay that keeps it clear (:func:`hold_delay`), or None when none does. Returns (the
    delays, the changes: (vehicle, delay before, delay after, the other vehicle, closest) for
    each vehicle whose delay changed, ``closest`` as :func:`hold_delay` gives it)."""
    tracks = [replace(tr, waits=True) for tr in tracks]
    delays = list(delays)
    changes = []
    for k in sorted(range(len(tracks)), key=lambda i: delays[i]):
        idx = [j for j in range(len(tracks)) if j != k and delays[j] is not None]
        d, c = hold_delay(tracks[k], [(tracks[j], delays[j]) for j in idx], separation_m, speed_m_s=speed_m_s,
                          floor_s=delays[k])
        if d != delays[k]:
            changes.append((k, delays[k], d, idx[c[0]] if c is not None else None, c))
            delays[k] = d
    return delays, changes


def until(track: TimedTrack, t_end: float) -> TimedTrack:
    """``track`` up to ``t_end`` s (staying at its end until then if it stays), gone after it.

    >>> tr = until(TimedTrack(np.array([[0.0, 0.0]]), np.zeros(1), stays=True), 7.0)
    >>> tr.duration_s, tr.stays
    (7.0, False)
    """
    times, pts = track.times, track.points
    k = int(np.searchsorted(times, t_end))
    if k >= len(times):
        if not track.stays:
            return track
        return TimedTrack(np.vstack([pts, pts[-1:]]), np.r_[times, max(t_end, times[-1])], stays=False,
                          waits=track.waits)
    if k == 0:
        return TimedTrack(pts[:1], np.zeros(1), stays=False, waits=track.waits)
    f = (t_end - times[k - 1]) / max(times[k] - times[k - 1], 1e-9)
    end = pts[k - 1] + (pts[k] - pts[k - 1]) * f
    return TimedTrack(np.vstack([pts[:k], end]), np.r_[times[:k], t_end], stays=False, waits=track.waits)


def items_track(grid, options, here, items, *, surfaced: bool, waits: bool) -> TimedTrack:
    """A vehicle's track from (lat, lon) ``here`` through the positioned mission ``items``,
    timed by the duration model as :func:`~gbnn_mission.fleet.divide` times its plans (a vehicle
    at the surface descends on its first leg): what the service keeps the vehicles apart by.
    ``grid`` projects lon/lat to metres; ``options`` a
    :class:`~gbnn_mission.mission.build.MissionOptions`."""
    lat = [here[0]] + [it.lat for it in items if it.has_position]
    lon = [here[1]] + [it.lon for it in items if it.has_position]
    e, n = grid.lonlat_to_metres(np.array(lon), np.array(lat))
    pts = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
    keep = np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 0.01] if len(pts) > 1 else np.ones(1, bool)
    depth = -options.z if surfaced and options.altitude is None else None
    tr = TimedTrack.from_points(pts[keep], speed_m_s=options.speed, depth_m=depth,
                                stays=options.end == "loiter", waits=waits)
    if tr.stays or options.altitude is not None:
        return tr
    # it leaves the others' depth at its end, but not at once: it is counted there while it
    # rises (taken as long as the descent; two mocks' ends 14.1 m apart came within 14.3 m
    # of each other when this was not counted, at a 15 m separation)
    up = descent_time_s(-options.z)
    return TimedTrack(np.vstack([tr.points, tr.points[-1:]]), np.r_[tr.times, tr.times[-1] + up],
                      stays=False, waits=waits)


def resting_track(grid, here) -> TimedTrack:
    """A vehicle at rest in the water at (lat, lon) ``here``, for ever."""
    e, n = grid.lonlat_to_metres(here[1], here[0])
    return TimedTrack(np.array([[float(e), float(n)]]), np.zeros(1), stays=True, waits=True)


def fleet_closest(tracks, delays) -> Closest | None:
    """The closest approach over every pair of vehicles; None for fewer than two."""
    best = None
    for i, j in itertools.combinations(range(len(tracks)), 2):
        d, t = closest_approach(tracks[i], tracks[j], delay_a=delays[i], delay_b=delays[j])
        if best is None or d < best.distance_m:
            best = Closest(d, t, (i, j))
    return best


def delay_steps(separation_m: float, speed_m_s: float, max_delay_s: float) -> np.ndarray:
    """The launch delays tried, shortest first: steps of a quarter of the time to sail the
    separation (at least 1 s) for the first 40 steps, then each 25 % longer than the last, up
    to ``max_delay_s`` (a long wait need not be found to the second)."""
    step = max(1.0, 0.25 * separation_m / max(speed_m_s, 1e-9))
    out = list(np.arange(0.0, 40 * step, step))
    while out[-1] * 1.25 <= max_delay_s:
        out.append(out[-1] * 1.25)
    return np.asarray([d for d in out if d <= max_delay_s] or [0.0])


def separate(tracks, separation_m: float, *, speed_m_s: float = 1.0,
             max_delay_s: float | None = None) -> tuple[list[float], Closest | None]:
    """Launch delays (s, one per track) under which every pair stays ``separation_m`` apart.

    Vehicles launch one after the other, in vehicle order: each takes the shortest delay (from
    :func:`delay_steps`, not before the one launched before it) that keeps it clear of every
    vehicle already placed. When that order fails, every other launch order is tried (up to 5
    vehicles) and the one with the earliest last finish wins.

    Raises :class:`PlanningError` when no order and no delay up to ``max_delay_s`` (default: a
    quarter of the longest track's duration, at least 10 minutes) keeps them apart.
    """
    n = len(tracks)
    if n < 2:
        return [0.0] * n, None
    if max_delay_s is None:
        max_delay_s = max(600.0, 0.25 * max(t.duration_s for t in tracks))
    steps = delay_steps(separation_m, speed_m_s, max_delay_s)

    def place(order):
        delays = [0.0] * n
        placed: list[int] = []
        for k in order:
            floor = delays[placed[-1]] if placed else 0.0
            for d in steps[steps >= floor]:
                if all(closest_approach(tracks[k], tracks[j], delay_a=float(d),
                                        delay_b=delays[j])[0] >= separation_m for j in placed):
                    delays[k] = float(d)
                    break
            else:
                return None
            placed.append(k)
        return delays

    best = None
    first = place(tuple(range(n)))  # operators launch in vehicle order when that works
    if first is not None:
        best = (0.0, first)
    elif n <= 5:
        for order in itertools.permutations(range(n)):
            delays = place(order)
            if delays is not None:
                finish = max(d + t.duration_s for d, t in zip(delays, tracks))
                if best is None or finish < best[0]:
                    best = (finish, delays)
    if best is None:
        c = fleet_closest(tracks, [0.0] * n)
        raise PlanningError(
            f"the vehicles' planned tracks come within {separation_m:g} m of each other (closest "
            f"{c.distance_m:.1f} m, vehicles {c.pair[0] + 1} and {c.pair[1] + 1} at {c.time_s:.0f} s) "
            f"in every launch order with launch delays up to {max_delay_s:.0f} s; use a smaller "
            "--separation, fewer --vehicles, or launch points further apart")
    delays = best[1]
    return delays, fleet_closest(tracks, delays)


__all__ = ["CROSS_TRACK_M", "Closest", "TimedTrack", "closest_approach", "delay_steps", "fleet_closest", "hold_delay", "model_clearance", "separate", "until"]
