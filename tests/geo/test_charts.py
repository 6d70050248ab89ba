"""Obstacles from any vector format pyogrio reads, and a chart's hazard classes (files made in
the test's folder: tests/geo/seabed_files.py; real S-57 cells: tests/geo/s57_cell.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from pyproj import Transformer

from gbnn_mission.cli import main
from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.export import read_mission
from gbnn_mission.geo.charts import read_vector
from gbnn_mission.geo.survey import Survey
from tests.conftest import EXAMPLES
from tests.geo.s57_cell import enc_cell, soundings_cell
from tests.geo.seabed_files import (
    LAND,
    OBSTRUCTION,
    ROCK,
    SHALLOW,
    UNSURVEYED,
    WRECK,
    enc_geopackage,
    write_layer,
)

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
    """A chart (.000) whose layers hold none of the classes: here a GeoPackage named as a chart
    cell (GDAL opens a file by its content, and the chart's rule goes by its name); a real S-57
    cell: test_a_real_s57_cell_without_hazard_classes_is_refused."""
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


# A real S-57 cell (.000), written by GDAL's S-57 writer (tests/geo/s57_cell.py): read by GDAL's
# S57 driver, its features assembled from their vector primitives, as from any ENC.


def test_a_real_s57_cell_gives_its_hazard_classes_with_counts(tmp_path):
    import pyogrio

    f = enc_cell(tmp_path / "AU5TEST.000")
    assert pyogrio.read_info(f, layer="LNDARE")["driver"] == "S57"
    got = read_vector(f, keel_safe_depth=4.0)
    # in the classes' order (the cell's layers come by class code: DEPARE 42 first); no M_COVR, no SOUNDG
    assert list(got.taken.items()) == [("LNDARE", 1), ("UWTROC", 2), ("WRECKS", 1), ("OBSTRN", 1), ("DEPARE", 2)]
    assert got.describe("AU5TEST.000") == ("AU5TEST.000: chart classes taken: LNDARE 1, UWTROC 2, WRECKS 1, "
                                           "OBSTRN 1, DEPARE 2")
    by_cause = {}
    for feat in got.features:
        by_cause.setdefault(feat.properties["cause"], []).append(feat)
    # the geometries GDAL assembled from the nodes and edges are the ones written (to 1e-7 degree)
    (land,) = by_cause["LNDARE (land)"]
    assert land.geometry.normalize().equals_exact(LAND.normalize(), 1e-7) and "'Pier head'" in land.label
    (obstruction,) = by_cause["OBSTRN (obstruction)"]
    assert obstruction.geometry.normalize().equals_exact(OBSTRUCTION.normalize(), 1e-7)
    assert [(r.geometry.x, r.geometry.y, r.properties["VALSOU"]) for r in by_cause["UWTROC (rock)"]] == [
        pytest.approx((ROCK.x, ROCK.y, 0.5), abs=1e-7), pytest.approx((147.3318, -42.8788, 1.2), abs=1e-7)]
    (wreck,) = by_cause["WRECKS (wreck)"]
    assert wreck.geometry.equals_exact(WRECK, 1e-7) and wreck.properties["name"] == "Old ferry"
    assert wreck.properties["CATWRK"] == 2
    # depth areas: DRVAL1 a real number; 1 m is shallower than 4 m, 20 m is not, none: nothing says it is deep
    depare = by_cause["DEPARE (shallow depth area)"]
    assert [d.properties["DRVAL1"] for d in depare] == [1.0, None]
    for d, box in zip(depare, (SHALLOW, UNSURVEYED)):
        assert d.geometry.normalize().equals_exact(box.normalize(), 1e-7)
    # a deeper keel-safe depth takes the 20 m depth area too; a shallower one only the one without DRVAL1
    assert read_vector(f, keel_safe_depth=25.0).taken["DEPARE"] == 3
    assert read_vector(f, keel_safe_depth=0.5).taken["DEPARE"] == 1


def test_plan_keeps_clear_of_a_real_s57_cells_hazards(tmp_path, capsys):
    cell = enc_cell(tmp_path / "AU5TEST.000")
    rep = tmp_path / "r.json"
    argv = ["--depth", "3", "--under-keel", "1", "--cell-size", "5", "--quiet"]
    rc = main(["plan", str(SURVEY), "--obstacles", str(cell), *argv, "--out", str(tmp_path / "m.waypoints"),
               "--report", str(rep)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    line = "AU5TEST.000: chart classes taken: LNDARE 1, UWTROC 2, WRECKS 1, OBSTRN 1, DEPARE 2"
    assert line in out
    r = json.loads(rep.read_text())
    assert r["inputs"] == [line]
    items = [it for it in read_mission(tmp_path / "m.waypoints").items[1:] if it.has_position]
    assert items
    track = shapely.LineString([(it.lon, it.lat) for it in items])
    for area in (LAND, OBSTRUCTION, SHALLOW, UNSURVEYED):   # the areas taken: no waypoint, no leg through
        assert not any(area.contains(shapely.Point(it.lon, it.lat)) for it in items)
        assert not track.intersects(area.buffer(-1e-6))
    # the same hazards as the GeoPackage with an ENC's layers: the same plan
    gpkg = enc_geopackage(tmp_path / "enc.gpkg")
    assert main(["plan", str(SURVEY), "--obstacles", str(gpkg), *argv, "--out", str(tmp_path / "g.waypoints"),
                 "--report", str(tmp_path / "g.json")]) == 0
    capsys.readouterr()
    g = json.loads((tmp_path / "g.json").read_text())
    assert (g["navigable_cells"], g["waypoint_count"]) == (r["navigable_cells"], r["waypoint_count"])
    assert [(it.lat, it.lon) for it in read_mission(tmp_path / "g.waypoints").items] == \
        [(it.lat, it.lon) for it in read_mission(tmp_path / "m.waypoints").items]


def test_a_real_s57_cell_without_hazard_classes_is_refused(tmp_path, capsys):
    src = soundings_cell(tmp_path / "AU5SNDG.000")   # soundings and a coverage only
    with pytest.raises(InputError, match=r"AU5SNDG\.000: a chart with none of the hazard classes LNDARE, UWTROC, "
                                         r"WRECKS, OBSTRN, DEPARE \(its layers: DSID, SOUNDG, M_COVR\); nothing "
                                         r"to keep clear of in it"):
        read_vector(src, keel_safe_depth=3.0)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    rc = main(["plan", str(SURVEY), "--obstacles", str(src), "--depth", "3", "--cell-size", "5", "--quiet",
               "--out", str(out_dir / "m.waypoints"), "--report", str(out_dir / "r.json")])
    _, err = capsys.readouterr()
    assert rc == 2 and err.count("\n") == 1, err
    assert "AU5SNDG.000: a chart with none of the hazard classes" in err and "(its layers: DSID, SOUNDG, M_COVR)" in err
    assert not list(out_dir.iterdir())
