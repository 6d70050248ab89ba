"""The live page's basemap: ``service.tiles_url`` / ``tiles_attribution`` reach the page."""

from __future__ import annotations

import json
import re
from types import SimpleNamespace

import pytest

from gbnn_mission.errors import InputError
from gbnn_mission.report.tiles import OSM_TILES
from gbnn_mission.service.config import ServiceConfig

BASE = {"survey": {"file": "s.geojson", "cell_size_m": 4}, "vehicle": {"connect": "tcpout://127.0.0.1:5760"}}


def page_of(service_section: dict) -> str:
    from fastapi.testclient import TestClient  # not at collection (test_api.py)

    from gbnn_mission.service.api import create_app
    cfg = ServiceConfig.from_dict({**BASE, "service": service_section})
    client = TestClient(create_app(SimpleNamespace(cfg=cfg), token=None, max_body_bytes=1000),
                        base_url="http://127.0.0.1:8765")  # a Host of the service's own (test_api_security.py)
    r = client.get("/")
    assert r.status_code == 200
    return r.text


def tiles_of(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="gbnn-tiles">(.*?)</script>', page)
    return json.loads(m.group(1))


def test_the_live_page_uses_osm_by_default_and_sends_its_origin():
    page = page_of({})
    assert tiles_of(page)["url"] == OSM_TILES and tiles_of(page)["osm"] is True
    assert '<meta name="referrer" content="strict-origin-when-cross-origin">' in page
    assert '<span id="basemap">© OpenStreetMap contributors</span>' in page


def test_the_live_page_uses_the_configured_tiles_and_attribution_as_text():
    url = "https://tiles.example.test/{z}/{x}/{y}.png"
    page = page_of({"tiles_url": url, "tiles_attribution": "Harbour <b>authority</b>"})
    t = tiles_of(page)
    assert t == {"url": url, "attribution": "Harbour &lt;b&gt;authority&lt;/b&gt;", "osm": False}
    assert '<span id="basemap">Harbour &lt;b&gt;authority&lt;/b&gt;</span>' in page
    assert "tile.openstreetmap.org" not in page


@pytest.mark.parametrize("url, says", [("tiles.example.test/{z}/{x}/{y}.png", "http:// or https://"),
                                        ("https://tiles.example.test/{z}/{y}.png", "missing {x}")])
def test_a_bad_tiles_url_is_refused_by_key(url, says):
    with pytest.raises(InputError, match=r"service\.tiles_url") as err:
        ServiceConfig.from_dict({**BASE, "service": {"tiles_url": url}})
    assert says in str(err.value)
