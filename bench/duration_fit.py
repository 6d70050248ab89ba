"""The duration model (mission/duration.py) against the SITL legs of bench/data/sitl_legs.json.

    .venv/bin/python bench/duration_fit.py [--data bench/data/sitl_legs.json] [--refit]

The legs are flown by bench/duration_legs.py, on the vehicle's own clock. Prints, for the model's
constants of today (and with ``--refit`` for constants least-squares fitted to these legs):

- per leg: the duration error, model minus flown (s, and relative to the flown time);
- along each track: the distance (m) between where the model's timed track puts the vehicle and
  where it was, at the same time, over each whole mission from its start (the fleet's separation
  check times whole tracks so); and, for comparison,
  the same within each leg timed from its own start (the shape of the speed profile alone);
- for a pair of vehicles: how far the model misjudges their distance (the difference of two
  vehicles' error vectors at fixes drawn from two different missions): the separation margin;
- how far the flown track strays sideways from the waypoint polyline (ArduSub stops at every
  waypoint: it does not cut corners within its waypoint radius).

The model's timed track is :class:`~gbnn_mission.fleet.separation.TimedTrack`, the one the fleet
uses: waypoint i at the cumulative leg time, at a constant rate between waypoints. A mission that
starts at another depth than it sails (the first from the surface, the later ones from the depth
of the one before) descends or rises on its first leg: the first leg takes at least the model's
descent over that height.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from gbnn_mission.fleet.separation import TimedTrack
from gbnn_mission.mission import duration

DATA = REPO / "bench" / "data" / "sitl_legs.json"
#: a mission that starts this much (m) above or below its depth descends (rises) on its first leg
DEPTH_CHANGE_M = 0.5
#: the leg constants of the model, in the order the fit takes them
NAMES = ("LOSS_STRAIGHT_S", "LOSS_PER_90_S", "LOSS_LENGTH_M", "LOSS_SPEED_POWER", "PER_WAYPOINT_S")


def today() -> dict[str, float]:
    """The model's constants as mission/duration.py has them."""
    return {n: float(getattr(duration, n)) for n in NAMES}


