"""The service's live page in a real headless chromium (tests/report/browser.py; skipped with
the reason when it is absent), against the service running the mock vehicle: the map draws the
survey, the vehicle moves on it, the covered cells grow, and a posted obstacle appears."""

from __future__ import annotations

import json
import math

import pytest

from gbnn_mission.service.runner import Service
from tests.report.browser import browser, open_page  # noqa: F401 (fixture)
from tests.service.conftest import make_config, offset, polygon_feature

pytestmark = pytest.mark.browser


def test_live_page_shows_the_vehicle_moving_and_the_obstacles(browser, tmp_path, survey_file, mock):  # noqa: F811
    service = Service(make_config(tmp_path, survey_file, mock))
    page = None
    try:
        service.start()
        page, watch = open_page(browser, f"http://127.0.0.1:{service.api_port}/", tiles="offline")
        page.wait_for_function("window.gbnnLive.vehicle !== null && window.gbnnLive.counts.remainder > 0")
        assert page.locator(".gbnn-vehicle-icon path.gbnn-vehicle").count() == 1
        assert page.locator("path.gbnn-survey").count() == 1
        assert page.locator("path.gbnn-remainder").count() == 1
        # where the page puts the vehicle and where its marker is on screen, read together
        where = """() => { const r = document.querySelector('.gbnn-vehicle-icon').getBoundingClientRect();
                           return [window.gbnnLive.vehicle, [r.x, r.y]]; }"""
        first, at = page.evaluate(where)
        # the marker follows the vehicle: 10 m on, in the page and on screen
        page.wait_for_function(
            "([lat, lon]) => { const v = window.gbnnLive.vehicle; return Math.hypot((v[0] - lat) * 111320,"
            " (v[1] - lon) * 111320 * Math.cos(lat * Math.PI / 180)) > 10; }", arg=first, timeout=20_000)
        _, now = page.evaluate(where)
        assert math.hypot(now[0] - at[0], now[1] - at[1]) > 3, "the marker moved on screen"
        view = page.locator("#map").bounding_box()
        assert view["x"] <= now[0] <= view["x"] + view["width"] and view["y"] <= now[1] <= view["y"] + view["height"]
        page.wait_for_function("window.gbnnLive.counts.covered > 0")
        assert page.locator("path.gbnn-covered").count() >= 1
        service.add_obstacles(json.dumps(polygon_feature(30, 60, 40, 70, id="boat", buffer_m=2.0)), source="api")
        page.wait_for_function("document.querySelectorAll('path.gbnn-raw').length === 1")
        page.locator("path.gbnn-raw").hover(force=True)
        assert page.locator(".leaflet-tooltip").last.inner_text() == "obstacle boat, clearance 2 m, from api"
        buoy = {"type": "Feature", "properties": {"id": "buoy", "buffer_m": 4.0},
                "geometry": {"type": "Point", "coordinates": list(offset(10, 80))}}
        service.add_obstacles(json.dumps(buoy), source="api")
        page.wait_for_function("document.querySelectorAll('path.gbnn-raw').length === 2")
        ring = page.locator("path.gbnn-grown").bounding_box()  # the buoy's clearance: 8 m across
        m_per_px = page.evaluate("map.distance(map.containerPointToLatLng([0, 0]), map.containerPointToLatLng([100, 0])) / 100")
        assert ring["width"] * m_per_px == pytest.approx(8.0, abs=1.0)
        page.screenshot(path=str(tmp_path / "live.png"))
        assert page.evaluate("window.gbnnLive.errors") == 0
        assert watch.errors == [] and watch.outside == []
        assert watch.tiles and len(watch.tile_errors) == len(watch.tiles)
    finally:
        if page is not None:
            page.context.close()
        service.stop()


#: the page is drawn from the API once it has the token, whatever the vehicle does meanwhile
DRAWN = "window.gbnnLive.refreshes > 0 && document.querySelectorAll('path.gbnn-survey').length === 1"


