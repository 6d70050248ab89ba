"""``plan`` with charts and bathymetry (files made in the test's folder): obstacles by class, no-go
water, the descent from the seabed, the PNG and HTML drawing no-go areas by cause, and one line,
exit code 2 and no file for each bad input."""

from __future__ import annotations

import json

import pytest
import shapely
from pyproj import Transformer

from gbnn_mission.cli import main
from gbnn_mission.export import read_mission
from gbnn_mission.mission import mavcodes
from tests.conftest import EXAMPLES
from tests.geo.seabed_files import SHOAL, depth_raster, enc_geopackage, write_layer

SURVEY = str(EXAMPLES / "harbour.survey.geojson")


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_depth_mission_over_a_shoal_and_a_chart(tmp_path, capsys):
    tif = depth_raster(tmp_path / "depths.tif")
    enc = enc_geopackage(tmp_path / "enc.gpkg")
    rep, html = tmp_path / "r.json", tmp_path / "m.html"
    rc, out, err = run(["plan", SURVEY, "--obstacles", str(enc), "--bathymetry", str(tif), "--depth", "3",
                        "--under-keel", "1", "--cell-size", "5", "--quiet", "--out", str(tmp_path / "m.waypoints"),
                        "--report", str(rep), "--png", str(tmp_path / "m.png"), "--html", str(html)], capsys)
    assert rc == 0, err
    assert "enc.gpkg: chart classes taken: LNDARE 1, UWTROC 2, WRECKS 1, OBSTRN 1, DEPARE 2" in out
    assert "bathymetry depths.tif: positive down (depths) (detected: 100%" in out and "shallow water" in out
    r = json.loads(rep.read_text())
    sb = r["seabed"]
    assert sb["least_depth_m"] == 4.0 and sb["depth_range_m"] == [3.0, 20.0]
    assert 1600 <= sb["no_go_m2"]["shallow water"] < 1940   # the 40 m x 40 m shoal, grown by a 2 m pixel
    # no waypoint in the shoal (grown by nothing: --clearance 0)
    to_ll = Transformer.from_crs(32755, 4326, always_xy=True)
    shoal = shapely.box(*to_ll.transform(SHOAL[0], SHOAL[1]), *to_ll.transform(SHOAL[2], SHOAL[3]))
    wps = [it for it in read_mission(tmp_path / "m.waypoints").items[1:] if it.has_position]
    assert wps and not any(shoal.contains(shapely.Point(it.lon, it.lat)) for it in wps)
    page = html.read_text()
    for cause in ("No-go: shallow water", "LNDARE (land)", "UWTROC (rock)", "DEPARE (shallow depth area)"):
        assert cause in page or cause.replace("No-go: ", "") in page


def test_altitude_descends_to_the_seabed_under_the_first_waypoint(tmp_path, capsys):
    tif = depth_raster(tmp_path / "depths.tif", deep=30.0, shoal=3.0)
    out_file, rep = tmp_path / "a.waypoints", tmp_path / "r.json"
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(tif), "--altitude", "10", "--max-depth", "100",
                        "--cell-size", "5", "--quiet", "--out", str(out_file), "--report", str(rep)], capsys)
    assert rc == 0, err
    items = read_mission(out_file).items
    assert (items[1].frame, items[1].z) == (mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -20.0)  # 30 m - 10 m
    r = json.loads(rep.read_text())
    assert r["depth_plan"][0] == {**r["depth_plan"][0], "part": "descent", "depth_m": 20.0}
    assert r["seabed"]["expected_depth_m"] == [20.0, 20.0] and r["seabed"]["least_depth_m"] == 11.0
    assert "descent: down to 20 m below the surface" in out


def test_max_depth_makes_deep_water_no_go_at_an_altitude(tmp_path, capsys):
    tif = depth_raster(tmp_path / "depths.tif", deep=60.0, shoal=30.0)
    rep = tmp_path / "r.json"
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(tif), "--altitude", "10", "--max-depth", "40",
                        "--cell-size", "5", "--quiet", "--out", str(tmp_path / "a.waypoints"), "--report", str(rep)],
                       capsys)
    assert rc == 0, err
    r = json.loads(rep.read_text())
    assert set(r["seabed"]["no_go_m2"]) == {"beyond --max-depth"}  # 60 - 10 > 40: only the shoal is left
    assert r["seabed"]["expected_depth_m"] == [20.0, 20.0] and r["covered_cells"] < 100


def utm_declared_lonlat(tmp_path):
    return write_layer(tmp_path / "bad.shp", "bad", [shapely.box(527000, 5252500, 527010, 5252510)], crs="EPSG:4326")


def unreadable(tmp_path, name):
    f = tmp_path / name
    f.write_text("garbage")
    return f


