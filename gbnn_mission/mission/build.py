"""Cell path -> ArduSub mission items (see ../shared/spec/ardusub.md).

Straight runs of cells merge into single legs: only turning points become waypoints. Item 0 is
home (ArduSub ignores the uploaded one; we write the launch point). Depth is
``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` with z = -depth (ArduSub skips a positive z at run time);
``altitude`` (above the seabed) uses the terrain frame with z >= 0, which needs a rangefinder
reading the seabed: ArduSub trips its terrain failsafe and disarms when a terrain-frame waypoint
starts with the seabed out of range (from the surface, over 30 m of water, with the SITL's
analog rangefinder). So an altitude mission's first part starts with a descent: a waypoint in
the depth frame at ``descent_depth`` over the first survey waypoint, then the survey in the
terrain frame (docs/seabed.md). ``descent_depth=None`` builds no descent, for a vehicle already
within range (a replan under way).
A mission longer than ``max_items`` (home included; a board holds 655) is split into parts that
each start where the last ended; the vehicle holds at the end of a part until the next upload.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gbnn_mission.errors import MissionError, ParameterError
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.items import Mission, MissionItem, deg_to_e7

ENDS = ("surface", "rtl", "loiter")
ARDUSUB_MAX_ITEMS = 655
DEFAULT_DEPTH_M = 2.0


@dataclass(frozen=True)
class MissionOptions:
    """How the path becomes items. Give ``depth`` (m below the surface) or ``altitude`` (m above
    the seabed), not both; neither means ``DEFAULT_DEPTH_M``. ``acceptance_radius`` is written to
    each waypoint's param2, which ArduSub does not store (it reads back 0 and WPNAV_RADIUS applies:
    set that with :func:`gbnn_mission.transport.params.set_acceptance_radius`); leave it 0 for ArduSub."""

    depth: float | None = None
    altitude: float | None = None
    speed: float | None = None
    acceptance_radius: float = 0.0
    end: str = "surface"
    max_items: int = ARDUSUB_MAX_ITEMS
    split: bool = True
    terrain_frame: int = mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
    name: str = "mission"
    #: with ``altitude``: the depth (m below the surface, depth frame) the first part descends to
    #: before its terrain-frame waypoints; None: no descent (the vehicle is already within range)
    descent_depth: float | None = None

    def __post_init__(self) -> None:
        if self.depth is not None and self.altitude is not None:
            raise ParameterError("give --depth (below the surface) or --altitude (above the "
                                 "seabed), not both")
        if self.depth is not None and (not math.isfinite(self.depth) or self.depth < 0):
            raise ParameterError(
                f"--depth {self.depth!r} would put the waypoints above the surface (z = "
                f"{-self.depth:+g} m, which ArduSub skips: 'Alt above home must be negative'); "
                "depth is metres below the surface, e.g. --depth 3")
        if self.altitude is not None and (not math.isfinite(self.altitude) or self.altitude <= 0):
            raise ParameterError(f"--altitude {self.altitude!r} must be > 0 metres above the seabed")
        if self.descent_depth is not None:
            if self.altitude is None:
                raise ParameterError("--descent-depth goes with --altitude (a depth mission descends "
                                     "to its --depth on its own)")
            if not math.isfinite(self.descent_depth) or self.descent_depth <= 0:
                raise ParameterError(f"--descent-depth {self.descent_depth:g} must be > 0 metres below "
                                     "the surface, e.g. --descent-depth 40 over 50 m of water")
        if self.speed is not None and (not math.isfinite(self.speed) or self.speed <= 0):
            raise ParameterError(f"--speed {self.speed!r} must be > 0 m/s")
        if not math.isfinite(self.acceptance_radius) or self.acceptance_radius < 0:
            raise ParameterError(f"--acceptance-radius {self.acceptance_radius!r} must be >= 0 m")
        if self.end not in ENDS:
            raise ParameterError(f"--end {self.end!r} must be one of {', '.join(ENDS)}")
        if self.max_items < self._overhead + 2:
            raise ParameterError(f"--max-items {self.max_items} is too small: a part needs home, "
                                 f"{'a speed item, ' if self.speed else ''}two waypoints and the "
                                 f"end item ({self._overhead + 2} items)")
        if self.terrain_frame not in (mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                                      mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
            raise ParameterError("terrain_frame must be MAV_FRAME_GLOBAL_TERRAIN_ALT(_INT)")

    @property
    def _overhead(self) -> int:
        return 1 + (1 if self.speed else 0) + 1 + self._descent  # home, speed, end, descent

    @property
    def _descent(self) -> int:
        return 1 if self.altitude is not None and self.descent_depth is not None else 0

    @property
    def frame(self) -> int:
        return self.terrain_frame if self.altitude is not None else \
            mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    @property
    def z(self) -> float:
        if self.altitude is not None:
            return float(self.altitude)
        return -float(self.depth if self.depth is not None else DEFAULT_DEPTH_M)


def turning_points(path) -> np.ndarray:
    """Indices of the path's first vertex, every vertex where the heading changes, and the last.
    Legs of any length merge when they point the same way (a route's long legs included).

    >>> turning_points([(0, 0), (0, 1), (0, 3), (1, 3), (1, 1)]).tolist()
    [0, 2, 3, 4]
    """
    p = np.asarray(path).reshape(-1, 2)
    if len(p) <= 2:
        return np.arange(len(p))
    d = np.diff(p, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = d[:-1, 0] * d[1:, 0] + d[:-1, 1] * d[1:, 1]
    turn = np.flatnonzero((cross != 0) | (dot <= 0)) + 1
    return np.concatenate([[0], turn, [len(p) - 1]])


def build_mission(path_cells, survey_grid, options: MissionOptions = MissionOptions(), *,
                  launch_latlon: tuple[float, float] | None = None,
                  return_cells=None) -> list[Mission]:
    """The mission parts for a cell path on ``survey_grid`` (any object with ``cell_to_lonlat``).

    ``end="rtl"``: ArduSub skips a NAV_RETURN_TO_LAUNCH mission item (it is stored without a
    position, in frame 0, and AUTO refuses it with "Bad alt frame": measured on the SITL), so the
    return is written as waypoints: ``return_cells`` (the cells of a clear route from the end of
    the path back to a cell in straight sight of home, pipeline.return_route), then home at the
    survey depth, then NAV_LAND there (surface at home).

    Returns one Mission per part (one unless it had to be split). Raises :class:`MissionError`
    if the path is empty, the mission exceeds ``max_items`` with ``split=False``, or ``rtl``
    comes without its return route.
    """
    cells = np.asarray(path_cells).reshape(-1, 2)
    if len(cells) == 0:
        raise MissionError(f"{options.name}: the path is empty; nothing to turn into a mission")
    ll = np.asarray(survey_grid.cell_to_lonlat(cells[turning_points(cells)]), float).reshape(-1, 2)
    wps = ll[:, ::-1]   # (lat, lon) rows
    home = launch_latlon if launch_latlon is not None else tuple(wps[0].tolist())
    if options.end == "rtl":
        if return_cells is None:
            raise MissionError(f"{options.name}: --end rtl needs the route back home (ArduSub skips "
                               "a RETURN_TO_LAUNCH item); plan it with gbnn_mission.pipeline")
        back = np.asarray(return_cells).reshape(-1, 2)
        if len(back):
            wps = np.vstack([wps, np.asarray(survey_grid.cell_to_lonlat(back), float).reshape(-1, 2)[:, ::-1]])
        wps = np.vstack([wps, [(float(home[0]), float(home[1]))]])
    return split_waypoints(wps, home, options)


def split_waypoints(wps, home: tuple[float, float], options: MissionOptions) -> list[Mission]:
    """(lat, lon) waypoints ((N, 2) floats) -> mission parts under ``options.max_items`` each."""
    per_part = options.max_items - options._overhead + 1  # waypoints, when the end item is absent
    total = len(wps) + options._overhead
    if total > options.max_items and not options.split:
        raise MissionError(
            f"{options.name}: the mission needs {total} items (home included) but --max-items is "
            f"{options.max_items}; allow splitting into parts (drop --no-split), use a larger "
            "--cell-size, or raise --max-items if the board holds more")
    chunks, i = [], 0
    while True:
        rest = wps[i:]
        if len(rest) + options._overhead <= options.max_items:
            chunks.append((rest, True))
            break
        chunks.append((rest[:per_part], False))
        i += per_part - 1  # the next part starts where this one ended
    return [_part(ch, home, options, last, k, len(chunks)) for k, (ch, last) in enumerate(chunks)]


def _part(wps, home, o: MissionOptions, last: bool, k: int, n: int) -> Mission:
    # every item is made with its final seq (and current on home), so Mission.from_items keeps it
    items = [MissionItem(seq=0, frame=mavcodes.MAV_FRAME_GLOBAL, command=mavcodes.MAV_CMD_NAV_WAYPOINT,
                         x=deg_to_e7(home[0]), y=deg_to_e7(home[1]), z=0.0, current=1)]
    if o.speed:
        items.append(MissionItem(seq=1, frame=mavcodes.MAV_FRAME_MISSION,
                                 command=mavcodes.MAV_CMD_DO_CHANGE_SPEED,
                                 param1=mavcodes.SPEED_TYPE_GROUNDSPEED, param2=float(o.speed),
                                 param3=-1.0))
    if o._descent and k == 0:  # the depth frame down to where the rangefinder reads the seabed
        lat, lon = wps[0].tolist()
        items.append(MissionItem.waypoint(len(items), lat, lon, -float(o.descent_depth),
                                          frame=mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                          acceptance_radius=o.acceptance_radius))
    first, z, frame, radius = len(items), o.z, o.frame, o.acceptance_radius
    items += MissionItem.waypoints(first, wps, z, frame=frame, acceptance_radius=radius)
    if last:
        lat, lon = wps[-1].tolist()
        if o.end in ("surface", "rtl"):  # rtl: the last waypoint is home (build_mission)
            items.append(MissionItem(seq=len(items), frame=mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                     command=mavcodes.MAV_CMD_NAV_LAND, x=deg_to_e7(lat),
                                     y=deg_to_e7(lon), z=0.0))
        else:
            items.append(MissionItem(seq=len(items), frame=o.frame, command=mavcodes.MAV_CMD_NAV_LOITER_UNLIM,
                                     x=deg_to_e7(lat), y=deg_to_e7(lon), z=o.z))
    name = o.name if n == 1 else f"{o.name} part {k + 1} of {n}"
    return Mission.from_items(items, name=name, meta={"part": k + 1, "parts": n})
