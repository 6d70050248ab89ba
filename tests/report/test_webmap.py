"""``plan --html``: one self-contained page over an OpenStreetMap basemap, checked in a real
headless chromium (tests/report/browser.py: skipped with the reason when it is absent)."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest
from shapely.geometry import Point, shape

from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from gbnn_mission.report.webmap import leaflet_css_inline, plan_data, render_html
from tests.conftest import EXAMPLES
from tests.report.browser import open_page

KINDS = ("survey", "island", "grown", "raw", "track", "waypoint", "launch")


@pytest.fixture(scope="module")
def layers():
    """The bundled harbour: one island, a polygon, a line and a point obstacle."""
    survey = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                              obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1.0)
    return plan_survey(survey, cell_size=8, options=MissionOptions(depth=3)).layers


def expected(layers) -> dict:
    return {"survey": 1, "island": 1, "grown": len(layers.keepouts),
            "raw": sum(k.source is not None for k in layers.keepouts), "track": 1,
            "waypoint": len(list(layers.waypoint_rows())), "launch": 1}


def write_page(tmp_path, layers, name="plan.html"):
    f = tmp_path / name
    f.write_text(render_html(layers), encoding="utf-8")
    return f


def test_the_page_is_one_file_with_lon_lat_data(layers):
    page = render_html(layers)
    # nothing to fetch beside the page: no script/style/image by URL, Leaflet's images inline
    assert not re.search(r"<(script|link|img)\b[^>]*\b(src|href)=", page)
    assert "url(images/" not in page and "sourceMappingURL" not in page
    assert 'version="1.9.4"' in page and "tile.openstreetmap.org/{z}/{x}/{y}.png" in page
    assert "url(data:image/png;base64," in leaflet_css_inline()
    data = plan_data(layers)
    area = shape(data["survey"])
    assert area.equals(layers.survey) and -180 <= area.bounds[0] <= 180 and -90 <= area.bounds[1] <= 90
    assert [k["label"] for k in data["keepouts"]] == [k.label for k in layers.keepouts]
    assert all(area.buffer(1e-6).contains(Point(w["lon"], w["lat"])) for w in data["waypoints"])
    assert data["launch"] == list(layers.track[0])
    assert {w["command"] for w in data["waypoints"]} >= {"NAV_WAYPOINT"}


def test_labels_cannot_close_the_script(layers):
    evil = "</script><img src=x onerror=alert(1)>"
    bad = dataclasses.replace(layers, keepouts=tuple(dataclasses.replace(k, label=evil) for k in layers.keepouts))
    page = render_html(bad)
    body = page.split("const DATA = ", 1)[1].split(";\n", 1)[0]
    assert "</script" not in body and json.loads(body)["keepouts"][0]["label"] == evil


@pytest.mark.browser
def test_plan_page_offline_draws_everything_without_errors(browser, layers, tmp_path):
    f = write_page(tmp_path, layers)
    page, watch = open_page(browser, f.as_uri(), tiles="offline")
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        want = expected(layers)
        drawn = {k: page.locator(f"path.gbnn-{k}").count() for k in KINDS}
        assert drawn == want
        counts = page.evaluate("window.gbnnMap.counts")
        assert counts["waypoints"] == want["waypoint"] and counts["grown"] == want["grown"]
        # fitted to the survey: its outline spans most of the map and lies inside it
        box = page.locator("path.gbnn-survey").bounding_box()
        view = page.locator("#map").bounding_box()
        assert box["x"] >= view["x"] - 1 and box["x"] + box["width"] <= view["x"] + view["width"] + 1
        assert max(box["width"] / view["width"], box["height"] / view["height"]) > 0.7
        assert page.locator(".gbnn-legend").inner_text().count("\n") >= 6
        page.screenshot(path=str(tmp_path / "plan-offline.png"))
        assert watch.errors == []
        assert watch.outside == [], "only OSM tiles may be fetched from outside the page"
        assert watch.tiles and len(watch.tile_errors) == len(watch.tiles), "tiles tried, none loaded"
        assert page.locator("img.leaflet-tile-loaded").count() == 0
    finally:
        page.context.close()


@pytest.mark.browser
def test_plan_page_online_shows_the_osm_tiles_and_attribution(browser, layers, tmp_path):
    page, watch = open_page(browser, write_page(tmp_path, layers).as_uri(), tiles="online")
    try:
        page.wait_for_function("document.querySelectorAll('img.leaflet-tile-loaded').length > 0")
        assert "OpenStreetMap" in page.locator(".leaflet-control-attribution").inner_text()
        assert page.locator("a[href='https://www.openstreetmap.org/copyright']").count() == 1
        assert watch.errors == [] and watch.tile_errors == [] and watch.outside == []
        z = int(watch.tiles[0].split("/")[3])
        assert 15 <= z <= 19, f"tiles asked at zoom {z}: OSM serves 0-19, the survey is 200 m wide"
    finally:
        page.context.close()


@pytest.mark.browser
def test_tooltips_name_obstacles_and_waypoints_as_text(browser, layers, tmp_path):
    evil = "buoy <img src=x onerror=window.pwned=1>"
    keep = tuple(dataclasses.replace(k, label=evil) if k.source is not None and k.source.geom_type == "Point"
                 else k for k in layers.keepouts)
    f = write_page(tmp_path, dataclasses.replace(layers, keepouts=keep))
    page, watch = open_page(browser, f.as_uri())
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        raw = page.locator("path.gbnn-raw")
        for i in range(raw.count()):
            raw.nth(i).hover(force=True)
            tip = page.locator(".leaflet-tooltip").last.inner_text()
            if "buoy" in tip:
                break
        assert tip == f"{evil} (as given; clearance 5 m)"
        assert page.locator(".leaflet-tooltip img").count() == 0 and not page.evaluate("window.pwned")
        page.locator("path.gbnn-waypoint").nth(3).hover(force=True)
        assert re.search(r"part 1 item \d+ \(NAV_WAYPOINT\): -42\.\d{7}, 147\.\d{7}, z -3",
                         page.locator(".leaflet-tooltip").last.inner_text())
        assert watch.errors == [] and watch.outside == []
    finally:
        page.context.close()


def test_every_static_file_ships_in_the_wheel():
    """pyproject's package-data globs cover every file the pages need (Leaflet's included)."""
    import fnmatch
    import tomllib

    from tests.conftest import REPO
    globs = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["gbnn_mission"]
    pkg = REPO / "gbnn_mission"
    files = [p.relative_to(pkg).as_posix() for p in (pkg / "static").rglob("*") if p.is_file()]
    assert "static/leaflet/leaflet.js" in files and "static/leaflet/LICENSE" in files
    missed = [f for f in files if not any(fnmatch.fnmatch(f, g) and f.count("/") == g.count("/") for g in globs)]
    assert missed == []


def test_the_browser_tests_say_why_they_skip(monkeypatch):
    from tests.report import browser as b
    monkeypatch.setattr(b, "CHROMIUM", b.Path("/nonexistent/chromium"))
    reason = b.skip_reason()
    assert reason is not None and "/nonexistent/chromium is missing" in reason and "apt-get install chromium" in reason


@pytest.mark.browser
def test_a_launch_off_the_survey_and_thousands_of_waypoints_are_drawn(browser, layers, tmp_path):
    # a dock ~70 m north-east of the survey; 25 copies of the parts: 2 600 waypoints go on a canvas
    lon, lat = layers.track[0]
    big = dataclasses.replace(layers, missions=layers.missions * 25,
                              track=((lon + 0.0008, lat + 0.0005),) + layers.track[1:])
    page, watch = open_page(browser, write_page(tmp_path, big).as_uri())
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        assert page.evaluate("window.gbnnMap.counts.waypoints") == len(list(big.waypoint_rows())) > 2000
        assert page.locator("path.gbnn-waypoint").count() == 0 and page.locator("canvas").count() == 1
        dock = page.locator("path.gbnn-launch").bounding_box()
        view = page.locator("#map").bounding_box()
        assert view["y"] < dock["y"] and dock["x"] + dock["width"] < view["x"] + view["width"], "the dock is in view"
        assert watch.errors == [] and watch.outside == []
    finally:
        page.context.close()


def test_layers_without_a_survey_are_refused_by_name(layers):
    from shapely.geometry import Polygon

    from gbnn_mission.errors import ExportError
    with pytest.raises(ExportError, match="harbour.survey.geojson: the map layers have no survey area"):
        render_html(dataclasses.replace(layers, survey=Polygon()))
