"""UTM zone choice, with the Norway (32V) and Svalbard (31X-37X) exceptions.

pyproj's ``query_utm_crs_info`` returns every zone whose area of use touches a point, so at zone
edges and in the exceptional zones it gives several answers; the standard rule is short enough to
state here and test exactly.
"""

from __future__ import annotations

import math

from pyproj import CRS
from pyproj.exceptions import CRSError

from gbnn_mission.errors import ParameterError


def utm_zone(lon: float, lat: float) -> int:
    """The UTM zone number (1..60) of a point, with the Norway and Svalbard exceptions.

    >>> utm_zone(8.55, 47.3), utm_zone(5.5, 60.0), utm_zone(10.0, 78.0)
    (32, 32, 33)
    """
    lon = ((lon + 180.0) % 360.0) - 180.0
    zone = min(int(math.floor((lon + 180.0) / 6.0)) + 1, 60)
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        return 32  # 32V is widened west to cover south-west Norway
    if 72.0 <= lat <= 84.0 and 0.0 <= lon < 42.0:
        # Svalbard: 31X, 33X, 35X, 37X are widened; 32X, 34X, 36X do not exist.
        if lon < 9.0:
            return 31
        if lon < 21.0:
            return 33
        if lon < 33.0:
            return 35
        return 37
    return zone


def utm_epsg(lon: float, lat: float) -> int:
    """EPSG code of the WGS 84 / UTM zone of a point: 326ZZ north of the equator, 327ZZ south."""
    zone = utm_zone(lon, lat)
    return (32600 if lat >= 0.0 else 32700) + zone


def resolve_crs(crs: str | int | None, lon: float, lat: float) -> CRS:
    """The metric CRS to grid in: ``crs`` if given (``"EPSG:32633"``, ``32633``), else the UTM zone
    of (lon, lat). Raises :class:`ParameterError` for an unknown or non-metric CRS."""
    if crs is None:
        return CRS.from_epsg(utm_epsg(lon, lat))
    try:
        out = CRS.from_user_input(crs)
    except CRSError as err:
        raise ParameterError(f"--crs {crs!r} is not a known CRS; write it as EPSG:NNNN "
                             f"(e.g. EPSG:{utm_epsg(lon, lat)} for this survey)") from err
    if not out.is_projected or out.axis_info[0].unit_name not in ("metre", "meter"):
        raise ParameterError(f"--crs {crs!r} is not a projected CRS in metres; use a UTM zone such "
                             f"as EPSG:{utm_epsg(lon, lat)}")
    return out


def epsg_of(crs: CRS) -> int | None:
    """The EPSG code of ``crs``, or None if it has none."""
    return crs.to_epsg()
