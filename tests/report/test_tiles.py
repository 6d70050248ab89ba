"""The HTML map's basemap: tile URL options (report/tiles.py) and, in a real headless chromium
(tests/report/browser.py), the Referer a page served by ``view`` sends, the notice of a file://
page whose OSM tiles are refused, and ``plan --html-tiles``.

No request leaves the machine: every request of these pages is routed here (``open_routed``):
the page itself (file:// or 127.0.0.1) goes through, tile requests are answered here as each
test says, anything else is refused and recorded.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import pytest

from gbnn_mission.cli import main
from gbnn_mission.errors import InputError
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from gbnn_mission.report.tiles import OSM_TILES, Basemap, check_tile_url
from gbnn_mission.report.webmap import render_html
from tests.cli.test_view import start_view, stop
from tests.conftest import EXAMPLES
from tests.report.browser import LOCAL, TILE, solid_png

NOTICE = "No basemap: OpenStreetMap serves tiles only to pages with a Referer. Open this file with "
OWN = "https://tiles.example.test/base/{z}/{x}/{y}.png"
OWN_TILE = re.compile(r"^https://tiles\.example\.test/base/\d+/\d+/\d+\.png$")


# -- the tile URL options ------------------------------------------------------------------------

@pytest.mark.parametrize("url", [OWN, "http://127.0.0.1:8080/{z}/{x}/{y}.png",
                                 "https://{s}.tile.example.org/{z}/{x}/{-y}{r}.png"])
def test_a_tile_url_template_is_taken(url):
    assert check_tile_url(url) == url
    assert Basemap.from_options(url).url == url


@pytest.mark.parametrize("url, says", [
    ("ftp://tiles.example.org/{z}/{x}/{y}.png", "must start with http:// or https://"),
    ("tiles.example.org/{z}/{x}/{y}.png", "must start with http:// or https://"),
    ("https:///{z}/{x}/{y}.png", "name a host"),
    ("https://tiles.example.org/{z}/{x}.png", "missing {y}"),
    ("https://tiles.example.org/{x}/{y}.png", "missing {z}"),
    ("https://tiles.example.org/{zoom}/{x}/{y}.png", "missing {z}"),
    ("https://tiles.example.org/{z}/{x}/{y}.png?key={apikey}", "unknown placeholder(s) {apikey}"),
])
def test_a_bad_tile_url_is_refused_with_what_to_write(url, says):
    with pytest.raises(InputError) as err:
        check_tile_url(url, option="--html-tiles")
    msg = str(err.value)
    assert says in msg and msg.startswith(f"--html-tiles {url!r}") and "{z}/{x}/{y}" in msg


def test_the_attribution_is_text_and_osm_keeps_its_link():
    osm = Basemap.from_options(None)
    assert osm.url == OSM_TILES and osm.is_osm and 'href="https://www.openstreetmap.org/copyright"' in osm.attribution_html
    own = Basemap.from_options(OWN, "Tiles <b>me</b> & co")
    assert not own.is_osm and own.attribution_html == "Tiles &lt;b&gt;me&lt;/b&gt; &amp; co"
    assert Basemap.from_options(OWN).attribution == "Tiles: tiles.example.test"


def test_plan_refuses_a_bad_tile_url_before_any_work(tmp_path, capsys):
    out = tmp_path / "h.waypoints"
    rc = main(["plan", str(EXAMPLES / "harbour.survey.geojson"), "--cell-size", "8", "--quiet",
               "--out", str(out), "--html", str(tmp_path / "h.html"),
               "--html-tiles", "https://tiles.example.org/{z}/{x}.png"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--html-tiles 'https://tiles.example.org/{z}/{x}.png'" in err and "missing {y}" in err
    assert list(tmp_path.iterdir()) == []


# -- in the browser ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def layers():
    survey = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                              obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1.0)
    return plan_survey(survey, cell_size=8, options=MissionOptions(depth=3)).layers


@dataclass
class Seen:
    """What one page asked for and logged."""

    tiles: list[dict] = field(default_factory=list)   # {"url", "referer"}
    outside: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)    # console errors/warnings but failed tile loads
    tile_errors: int = 0


def open_routed(browser, url: str, answer, *, tile=TILE):
    """A page at ``url``; requests matching ``tile`` are answered by ``answer(route)``, the page's
    own go through, the rest are refused -> (page, Seen). The caller closes ``page.context``."""
    seen = Seen()
    ctx = browser.new_context(viewport={"width": 1000, "height": 700}, service_workers="block")

    def route(r):
        u = r.request.url
        if tile.match(u):
            seen.tiles.append({"url": u, "referer": r.request.headers.get("referer")})
            answer(r)
        elif LOCAL.match(u):
            r.continue_()
        else:
            seen.outside.append(u)
            r.abort("blockedbyclient")

    ctx.route("**/*", route)
    page = ctx.new_page()
    page.set_default_timeout(15_000)

    def on_console(msg):
        if msg.type not in ("error", "warning"):
            return
        where = (msg.location or {}).get("url", "")
        if msg.text.startswith("Failed to load resource") and tile.match(where):
            seen.tile_errors += 1
        else:
            seen.errors.append(f"console {msg.type}: {msg.text} ({where})")

    page.on("console", on_console)
    page.on("pageerror", lambda err: seen.errors.append(f"uncaught: {err}"))
    page.goto(url, wait_until="load")
    return page, seen


PNG = solid_png()


def tiles_ok(r):
    r.fulfill(status=200, content_type="image/png", body=PNG)


def tiles_refused(r):  # as OSM refuses a page without a Referer
    r.fulfill(status=403, content_type="text/plain", body="Referer is required by the tile usage policy")


def tiles_refused_with_an_error_tile(r):  # OSM may answer 403 with an image saying why
    r.fulfill(status=403, content_type="image/png", body=solid_png((200, 60, 60)))


def settled(page) -> dict:
    """The basemap's state once its first view's tiles have all loaded or failed."""
    page.wait_for_function("window.gbnnMap && window.gbnnMap.map.gbnnBasemap.state !== 'loading'")
    return page.evaluate("window.gbnnMap.map.gbnnBasemap")


@pytest.mark.browser
def test_served_by_view_the_tile_requests_carry_a_referer_and_are_drawn(browser, layers, tmp_path):
    f = tmp_path / "harbour.html"
    f.write_text(render_html(layers), encoding="utf-8")
    proc, url = start_view(f, "--duration", "120")
    try:
        origin = re.match(r"http://127\.0\.0\.1:\d+/", url).group(0)
        page, seen = open_routed(browser, url, tiles_ok)
        try:
            state = settled(page)
            assert state["state"] == "ok" and state["loaded"] > 0 and not state["notice"]
            assert page.locator("img.leaflet-tile-loaded").count() == state["loaded"]
            assert page.locator("path.gbnn-survey").count() == 1
            assert seen.tiles and all(t["referer"] == origin for t in seen.tiles), seen.tiles[:3]
            assert page.locator(".gbnn-notice").count() == 0
            assert seen.errors == [] and seen.outside == [] and seen.tile_errors == 0
        finally:
            page.context.close()
    finally:
        stop(proc)


@pytest.mark.browser
@pytest.mark.parametrize("answer", [tiles_refused, tiles_refused_with_an_error_tile], ids=["403", "403-image"])
def test_from_a_file_refused_osm_tiles_show_the_notice(browser, layers, tmp_path, answer):
    f = tmp_path / "harbour.html"
    f.write_text(render_html(layers), encoding="utf-8")
    page, seen = open_routed(browser, f.as_uri(), answer)
    try:
        state = settled(page)
        notice = page.locator(".gbnn-notice")
        notice.wait_for(state="visible")
        assert notice.inner_text() == NOTICE + "gbnn-mission view harbour.html"
        assert state["notice"] and page.locator(".gbnn-notice code").inner_text() == "gbnn-mission view harbour.html"
        # small: inside the map, well under a quarter of it
        box, view = notice.bounding_box(), page.locator("#map").bounding_box()
        assert box["width"] * box["height"] < 0.1 * view["width"] * view["height"]
        assert seen.tiles and all(t["referer"] is None for t in seen.tiles), "a file:// page sends no Referer"
        assert page.locator("path.gbnn-survey").count() == 1 and page.evaluate("window.gbnnMap.counts.waypoints") > 0
        assert seen.errors == [] and seen.outside == []
        if answer is tiles_refused:
            assert state["state"] == "failed" and seen.tile_errors == len(seen.tiles)
    finally:
        page.context.close()


@pytest.mark.browser
def test_over_http_failed_tiles_only_add_a_note_to_the_attribution(browser, layers, tmp_path):
    f = tmp_path / "harbour.html"
    f.write_text(render_html(layers), encoding="utf-8")
    proc, url = start_view(f, "--duration", "120")
    try:
        page, seen = open_routed(browser, url, lambda r: r.abort("internetdisconnected"))
        try:
            assert settled(page)["state"] == "failed"
            attribution = page.locator(".leaflet-control-attribution").inner_text()
            assert "no basemap: the tiles did not load" in attribution and "OpenStreetMap" in attribution
            assert page.locator(".gbnn-notice").count() == 0
            assert seen.errors == [] and seen.outside == []
        finally:
            page.context.close()
    finally:
        stop(proc)


@pytest.mark.browser
def test_html_tiles_changes_the_tile_url_and_attribution(browser, tmp_path, capsys):
    f = tmp_path / "harbour.html"
    rc = main(["plan", str(EXAMPLES / "harbour.survey.geojson"), "--cell-size", "8", "--quiet",
               "--out", str(tmp_path / "h.waypoints"), "--html", str(f),
               "--html-tiles", OWN, "--html-attribution", "Tiles <b>© Example</b>"])
    assert rc == 0, capsys.readouterr().err
    assert "tile.openstreetmap.org" not in f.read_text(encoding="utf-8").split("<script>", 1)[0]
    page, seen = open_routed(browser, f.as_uri(), tiles_ok, tile=OWN_TILE)
    try:
        state = settled(page)
        assert state["url"] == OWN and state["state"] == "ok"
        assert seen.tiles and all(OWN_TILE.match(t["url"]) for t in seen.tiles)
        assert seen.outside == [], "no request to OSM (or anywhere else) with --html-tiles"
        attribution = page.locator(".leaflet-control-attribution").inner_text()
        assert "Tiles <b>© Example</b>" in attribution and page.locator(".leaflet-control-attribution b").count() == 0
        assert "OpenStreetMap" not in attribution
        assert page.locator(".gbnn-notice").count() == 0, "loaded tiles from another server: no notice"
        assert seen.errors == []
    finally:
        page.context.close()
