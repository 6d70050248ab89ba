"""Obstacles from any vector format pyogrio reads, and a chart's hazard classes (files made in
the test's folder: tests/geo/seabed_files.py)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from pyproj import Transformer

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.charts import read_vector
from gbnn_mission.geo.survey import Survey
from tests.conftest import EXAMPLES
from tests.geo.seabed_files import LAND, ROCK, enc_geopackage, write_layer

SURVEY = EXAMPLES / "harbour.survey.geojson"


def test_chart_classes_taken_with_counts(tmp_path):
    got = read_vector(enc_geopackage(tmp_path / "enc.gpkg"), keel_safe_depth=4.0)
    assert got.taken == {"LNDARE": 1, "UWTROC": 2, "WRECKS": 1, "OBSTRN": 1, "DEPARE": 2}
    causes = sorted({f.properties["cause"] for f in got.features})
    assert causes == ["DEPARE (shallow depth area)", "LNDARE (land)", "OBSTRN (obstruction)", "UWTROC (rock)",
                      "WRECKS (wreck)"]
    depare = [f for f in got.features if f.properties["cause"].startswith("DEPARE")]
    assert [f.properties["DRVAL1"] for f in depare] == [1.0, None]   # 20 m is deep enough; none: unknown
    assert "chart classes taken: LNDARE 1, UWTROC 2, WRECKS 1, OBSTRN 1, DEPARE 2" in got.describe("enc.gpkg")
    assert any("Pier head" in f.label for f in got.features)
    # a deeper keel-safe depth takes the 20 m depth area too
    assert read_vector(tmp_path / "enc.gpkg", keel_safe_depth=25.0).taken["DEPARE"] == 3


def test_survey_takes_chart_obstacles_with_their_cause(tmp_path):
    s = Survey.from_file(SURVEY, obstacles=[enc_geopackage(tmp_path / "enc.gpkg")], keel_safe_depth=4.0)
    assert len(s.obstacles) == 7 and s.inputs and "UWTROC 2" in s.inputs[0]
    assert {o.cause for o in s.obstacles} >= {"UWTROC (rock)", "LNDARE (land)"}


def test_shapefile_in_utm_is_reprojected(tmp_path):
    to_utm = Transformer.from_crs(4326, 32755, always_xy=True)
    land_utm = shapely.transform(LAND, lambda xy: np.column_stack(to_utm.transform(xy[:, 0], xy[:, 1])))
    f = write_layer(tmp_path / "hazards.shp", "hazards", [land_utm], crs="EPSG:32755")
    got = read_vector(f, keel_safe_depth=3.0)
    assert got.taken == {} and len(got.features) == 1
    assert got.features[0].geometry.normalize().equals_exact(LAND.normalize(), 1e-7)  # (a .shp turns rings)
    assert got.features[0].properties["cause"] == "obstacle"


def test_geopackage_point_layer(tmp_path):
    f = write_layer(tmp_path / "marks.gpkg", "marks", [ROCK], {"name": ["buoy"]}, driver="GPKG")
    got = read_vector(f, keel_safe_depth=3.0)
    assert len(got.features) == 1 and "buoy" in got.features[0].label


def test_utm_coordinates_declared_lonlat_are_refused(tmp_path):
    f = write_layer(tmp_path / "bad.shp", "bad", [shapely.box(527000, 5252500, 527010, 5252510)], crs="EPSG:4326")
    with pytest.raises(GeometryError, match=r"bad\.shp, layer bad, feature 0: coordinates \(527000, 5.2525e\+06\) "
                                            r"are not on the Earth in its CRS \(WGS 84\): is the file's CRS right\?"):
        read_vector(f, keel_safe_depth=3.0)


@pytest.mark.filterwarnings("ignore:.*(extension should be 'gpkg'|non conformant file extension).*:RuntimeWarning")
def test_a_chart_without_hazard_classes_is_refused(tmp_path):
    """A chart (.000) whose layers hold none of the classes. (GDAL's S-57 driver cannot create a
    chart from scratch, so this one is a GeoPackage named as a chart cell: GDAL opens a file by
    its content, and the chart's rule goes by its name.)"""
    f = write_layer(tmp_path / "AU5NOHAZ.000", "SOUNDG", [ROCK], {"DEPTH": [3.0]}, driver="GPKG")
    with pytest.raises(InputError, match=r"AU5NOHAZ\.000: a chart with none of the hazard classes LNDARE, "
                                         r"UWTROC, WRECKS, OBSTRN, DEPARE \(its layers: SOUNDG\)"):
        read_vector(f, keel_safe_depth=3.0)
    plain = write_layer(tmp_path / "soundings.gpkg", "SOUNDG", [ROCK], {"DEPTH": [3.0]}, driver="GPKG")
    got = read_vector(plain, keel_safe_depth=3.0)  # not a chart: a plain layer's features are obstacles
    assert got.taken == {} and len(got.features) == 1
    chart = tmp_path / "chart.000"
    chart.write_bytes(b"not an S-57 file")
    with pytest.raises(InputError, match=r"chart\.000: not a vector file GDAL can read"):
        read_vector(chart, keel_safe_depth=3.0)


def test_unreadable_file(tmp_path):
    f = tmp_path / "x.gpkg"
    f.write_text("garbage")
    with pytest.raises(InputError, match=r"x\.gpkg: not a vector file GDAL can read"):
        read_vector(f, keel_safe_depth=3.0)
