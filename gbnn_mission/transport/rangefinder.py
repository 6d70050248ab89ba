"""Before an altitude mission: is a downward rangefinder configured, reporting, and in range?

ArduSub flies a terrain-frame waypoint (MAV_FRAME_GLOBAL_TERRAIN_ALT(_INT), z metres above the
seabed) on its rangefinder alone; without a reading it says "Terrain data (rangefinder) not
available", tries a failsafe recovery for 2 s and disarms (spec/ardusub.md, measured on the
SITL). So before such a mission goes up, the vehicle is asked (ArduSub 4.7.0-dev SITL,
``sub.parm``: an analog rangefinder, RNGFND1_TYPE 1, RNGFND1_ORIENT 25, RNGFND1_MAX 30 m):

- ``RNGFND1_TYPE``: not 0 (0: no rangefinder; a vehicle without the parameter has none either);
- ``RNGFND1_ORIENT``: 25, MAV_SENSOR_ROTATION_PITCH_270 (looking down);
- the range: ``RNGFND1_MAX`` (metres, ArduPilot 4.6 on) or ``RNGFND1_MAX_CM`` (centimetres,
  before), and ``RNGFND1_MIN`` / ``RNGFND1_MIN_CM``: the mission's altitudes must lie inside it;
- reporting: a DISTANCE_SENSOR (orientation 25) or RANGEFINDER message within ``timeout``. From
  the surface the SITL's rangefinder reports a distance beyond its maximum (49.8 m over the 50 m
  seafloor, max 30 m): reporting, not yet in range, which is what the mission's descent is for.

>>> with connect(url) as link:                         # doctest: +SKIP
...     check_rangefinder(link, altitudes_m=terrain_altitudes(mission)).describe()
'rangefinder RNGFND1_TYPE 1, looking down, 0.2-30 m (RNGFND1_MAX), reading 49.8 m (out of range)'
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import Mission

#: the orientation of a rangefinder that looks at the seabed
DOWNWARD = mavlink.MAV_SENSOR_ROTATION_PITCH_270
#: (name, units per metre): the range parameters across ArduPilot versions, newest first
MAX_PARAMS = (("RNGFND1_MAX", 1.0), ("RNGFND1_MAX_CM", 100.0))
MIN_PARAMS = (("RNGFND1_MIN", 1.0), ("RNGFND1_MIN_CM", 100.0))
TERRAIN_FRAMES = (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


def terrain_altitudes(mission: Mission) -> list[float]:
    """The altitudes above the seabed (m) of the mission's terrain-frame navigation items."""
    return [it.z for it in mission.items[1:] if it.is_nav and it.frame in TERRAIN_FRAMES]


@dataclass(frozen=True)
class Rangefinder:
    """The vehicle's downward rangefinder as it answered: ``type`` (RNGFND1_TYPE), its range in
    metres and the parameter it came from, and the last distance it reported (m)."""
    type: int
    min_m: float
    max_m: float
    max_param: str
    reading_m: float | None

    @property
    def in_range(self) -> bool:
        return self.reading_m is not None and self.min_m <= self.reading_m <= self.max_m

    def describe(self) -> str:
        reading = "no reading" if self.reading_m is None else (
            f"reading {self.reading_m:.1f} m" + ("" if self.in_range else " (out of range: no seabed yet)"))
        return (f"rangefinder RNGFND1_TYPE {self.type}, looking down, {self.min_m:g}-{self.max_m:g} m "
                f"({self.max_param}), {reading}")


def _first_param(link, names) -> tuple[str, float] | None:
    for name, per_metre in names:
        try:
            return name, link.get_param(name).value / per_metre
        except TransportError:
            continue  # ArduPilot does not answer for a name it lacks: try the other spelling
    return None


def check_rangefinder(link, *, altitudes_m, timeout: float = 3.0) -> Rangefinder:
    """Check the vehicle's rangefinder can fly ``altitudes_m`` (m above the seabed).

    ``link`` is a connected :class:`~gbnn_mission.transport.base.MissionTransport`. Nothing is
    written to the vehicle.

    Raises:
        TransportError: call ``check_rangefinder``, result ``NO_RANGEFINDER`` (RNGFND1_TYPE 0 or
            absent), ``NOT_DOWNWARD`` (RNGFND1_ORIENT not 25), ``NO_RANGE`` (neither range
            parameter answers), ``OUT_OF_RANGE`` (an altitude outside RNGFND1_MIN..MAX) or
            ``NOT_REPORTING`` (no DISTANCE_SENSOR / RANGEFINDER within ``timeout`` s).
    """
    call = "check_rangefinder"
    alts = [float(a) for a in altitudes_m]
    got = _first_param(link, (("RNGFND1_TYPE", 1.0),))
    if got is None or int(got[1]) == 0:
        said = "has no RNGFND1_TYPE parameter" if got is None else "has RNGFND1_TYPE 0 (no rangefinder)"
        raise TransportError(f"an altitude mission needs a downward rangefinder, and the vehicle {said}: "
                             f"configure one (RNGFND1_TYPE, RNGFND1_ORIENT 25) or plan with --depth; nothing "
                             f"was uploaded", call=call, result="NO_RANGEFINDER")
    kind = int(got[1])
    orient = _first_param(link, (("RNGFND1_ORIENT", 1.0),))
    if orient is None or int(orient[1]) != DOWNWARD:
        said = "unknown" if orient is None else f"{int(orient[1])}"
        raise TransportError(f"the vehicle's rangefinder (RNGFND1_TYPE {kind}) does not look down: RNGFND1_ORIENT "
                             f"is {said}, the seabed needs {DOWNWARD} (pitch 270); nothing was uploaded",
                             call=call, result="NOT_DOWNWARD")
    top = _first_param(link, MAX_PARAMS)
    if top is None:
        raise TransportError(f"the vehicle answers for neither {' nor '.join(n for n, _ in MAX_PARAMS)}: its "
                             f"rangefinder's range is unknown; nothing was uploaded", call=call, result="NO_RANGE")
    low = _first_param(link, MIN_PARAMS)
    max_param, max_m = top
    min_m = low[1] if low is not None else 0.0
    if alts:
        hi, lo = max(alts), min(alts)
        if hi > max_m or lo < min_m:
            bad = hi if hi > max_m else lo
            raise TransportError(f"altitude {bad:g} m above the seabed is outside the rangefinder's range, "
                                 f"{min_m:g}-{max_m:g} m ({max_param} {top[1] * dict(MAX_PARAMS)[max_param]:g}): "
                                 f"ArduSub would lose the seabed and trip its terrain failsafe; plan a lower "
                                 f"--altitude; nothing was uploaded", call=call, result="OUT_OF_RANGE")
    t0 = time.monotonic()
    try:
        st = link.wait_status(lambda s: s.rangefinder_at is not None and s.rangefinder_at >= t0 - 2.0, timeout)
    except TransportError as err:
        raise TransportError(f"the vehicle's rangefinder (RNGFND1_TYPE {kind}) sent no DISTANCE_SENSOR or "
                             f"RANGEFINDER message in {timeout:g} s: is it connected and streamed? nothing was "
                             f"uploaded", call=call, result="NOT_REPORTING") from err
    return Rangefinder(kind, min_m, max_m, max_param, st.rangefinder_m)
