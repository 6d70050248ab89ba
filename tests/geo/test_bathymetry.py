"""Depth rasters (GeoTIFFs made in the test's folder): the sign told or given, the window under
the survey, no-go water by cause, and one clear error for each bad raster."""

from __future__ import annotations

import math

import pytest
import shapely
from pyproj import Transformer

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.bathymetry import Bathymetry
from gbnn_mission.geo.survey import Survey
from tests.conftest import EXAMPLES
from tests.geo.seabed_files import SHOAL, depth_raster

AREA = Survey.from_file(EXAMPLES / "harbour.survey.geojson").area
TO_LL = Transformer.from_crs(32755, 4326, always_xy=True)


def shoal_centre_lonlat():
    return TO_LL.transform((SHOAL[0] + SHOAL[2]) / 2, (SHOAL[1] + SHOAL[3]) / 2)


@pytest.mark.parametrize("negative_up", [False, True])
def test_sign_is_told_and_said(tmp_path, negative_up):
    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif", negative_up=negative_up), area_lonlat=AREA)
    assert b.sign.startswith("negative up (elevations) (detected: 100%" if negative_up else
                             "positive down (depths) (detected: 100%")
    assert b.depth_at(*shoal_centre_lonlat()) == 3.0
    assert b.depth_range() == (3.0, 20.0)
    # only the window under the survey is read (262 m x 180 m at 2 m, not the 500 m x 400 m raster)
    assert b.depth.shape[0] <= 92 and b.depth.shape[1] <= 133


def test_no_go_by_cause(tmp_path):
    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif", nodata_box=(527200, 5252500, 527220, 5252520)),
                             area_lonlat=AREA)
    areas = {a.cause: a for a in b.no_go(min_depth=5.0, max_depth=15.0)}
    assert set(areas) == {"shallow water", "beyond --max-depth", "no depth data"}
    assert areas["shallow water"].geometry.contains(shapely.Point(*shoal_centre_lonlat()))
    assert {a.cause for a in b.no_go(min_depth=2.0, max_depth=None)} == {"no depth data"}


def test_mixed_signs_need_to_be_told(tmp_path):
    """Land and water in one elevation model: a third of the survey above 0, the rest below."""
    f = depth_raster(tmp_path / "mixed.tif", deep=5.0, shoal=-2.0, shoal_box=(526900, 5252400, 527090, 5252800))
    with pytest.raises(InputError, match=r"cannot tell depths \(positive down\) from elevations \(negative up\): "
                                         r"\d+% of the values under the survey are >= 0 and \d+% <= 0; say which "
                                         r"with --bathymetry-positive-down or --no-bathymetry-positive-down"):
        Bathymetry.from_file(f, area_lonlat=AREA)
    b = Bathymetry.from_file(f, area_lonlat=AREA, positive_down=False)
    assert b.sign == "negative up (elevations) (as given)" and b.depth_range() == (-5.0, 2.0)


def test_a_raster_that_does_not_cover_the_survey(tmp_path):
    f = depth_raster(tmp_path / "small.tif", bounds=(526900, 5252400, 527100, 5252600))
    with pytest.raises(InputError, match=r"small\.tif: the raster .* does not cover the survey"):
        Bathymetry.from_file(f, area_lonlat=AREA)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_a_raster_without_crs(tmp_path):
    f = depth_raster(tmp_path / "nocrs.tif", crs=None)
    with pytest.raises(GeometryError, match=r"nocrs\.tif: the raster has no coordinate reference system"):
        Bathymetry.from_file(f, area_lonlat=AREA)


def test_an_unreadable_raster(tmp_path):
    f = tmp_path / "x.tif"
    f.write_text("not a raster")
    with pytest.raises(InputError, match=r"x\.tif: not a raster GDAL can read"):
        Bathymetry.from_file(f, area_lonlat=AREA)


def test_depth_at_outside_is_nan(tmp_path):
    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif"), area_lonlat=AREA)
    assert math.isnan(b.depth_at(147.0, -42.0))
