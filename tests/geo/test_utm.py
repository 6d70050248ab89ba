"""UTM zone choice: several zones, both hemispheres, Norway 32V and Svalbard 31X-37X; --crs."""

import pytest
from pyproj import CRS

from gbnn_mission.errors import ParameterError
from gbnn_mission.geo.utm import resolve_crs, utm_epsg, utm_zone


@pytest.mark.parametrize("lon, lat, epsg", [
    (8.55, 47.30, 32632),      # lake-bay, Zurich
    (-74.0, 40.7, 32618),      # New York
    (147.33, -42.88, 32755),   # Hobart, south
    (-70.6, -33.4, 32719),     # Santiago, south
    (-179.9, 10.0, 32601),     # zone 1
    (179.9, -10.0, 32760),     # zone 60
    (180.0, 5.0, 32601),       # the antimeridian wraps to zone 1
    (0.0, 0.0, 32631),         # equator is north
    (2.0, 59.0, 32631),        # west of 32V's widening: still 31
    (3.5, 60.0, 32632),        # Norway: 31V widened into 32V
    (11.9, 63.9, 32632),       # 32V's east edge
    (12.1, 60.0, 32633),       # east of 32V
    (5.0, 78.0, 32631),        # Svalbard 31X
    (9.5, 78.0, 32633),        # 32X does not exist -> 33X
    (20.5, 79.0, 32633),
    (21.5, 79.0, 32635),       # 34X does not exist -> 35X
    (33.5, 80.0, 32637),       # 36X does not exist -> 37X
    (41.9, 80.0, 32637),
    (42.5, 80.0, 32638),       # east of the exceptions
    (9.5, 71.9, 32632),        # south of X band: normal zones
])
def test_utm_epsg(lon, lat, epsg):
    assert utm_epsg(lon, lat) == epsg


def test_zone_agrees_with_pyproj_away_from_exceptions():
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info
    for lon, lat in [(-122.4, 37.8), (139.7, 35.7), (18.4, -33.9), (-58.4, -34.6)]:
        info = query_utm_crs_info(datum_name="WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat))
        assert utm_epsg(lon, lat) in {int(i.code) for i in info}
        assert utm_zone(lon, lat) == int(CRS.from_epsg(utm_epsg(lon, lat)).utm_zone[:-1])


def test_crs_override_and_bad_crs():
    assert resolve_crs("EPSG:32633", 8.55, 47.3).to_epsg() == 32633
    assert resolve_crs(None, 8.55, 47.3).to_epsg() == 32632
    with pytest.raises(ParameterError, match="not a known CRS"):
        resolve_crs("EPSG:999999", 8.55, 47.3)
    with pytest.raises(ParameterError, match="not a projected CRS in metres"):
        resolve_crs("EPSG:4326", 8.55, 47.3)