# at 5x the survey outlasts the test: at 50x a clean clone's run finished it before the second
# page had the token, and there was no remainder left to draw
@pytest.mark.parametrize("mock", [5.0], indirect=True)
def test_live_page_with_a_token_sends_it_from_the_address_or_asks_for_it(browser, tmp_path, survey_file, mock):  # noqa: F811
    token = "live-page-token-0123456789"
    service = Service(make_config(tmp_path, survey_file, mock, token=token))
    contexts = []
    try:
        service.start()
        url = f"http://127.0.0.1:{service.api_port}/"
        page, watch = open_page(browser, url + "#token=" + token, tiles="offline")
        contexts.append(page.context)
        page.wait_for_function(DRAWN + " && window.gbnnLive.vehicle !== null")
        assert page.evaluate("location.hash") == "", "the token is taken off the address bar"
        assert page.locator("#token-form").is_hidden()
        assert page.evaluate("window.gbnnLive.errors") == 0 and watch.errors == []
        # a new tab without it: the page loads, the API answers 401, the page asks for the token
        asked, watch2 = open_page(browser, url, tiles="offline")
        contexts.append(asked.context)
        asked.wait_for_selector("#token-form", state="visible")
        assert asked.evaluate("window.gbnnLive.refreshes") == 0
        asked.fill("#token", token)
        asked.click("#token-form button")
        asked.wait_for_function(DRAWN + " && window.gbnnLive.vehicle !== null")
        assert asked.locator("#token-form").is_hidden()
        assert all("401" in e for e in watch2.errors), watch2.errors  # only the requests before the token
    finally:
        for c in contexts:
            c.close()
        service.stop()


def test_live_page_shows_each_vehicle_of_a_fleet_in_its_colour(browser, tmp_path, survey_file):  # noqa: F811
    from gbnn_mission.service.config import ServiceConfig
    from gbnn_mission.service.runner import Service
    from sitl.mock_vehicle import MockVehicle
    mocks, service, page = {}, None, None
    try:
        for name, east in (("red", 0.0), ("blue", 80.0)):
            lon, lat = offset(0, east)
            mocks[name] = MockVehicle(speedup=10.0, home=(lat, lon, 0.0)).start()
        service = Service(ServiceConfig.from_dict({
            "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
            "mission": {"depth_m": 2.0, "speed_m_s": 2.0},
            "vehicle": [{"name": n, "connect": m.url, "timeout_s": 10.0, "heartbeat_hz": 5.0} for n, m in mocks.items()],
            "fleet": {"silent_s": 1.0, "rejoin_s": 1.0, "reconnect_s": 0.3, "separation_m": 5.0},
            "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.2}}))
        service.start()
        page, watch = open_page(browser, f"http://127.0.0.1:{service.api_port}/")
        page.wait_for_function("Object.keys(window.gbnnLive.vehicles).length === 2"
                               " && window.gbnnLive.counts.remainder === 2")
        first = page.evaluate("window.gbnnLive.vehicles")
        fills = page.locator(".gbnn-vehicle-icon path.gbnn-vehicle").evaluate_all("ps => ps.map(p => p.getAttribute('fill'))")
        colours = {v["name"]: v["colour"] for v in service.status()["vehicles"]}
        assert sorted(fills) == sorted(colours.values()) and len(set(fills)) == 2
        strokes = page.locator("path.gbnn-remainder").evaluate_all("ps => ps.map(p => p.getAttribute('stroke'))")
        assert sorted(strokes) == sorted(colours.values())
        page.wait_for_function(
            """(first) => Object.entries(first).every(([n, [lat, lon]]) => { const v = window.gbnnLive.vehicles[n];
                 return Math.hypot((v[0] - lat) * 111320, (v[1] - lon) * 75000) > 5; })""", arg=first, timeout=20_000)
        page.screenshot(path=str(tmp_path / "fleet.png"))
        assert watch.errors == [] and watch.outside == [] and page.evaluate("window.gbnnLive.errors") == 0
    finally:
        if page is not None:
            page.context.close()
        if service is not None:
            service.stop()
        for m in mocks.values():
            m.stop()


@pytest.mark.parametrize("mock", [5.0], indirect=True)
def test_live_page_shows_a_lost_link_in_red(browser, tmp_path, survey_file, mock):  # noqa: F811
    service = Service(make_config(tmp_path, survey_file, mock))
    page = None
    try:
        service.start()
        page, watch = open_page(browser, f"http://127.0.0.1:{service.api_port}/", tiles="offline")
        page.wait_for_function(DRAWN)
        assert page.locator("#link-alert").is_hidden()
        mock.stop()  # the vehicle is gone: within the 3 s link timeout and a refresh, the page says so
        page.wait_for_function("!document.getElementById('link-alert').hidden", timeout=10_000)
        text = page.locator("#link-alert").inner_text()
        assert text.startswith("LINK LOST") and "last ones heard" in text
        assert page.locator("#link-alert").evaluate("e => getComputedStyle(e).backgroundColor") == "rgb(176, 0, 32)"
        page.screenshot(path=str(tmp_path / "link-lost.png"))
    finally:
        if page is not None:
            page.context.close()
        service.stop()