def leg_times(points: np.ndarray, speed: float, c: dict[str, float]) -> np.ndarray:
    """:func:`~gbnn_mission.mission.duration.leg_times_s` with the constants ``c`` (the fit varies
    them); with :func:`today`'s it gives the same (tests/bench/test_duration_fit.py checks it)."""
    p = np.asarray(points, float).reshape(-1, 2)
    d = np.diff(p, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.zeros(len(d))
    idx = np.flatnonzero(length > 1e-9)
    if len(idx) > 1:
        dh = np.diff(heading[idx])
        turn[idx[1:]] = np.degrees(np.abs((dh + math.pi) % (2 * math.pi) - math.pi))
    s = np.minimum(turn, duration.MAX_TURN_DEG) / 90.0
    loss = (c["LOSS_STRAIGHT_S"] + c["LOSS_PER_90_S"] * s) * speed ** c["LOSS_SPEED_POWER"] \
        * (1.0 - np.exp(-length / c["LOSS_LENGTH_M"]))
    return np.where(length > 1e-9, length / speed + loss + c["PER_WAYPOINT_S"], 0.0)


@dataclass(frozen=True)
class Flown:
    """One mission as flown: its points (start, then waypoints; metres), speed, the height it
    descends or rises on its first leg (m, 0 for none), the time at its start and at each
    waypoint (vehicle clock, s), and its track: (M, 3) rows of vehicle time, then position."""

    name: str
    points: np.ndarray
    speed: float
    climb_m: float
    t_start: float
    reached: np.ndarray
    track: np.ndarray

    @classmethod
    def from_record(cls, m: dict) -> Flown:
        tr = np.asarray(m["track"], float)
        start_z = tr[0, 3] if len(tr) else 0.0
        climb = abs(m["depth_m"] + start_z)  # z is negative below the surface
        return cls(m["name"], np.vstack([m["start_ne"], m["waypoints_ne"]]).astype(float), float(m["speed_m_s"]),
                   climb if climb > DEPTH_CHANGE_M else 0.0, float(m["t_start_s"]),
                   np.asarray(m["reached_s"], float), tr[:, :3])

    @property
    def legs_s(self) -> np.ndarray:
        """The flown duration of each leg (s)."""
        return np.diff(np.r_[self.t_start, self.reached])


def load(path: Path) -> list[Flown]:
    """The missions of a bench/duration_legs.py file (those with every waypoint reached)."""
    doc = json.loads(Path(path).read_text())
    return [Flown.from_record(m) for m in doc["missions"] if None not in m["reached_s"]]


def model_legs(f: Flown, c: dict[str, float]) -> np.ndarray:
    """The model's seconds for each leg of ``f`` (the first at least its descent)."""
    legs = leg_times(f.points, f.speed, c).copy()
    legs[0] = max(float(legs[0]), duration.descent_time_s(f.climb_m))
    return legs


def model_track(f: Flown, c: dict[str, float], *, start: float = 0.0, first: int = 0) -> TimedTrack:
    """The model's timed track of ``f`` from point ``first`` (0: the whole mission), launched at
    vehicle time ``start``; times are seconds from ``start``."""
    legs = model_legs(f, c)[first:]
    return TimedTrack(f.points[first:], np.r_[0.0, np.cumsum(legs)], stays=True)


def position_errors(track: TimedTrack, start: float, flown: np.ndarray, until: float) -> np.ndarray:
    """Distance (m) between ``track`` launched at vehicle time ``start`` and each fix of
    ``flown`` ((M, 3): time, position) taken from ``start`` to ``until``."""
    sel = (flown[:, 0] >= start) & (flown[:, 0] <= until)
    at = track.at(flown[sel, 0], delay_s=start)
    return np.hypot(*(at - flown[sel, 1:3]).T)


def mission_errors(f: Flown, c: dict[str, float]) -> np.ndarray:
    """Along the whole mission: the model timed from the mission's start (the fleet's case)."""
    return np.hypot(*error_vectors(f, c).T)


def error_vectors(f: Flown, c: dict[str, float]) -> np.ndarray:
    """(M, 2) model minus flown position at each fix of the mission, timed from its start."""
    sel = (f.track[:, 0] >= f.t_start) & (f.track[:, 0] <= f.reached[-1])
    return model_track(f, c).at(f.track[sel, 0], delay_s=f.t_start) - f.track[sel, 1:3]


#: pairs of fixes drawn for the pair figure (fixed seed: the same figure on every run)
PAIRS, SEED = 200_000, 0


def pair_errors(vectors: list[np.ndarray], *, pairs: int = PAIRS, seed: int = SEED) -> np.ndarray:
    """How far the model misjudges the distance between two vehicles: ``|e_a - e_b|`` for error
    vectors ``e_a``, ``e_b`` (model minus flown) drawn from two different missions of ``vectors``
    (one (M, 2) array per mission), ``pairs`` draws. The fleet's separation margin is its p95."""
    ids = np.concatenate([np.full(len(v), k) for k, v in enumerate(vectors)])
    v = np.vstack(vectors)
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, len(v), pairs), rng.integers(0, len(v), pairs)
    ok = ids[i] != ids[j]
    return np.hypot(*(v[i[ok]] - v[j[ok]]).T)


def leg_errors(f: Flown, c: dict[str, float]) -> np.ndarray:
    """Within each leg: the model's leg timed from the leg's own start (REACHED of the one before)."""
    starts = np.r_[f.t_start, f.reached[:-1]]
    out = []
    for k, (t0, t1) in enumerate(zip(starts, f.reached)):
        one = model_track(f, c, first=k)
        leg = TimedTrack(one.points[:2], one.times[:2], stays=True)
        out.append(position_errors(leg, float(t0), f.track, float(t1)))
    return np.concatenate(out) if out else np.zeros(0)


def off_polyline(f: Flown) -> np.ndarray:
    """Distance (m) of each fix of ``f`` from its waypoint polyline (start, then waypoints)."""
    p, q = f.points[:-1], f.points[1:]
    x = f.track[:, None, 1:3]
    d = q - p
    t = np.clip(np.einsum("mkj,kj->mk", x - p, d) / np.maximum(np.einsum("kj,kj->k", d, d), 1e-12), 0, 1)
    return np.min(np.linalg.norm(x - (p + t[..., None] * d), axis=2), axis=1)


def figures(x: np.ndarray) -> tuple[float, float, float]:
    """(median, 95th percentile, max) of ``|x|``."""
    a = np.abs(np.asarray(x, float))
    return (float(np.median(a)), float(np.percentile(a, 95)), float(a.max())) if len(a) else (math.nan,) * 3


