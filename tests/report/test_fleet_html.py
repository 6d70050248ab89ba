"""``plan --vehicles N --html``: every vehicle's area, track, waypoints and launch point in its own
colour on the one-file HTML map, with a legend row each; checked on the page's data and in a real
headless chromium (tests/report/browser.py: skipped with the reason when it is absent)."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from shapely.geometry import Point, shape

from gbnn_mission.cli import main
from gbnn_mission.fleet.report import VEHICLE_COLOURS
from gbnn_mission.report.webmap import plan_data, render_html
from tests.conftest import EXAMPLES
from tests.report.browser import open_page

DOCK = (-42.88010, 147.33205)  # on the water south of the harbour, outside the survey
N = 3


@dataclasses.dataclass(frozen=True)
class Fleet:
    html: str
    data: dict
    report: dict
    missions: dict  # vehicle number -> [(command, lat, lon, z)] of items 1.. of NAME.vK.waypoints
    path: object


def page_data(page: str) -> dict:
    return json.loads(page.split("const DATA = ", 1)[1].split(";\n", 1)[0])


def read_waypoints(path) -> list[tuple[int, float, float, float]]:
    rows = [line.split("\t") for line in path.read_text().splitlines()[1:] if line.strip()]
    return [(int(r[3]), float(r[8]), float(r[9]), float(r[10])) for r in rows[1:]]  # item 0 = home


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """``plan --vehicles 3 --html`` on the bundled harbour from one dock outside it (8 m cells)."""
    d = tmp_path_factory.mktemp("fleet")
    rc = main(["plan", str(EXAMPLES / "harbour.survey.geojson"), "--obstacles",
               str(EXAMPLES / "harbour.obstacles.geojson"), "--clearance", "1", "--cell-size", "8",
               "--depth", "3", f"--start={DOCK[0]},{DOCK[1]}", "--vehicles", str(N), "--quiet",
               "--out", str(d / "h.waypoints"), "--report", str(d / "r.json"), "--html", str(d / "f.html")])
    assert rc == 0
    html = (d / "f.html").read_text(encoding="utf-8")
    missions = {k: read_waypoints(d / f"h.v{k}.waypoints") for k in range(1, N + 1)}
    return Fleet(html, page_data(html), json.loads((d / "r.json").read_text()), missions, d / "f.html")


def legend_label(v: dict) -> str:
    """The legend row the page should show for report entry ``v`` (JS Math.round: half up)."""
    minutes = int(v["estimated_duration_s"] / 60 + 0.5)
    parts = f" in {v['mission_parts']} parts" if v["mission_parts"] > 1 else ""
    text = f"vehicle {v['vehicle']}: {v['waypoint_count']} waypoints{parts}, about {minutes} min"
    if v["launch_delay_s"] > 0:
        text += f", launch +{int(v['launch_delay_s'] + 0.5)} s"
    return text


def test_the_page_carries_each_vehicle_as_planned(fleet):
    data, report = fleet.data, fleet.report
    assert [v["number"] for v in data["vehicles"]] == list(range(1, N + 1))
    assert [v["colour"] for v in data["vehicles"]] == list(VEHICLE_COLOURS[:N])  # the PNG's colours
    survey = shape(data["survey"]).buffer(1e-7)
    areas = [shape(v["area"]) for v in data["vehicles"]]
    for v, rep, area in zip(data["vehicles"], report["vehicles"], areas):
        k = v["number"]
        # its waypoints are its own file's items with a position, in order; its track starts at the dock
        mine = [x for _, lat, lon, z in fleet.missions[k] if (lat, lon) != (0.0, 0.0) for x in (lat, lon, z)]
        assert [x for w in v["waypoints"] for x in (w["lat"], w["lon"], w["z"])] == pytest.approx(mine, abs=1e-7)
        assert {w["command"] for w in v["waypoints"]} >= {"NAV_WAYPOINT"}
        assert v["track"][0] == pytest.approx([DOCK[1], DOCK[0]]) and v["launch"] == v["track"][0]
        assert not survey.contains(Point(*v["launch"]))
        assert v["waypoint_count"] == rep["waypoint_count"]
        assert v["duration_s"] == pytest.approx(rep["estimated_duration_s"])
        assert v["launch_delay_s"] == pytest.approx(rep["launch_delay_s"])
        assert area.area > 0 and survey.contains(area)
        # most of its waypoints lie in its own area, or within a cell of it where its lane ends run
        # on to the survey's edge and its passes sweep the water there (docs/swath.md); the rest
        # are transits over another's
        cell_deg = 8.0 / (111_320.0 * np.cos(np.radians(DOCK[0])))
        inside = sum(area.buffer(cell_deg).contains(Point(w["lon"], w["lat"])) for w in v["waypoints"])
        assert inside > 0.8 * len(v["waypoints"])
    for i in range(N):  # each cell swept by one vehicle: the areas only touch
        for j in range(i + 1, N):
            assert areas[i].intersection(areas[j]).area < 1e-3 * min(areas[i].area, areas[j].area)
    # the vehicles carry the plan: no track, waypoints or launch of the base layers beside them
    assert data["waypoints"] == [] and data["launch"] is None and len(data["track"]) <= 1
    assert f"{N} vehicles, each in its own colour" in fleet.html


def test_a_vehicle_without_a_duration_is_drawn_without_one(fleet):
    """Duck-typed vehicle layers: ``duration_s`` and ``launch_delay_s`` are optional."""
    from gbnn_mission.export.layers import MapLayers

    @dataclasses.dataclass(frozen=True)
    class Bare:
        number: int
        colour: str
        area: object
        layers: MapLayers

    base = MapLayers("bare", shape(fleet.data["survey"]), (), (), ())
    v = Bare(1, "#123456", shape(fleet.data["vehicles"][0]["area"]), base)
    data = plan_data(base, vehicles=[v])["vehicles"][0]
    assert data["duration_s"] is None and data["launch_delay_s"] == 0.0 and data["waypoint_count"] == 0
    assert "min after the first launch" not in render_html(base, vehicles=[v])


@pytest.mark.browser
def test_fleet_page_draws_each_vehicle_in_its_colour(browser, fleet, tmp_path):
    page, watch = open_page(browser, fleet.path.as_uri(), tiles="offline")
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        view = page.locator("#map").bounding_box()
        for v in fleet.data["vehicles"]:
            k, colour = v["number"], v["colour"]
            track = page.locator(f"path.gbnn-vehicle-track.gbnn-v{k}")
            area = page.locator(f"path.gbnn-vehicle-area.gbnn-v{k}")
            wps = page.locator(f"path.gbnn-vehicle-waypoint.gbnn-v{k}")
            launch = page.locator(f"path.gbnn-vehicle-launch.gbnn-v{k}")
            assert (track.count(), area.count(), launch.count()) == (1, 1, 1), f"vehicle {k}"
            assert track.get_attribute("stroke") == colour and track.get_attribute("fill") == "none"
            assert area.get_attribute("fill") == colour and float(area.get_attribute("fill-opacity")) < 0.5
            assert wps.count() == len(v["waypoints"])
            # every waypoint's fill, read in one call (one call per waypoint took 3-8 s)
            assert set(wps.evaluate_all("els => els.map(e => e.getAttribute('fill'))")) == {colour}
            assert launch.get_attribute("fill") == colour
            # the dock is outside the survey: the fit keeps it in view
            box = launch.bounding_box()
            assert view["y"] <= box["y"] and box["y"] + box["height"] <= view["y"] + view["height"]
        counts = page.evaluate("window.gbnnMap.counts")
        assert [(c["number"], c["colour"], c["track"], c["area"], c["launch"]) for c in counts["vehicles"]] == \
            [(v["number"], v["colour"], 1, 1, 1) for v in fleet.data["vehicles"]]
        # no grey one-vehicle layers under the fleet's
        assert page.locator("path.gbnn-track, path.gbnn-waypoint, path.gbnn-launch").count() == 0
        rows = page.locator(".gbnn-legend .gbnn-legend-vehicle")
        assert [rows.nth(i).inner_text() for i in range(rows.count())] == \
            [legend_label(v) for v in fleet.report["vehicles"]]
        swatches = page.evaluate("[...document.querySelectorAll('.gbnn-legend-vehicle span')]"
                                 ".map(s => getComputedStyle(s).backgroundColor)")
        assert swatches == [f"rgb({int(c[1:3], 16)}, {int(c[3:5], 16)}, {int(c[5:7], 16)})"
                            for c in VEHICLE_COLOURS[:N]]
        # three launches from one dock: rings one inside another, vehicle 1 the outer one
        radii = [page.locator(f"path.gbnn-vehicle-launch.gbnn-v{k}").bounding_box()["width"] for k in range(1, N + 1)]
        assert radii == sorted(radii, reverse=True) and len(set(radii)) == N
        page.locator("path.gbnn-vehicle-waypoint.gbnn-v2").nth(3).hover(force=True)
        assert re.fullmatch(r"vehicle 2, part 1 item \d+ \(NAV_WAYPOINT\): -42\.\d{7}, 147\.\d{7}, z -3 m",
                            page.locator(".leaflet-tooltip").last.inner_text())
        page.screenshot(path=str(tmp_path / "fleet.png"))
        assert watch.errors == []
        assert watch.outside == [], "only OSM tiles may be fetched from outside the page"
    finally:
        page.context.close()


@pytest.mark.browser
def test_a_vehicle_hidden_and_shown_again_stays_over_the_survey_under_the_tracks(browser, fleet):
    page, watch = open_page(browser, fleet.path.as_uri())
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        page.locator(".leaflet-control-layers").hover()
        box = page.locator(".leaflet-control-layers label", has_text="Vehicle 1").locator("input")
        box.uncheck()
        assert page.locator("path.gbnn-v1").count() == 0 and page.locator("path.gbnn-v2").count() > 0
        box.check()
        order = page.evaluate("[...document.querySelectorAll('.leaflet-overlay-pane svg path')]"
                              ".map(p => p.getAttribute('class'))")
        kinds = [next((k for k in ("survey", "vehicle-area", "vehicle-track") if f"gbnn-{k}" in c), None)
                 for c in order]
        last_area = max(i for i, k in enumerate(kinds) if k == "vehicle-area")
        assert kinds.index("survey") < kinds.index("vehicle-area")
        assert last_area < kinds.index("vehicle-track"), "an area drawn over a track"
        assert page.locator("path.gbnn-vehicle-track.gbnn-v1").count() == 1
        label = page.evaluate("GbnnMap.vehicleLabel({number: 4, waypoint_count: 3, parts: 2, "
                              "duration_s: null, launch_delay_s: 0})")
        assert label == "vehicle 4: 3 waypoints in 2 parts"
        assert watch.errors == [] and watch.outside == []
    finally:
        page.context.close()