@pytest.mark.parametrize("make, opt, match", [
    (utm_declared_lonlat, "--obstacles", "coordinates (527000, 5.2525e+06) are not on the Earth in its CRS (WGS 84)"),
    (lambda d: unreadable(d, "x.gpkg"), "--obstacles", "x.gpkg: not a vector file GDAL can read"),
    (lambda d: write_layer(d / "AU5X.000", "SOUNDG", [shapely.Point(147.332, -42.879)], {"DEPTH": [3.0]},
                           driver="GPKG"), "--obstacles", "AU5X.000: a chart with none of the hazard classes"),
    (lambda d: depth_raster(d / "small.tif", bounds=(526900, 5252400, 527100, 5252600)), "--bathymetry",
     "does not cover the survey"),
    (lambda d: depth_raster(d / "nocrs.tif", crs=None), "--bathymetry", "has no coordinate reference system"),
    (lambda d: unreadable(d, "x.tif"), "--bathymetry", "x.tif: not a raster GDAL can read"),
], ids=["wrong-crs", "unreadable-vector", "chart-without-classes", "raster-not-covering", "raster-without-crs",
        "unreadable-raster"])
@pytest.mark.filterwarnings("ignore::RuntimeWarning", "ignore::rasterio.errors.NotGeoreferencedWarning")
def test_bad_inputs_one_line_and_no_file(tmp_path, capsys, make, opt, match):
    src = tmp_path / "in"
    src.mkdir()
    f = make(src)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    rc, out, err = run(["plan", SURVEY, opt, str(f), "--depth", "3", "--cell-size", "5", "--quiet",
                        "--out", str(out_dir / "m.waypoints"), "--png", str(out_dir / "m.png")], capsys)
    assert rc == 2 and err.count("\n") == 1 and match in err, err
    assert not list(out_dir.iterdir())


@pytest.mark.parametrize("extra, match", [
    (["--under-keel", "-1"], "--under-keel -1"),
    (["--max-depth", "2"], "--depth 3 is below the vehicle's depth rating, --max-depth 2"),
])
def test_bad_seabed_options(tmp_path, capsys, extra, match):
    tif = depth_raster(tmp_path / "depths.tif")
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(tif), "--depth", "3", "--cell-size", "5", "--quiet",
                        *extra, "--out", str(tmp_path / "m.waypoints")], capsys)
    assert rc == 2 and err.count("\n") == 1 and match in err, err
    assert not (tmp_path / "m.waypoints").exists()


def test_a_fleet_keeps_every_vehicle_out_of_the_no_go_water(tmp_path, capsys):
    # --bathymetry with --vehicles: the shoal is every vehicle's obstacle (before: refused)
    tif = depth_raster(tmp_path / "depths.tif")
    rep = tmp_path / "r.json"
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(tif), "--depth", "3", "--under-keel", "1",
                        "--cell-size", "5", "--vehicles", "2", "--quiet", "--out", str(tmp_path / "m.waypoints"),
                        "--report", str(rep)], capsys)
    assert rc == 0, err
    assert "no-go for every vehicle: shallow water" in out, out
    r = json.loads(rep.read_text())
    assert 1600 <= r["seabed"]["no_go_m2"]["shallow water"] < 1940
    to_ll = Transformer.from_crs(32755, 4326, always_xy=True)
    shoal = shapely.box(*to_ll.transform(SHOAL[0], SHOAL[1]), *to_ll.transform(SHOAL[2], SHOAL[3]))
    for k in (1, 2):
        items = [it for it in read_mission(tmp_path / f"m.v{k}.waypoints").items[1:] if it.has_position]
        assert items, f"vehicle {k} has no waypoint"
        legs = shapely.LineString([(it.lon, it.lat) for it in items])
        assert not legs.intersects(shoal), f"vehicle {k} sails over the shoal"


def test_a_fleet_at_an_altitude_over_a_raster_needs_a_descent_depth(tmp_path, capsys):
    tif = depth_raster(tmp_path / "depths.tif", deep=30.0, shoal=3.0)
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(tif), "--altitude", "10", "--vehicles", "2",
                        "--cell-size", "5", "--quiet", "--out", str(tmp_path / "a.waypoints")], capsys)
    assert rc == 2 and "--descent-depth" in err and not list(tmp_path.glob("a*.waypoints"))


def test_a_bag_file_is_read_as_a_bathymetry(tmp_path, capsys):
    # a Bathymetry Attributed Grid (GDAL's BAG driver, as rasterio writes it): elevations, negative
    # down; the shoal is no-go as from a GeoTIFF
    bag = depth_raster(tmp_path / "depths.bag", negative_up=True, driver="BAG")
    rep = tmp_path / "r.json"
    rc, out, err = run(["plan", SURVEY, "--bathymetry", str(bag), "--depth", "3", "--under-keel", "1",
                        "--cell-size", "5", "--quiet", "--out", str(tmp_path / "m.waypoints"), "--report", str(rep)],
                       capsys)
    assert rc == 0, err
    assert "bathymetry depths.bag: negative up" in out, out
    sb = json.loads(rep.read_text())["seabed"]
    assert sb["depth_range_m"] == [3.0, 20.0] and 1600 <= sb["no_go_m2"]["shallow water"] < 1940, sb