def report(missions: list[Flown], c: dict[str, float]) -> dict[str, tuple[float, float, float]]:
    """The figures of the model with constants ``c`` on ``missions``."""
    flown = np.concatenate([f.legs_s for f in missions])
    model = np.concatenate([model_legs(f, c) for f in missions])
    return {"leg duration error (s)": figures(model - flown),
            "leg duration error (%)": figures(100 * (model - flown)[flown > 0] / flown[flown > 0]),
            "position error along a mission (m)": figures(np.concatenate([mission_errors(f, c) for f in missions])),
            "position error within a leg (m)": figures(np.concatenate([leg_errors(f, c) for f in missions])),
            "error of a pair's distance (m)": figures(pair_errors([error_vectors(f, c) for f in missions]))}


def refit(missions: list[Flown], c0: dict[str, float]) -> dict[str, float]:
    """The leg constants least-squares fitted to the flown leg durations (seconds), from ``c0``."""
    from scipy.optimize import least_squares

    def residuals(x):
        c = dict(zip(NAMES, x))
        return np.concatenate([model_legs(f, c) - f.legs_s for f in missions])

    lo, hi = [0.0, 0.0, 0.5, -2.0, 0.0], [60.0, 60.0, 200.0, 2.0, 20.0]
    x = least_squares(residuals, [c0[n] for n in NAMES], bounds=(lo, hi)).x
    return dict(zip(NAMES, (float(v) for v in x)))


def held_out(missions: list[Flown], c0: dict[str, float]) -> dict[str, tuple[float, float, float]]:
    """Leave one mission out: the refit on the others, scored on it (in-sample figures flatter)."""
    legs, along = [], []
    for k, f in enumerate(missions):
        c = refit(missions[:k] + missions[k + 1:], c0)
        legs.append(model_legs(f, c) - f.legs_s)
        along.append(mission_errors(f, c))
    return {"leg duration error (s)": figures(np.concatenate(legs)),
            "position error along a mission (m)": figures(np.concatenate(along))}


def _print(title: str, figs: dict) -> None:
    print(title)
    for k, (med, p95, mx) in figs.items():
        print(f"  {k:38s} median {med:6.2f}   p95 {p95:6.2f}   max {mx:6.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--refit", action="store_true", help="also fit the leg constants by least squares")
    args = ap.parse_args(argv)
    missions = load(args.data)
    n_legs = sum(len(f.reached) for f in missions)
    print(f"{args.data.name}: {n_legs} legs in {len(missions)} missions, "
          f"{sum(len(f.track) for f in missions)} fixes")
    c0 = today()
    figs = report(missions, c0)
    _print("model of mission/duration.py:", figs)
    off = figures(np.concatenate([off_polyline(f) for f in missions]))
    print(f"  {'sideways off the waypoint polyline (m)':38s} median {off[0]:6.2f}   p95 {off[1]:6.2f}   "
          f"max {off[2]:6.2f}")
    bias = np.mean(np.concatenate([model_legs(f, c0) - f.legs_s for f in missions]))
    print(f"  {'leg duration error, mean signed (s)':38s} {bias:+.2f} (model minus flown)")
    print(f"TRACK_ERROR_M (mission/duration.py, one vehicle) is the p95 along a mission: "
          f"{figs['position error along a mission (m)'][1]:.1f} m from these legs, {duration.TRACK_ERROR_M:g} m in the code")
    pair = figs["error of a pair's distance (m)"][1]
    print(f"PAIR_TRACK_ERROR_M (mission/duration.py, the margin the fleet's separation check needs) is the p95 of a pair's: "
          f"{pair:.1f} m from these legs, {duration.PAIR_TRACK_ERROR_M:g} m in the code (fleet/separation.py "
          f"model_clearance shifts the pair's timing by up to that distance's time at their speed)")
    print(f"CROSS_TRACK_M (mission/duration.py, each vehicle's sideways margin) is at least the most off the polyline: "
          f"{off[2]:.2f} m from these legs, {duration.CROSS_TRACK_M:g} m in the code")
    if args.refit:
        c1 = refit(missions, c0)
        print("\nconstant              today     refit")
        for n in NAMES:
            print(f"  {n:18s} {c0[n]:8.3f}  {c1[n]:8.3f}")
        _print("refit, on the legs it was fitted to:", report(missions, c1))
        _print("refit, each mission scored with constants fitted to the others:", held_out(missions, c0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
