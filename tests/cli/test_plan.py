"""``gbnn-mission plan`` and ``show``: outputs, and bad input -> one line, exit 2, no files."""

import json

import pytest

from gbnn_mission.cli import main
from tests.conftest import EXAMPLES

SURVEY = str(EXAMPLES / "harbour.survey.geojson")
OBST = str(EXAMPLES / "harbour.obstacles.geojson")


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_plan_writes_everything(tmp_path, capsys):
    outs = [str(tmp_path / f"h.{e}") for e in ("waypoints", "plan", "geojson", "kml")]
    rc, out, err = run(["plan", SURVEY, "--obstacles", OBST, "--cell-size", "8", "--depth", "3",
                        "--out", *outs, "--report", str(tmp_path / "r.json"),
                        "--png", str(tmp_path / "m.png"), "--html", str(tmp_path / "m.html")], capsys)
    assert rc == 0, err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["h.geojson", "h.kml", "h.plan", "h.waypoints", "m.html", "m.png", "r.json"]
    rep = json.loads((tmp_path / "r.json").read_text())
    for key in ("crs", "cell_size_m", "lane_angle_deg", "grid_width", "grid_height", "navigable_cells",
                "unreachable_cells", "survey_area_m2", "covered_area_m2", "coverage_rate",
                "path_length_m", "estimated_duration_s", "waypoint_count", "mission_parts", "planner"):
        assert key in rep
    html = (tmp_path / "m.html").read_text()
    # one self-contained file (Leaflet inline; tests/report/test_webmap.py opens it in chromium)
    assert "L.map(" in html and "<script src" not in html and "<link" not in html
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gj = json.loads((tmp_path / "h.geojson").read_text())
    assert {f["properties"]["layer"] for f in gj["features"]} == {"survey", "obstacle", "track", "waypoint"}
    rc, out, _ = run(["show", outs[1]], capsys)
    assert rc == 0 and "MAV_CMD_NAV_WAYPOINT / MAV_FRAME_GLOBAL_RELATIVE_ALT_INT" in out


def test_altitude_mission_descends_first(tmp_path, capsys):
    """--altitude with --descent-depth: a depth-frame descent, then terrain-frame waypoints; the
    report and the summary say the depth of each part."""
    from gbnn_mission.export import read_mission
    from gbnn_mission.mission import mavcodes
    out, rep = tmp_path / "h.waypoints", tmp_path / "r.json"
    rc, text, err = run(["plan", SURVEY, "--cell-size", "8", "--altitude", "10", "--descent-depth", "41",
                         "--out", str(out), "--report", str(rep), "--quiet"], capsys)
    assert rc == 0, err
    items = read_mission(out).items
    assert (items[1].frame, items[1].z) == (mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -41)
    wps = [it for it in items[2:] if it.command == mavcodes.MAV_CMD_NAV_WAYPOINT]
    assert {(it.frame, it.z) for it in wps} == {(mavcodes.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 10)}
    plan = json.loads(rep.read_text())["depth_plan"]
    assert [(p["part"], p.get("depth_m"), p.get("altitude_m")) for p in plan] == [
        ("descent", 41, None), ("survey", None, 10)]
    assert "descent: down to 41 m below the surface" in text and "survey: 10 m above the seabed" in text


@pytest.mark.parametrize("extra, match", [
    (["--cell-size", "0"], "--cell-size 0"),
    (["--cell-size", "-2"], "--cell-size -2"),
    (["--cell-size", "0.001"], "cells), more than --max-cells"),
    (["--cell-size", "8", "--depth", "-3"], "above the surface"),
    (["--cell-size", "8", "--start", "-42.8350,147.3300"], "m from the survey area, farther than --max-transit 1000 m"),
    (["--cell-size", "8", "--start", "-42.8794,147.3330"], "inside harbour.obstacles.geojson, feature 0 ('moored ship')"),
    (["--cell-size", "8", "--start", "-42.8801,147.3320", "--max-transit", "20"], "farther than --max-transit 20 m"),
    (["--cell-size", "8", "--start", "-42.8801,147.3320", "--max-transit", "-1"], "--max-transit -1"),
    (["--cell-size", "8", "--start=147.33,-42.87"], "LON,LAT"),
    (["--cell-size", "8", "--no-split", "--max-items", "20"], "allow splitting"),
    (["--cell-size", "8", "--clearance", "-1"], "--clearance"),
    (["--cell-size", "8", "--altitude", "10"], "--altitude 10 needs the depth to descend to first"),
    (["--cell-size", "8", "--altitude", "10", "--descent-depth", "0"], "--descent-depth 0 must be > 0"),
])
def test_bad_input_leaves_no_files(tmp_path, capsys, extra, match):
    rc, out, err = run(["plan", SURVEY, "--obstacles", OBST, *extra, "--out", str(tmp_path / "h.plan"),
                        str(tmp_path / "h.waypoints"), "--report", str(tmp_path / "r.json")], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and match in err, err
    assert list(tmp_path.iterdir()) == []


def test_start_inside_an_obstacle(tmp_path, capsys):
    buoy = json.loads(open(OBST).read())["features"][2]["geometry"]["coordinates"]
    rc, _, err = run(["plan", SURVEY, "--obstacles", OBST, "--cell-size", "8",
                      f"--start={buoy[1]},{buoy[0]}", "--out", str(tmp_path / "h.plan")], capsys)
    assert rc == 2 and "inside harbour.obstacles.geojson, feature 2 ('mooring buoy')" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad, match", [("h.txt", "unknown extension '.txt'"), ("h", "'(none)'")])
def test_unknown_output_extension(tmp_path, capsys, bad, match):
    rc, _, err = run(["plan", SURVEY, "--cell-size", "8", "--out", str(tmp_path / "h.plan"),
                      str(tmp_path / bad)], capsys)
    assert rc == 2 and match in err
    assert list(tmp_path.iterdir()) == []


def test_unreadable_survey(tmp_path, capsys):
    p = tmp_path / "s.geojson"
    p.write_text("{oops")
    rc, _, err = run(["plan", str(p), "--cell-size", "8", "--out", str(tmp_path / "h.plan")], capsys)
    assert rc == 2 and "invalid JSON at line 1" in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.geojson"]


def test_unwritable_folder_leaves_nothing(tmp_path, capsys):
    rc, _, err = run(["plan", SURVEY, "--cell-size", "8", "--out", str(tmp_path / "h.plan"),
                      str(tmp_path / "missing" / "h.waypoints")], capsys)
    assert rc == 2 and "cannot write" in err
    assert list(tmp_path.iterdir()) == []
