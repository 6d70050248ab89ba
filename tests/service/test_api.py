"""The HTTP API (FastAPI's TestClient: no socket needed) on a service that is not connected."""

from __future__ import annotations

import json
import re

import pytest

from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from tests.service.conftest import polygon_feature

TOKEN = "0123456789abcdef-token"


@pytest.fixture
def service(tmp_path, survey_file):
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
        "vehicle": {"connect": "tcpout://127.0.0.1:9"},
        "service": {"state_dir": str(tmp_path / "state"), "max_body_bytes": 5000},
    })
    return Service(cfg)


def client(service, token=None):
    # imported here, not at collection: fastapi costs about 0.5-1 s of CPU in every test worker
    from fastapi.testclient import TestClient

    from gbnn_mission.service.api import create_app
    # the service's own address and a JSON body, as the live page and curl send them
    # (test_api_security.py: what else is refused)
    return TestClient(create_app(service, token=token, max_body_bytes=service.cfg.service.max_body_bytes),
                      base_url="http://127.0.0.1:8765", headers={"Content-Type": "application/json"})


def test_views_and_obstacle_round_trip(service):
    c = client(service)
    assert c.get("/api/status").json()["navigable_cells"] == 60
    page = c.get("/").text
    refs = re.findall(r'(?:src|href)="([^"]+)"', page.split("<body>")[0])
    assert refs and all(r.startswith("/static/") and c.get(r).status_code == 200 for r in refs)  # no CDN
    assert c.get("/static/..%2F..%2Fpyproject.toml").status_code == 404 and c.get("/static/service.html").status_code == 404
    assert c.get("/api/survey.geojson").json()["features"][0]["properties"]["kind"] == "survey"
    r = c.post("/api/obstacles", content=json.dumps(polygon_feature(10, 10, 20, 20, id="a", buffer_m=1)))
    assert r.status_code == 202 and r.json() == {"ids": ["a"]}
    assert c.get("/api/obstacles.geojson").json()["features"][0]["id"] == "a"
    assert c.get("/api/status").json()["navigable_cells"] < 60
    assert c.delete("/api/obstacles/a").status_code == 202
    assert c.delete("/api/obstacles/a").status_code == 404
    assert c.get("/api/status").json()["navigable_cells"] == 60
    for path in ("/api/mission", "/api/mission.geojson", "/api/covered.geojson", "/api/track.geojson"):
        assert c.get(path).status_code == 200


@pytest.mark.parametrize("body, words", [
    ("{not json", "invalid JSON"),
    ('{"type": "Point"}', 'has no "coordinates"'),
    (json.dumps({"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [500000, 5200000]}}),
     "projected metres"),
    (json.dumps({"type": "FeatureCollection", "features": []}), "no obstacle geometry"),
    (json.dumps(polygon_feature(0, 0, 5, 5, id="../../etc/passwd")), "obstacle id"),
])
def test_malformed_geojson_is_a_clear_422(service, body, words):
    r = client(service).post("/api/obstacles", content=body)
    assert r.status_code == 422 and words in r.json()["error"], r.json()
    assert not len(service.obstacles)


def test_oversized_and_non_utf8_bodies(service):
    c = client(service)
    r = c.post("/api/obstacles", content=b"x" * 6000)
    assert r.status_code == 413
    r = c.post("/api/obstacles", content=(b"y" * 1000 for _ in range(6)))  # chunked, no length
    assert r.status_code == 413
    assert c.post("/api/obstacles", content=b"\xff\xfe").status_code == 400


def test_token_is_required_on_every_api_request_when_set(service):
    c = client(service, token=TOKEN)
    # the live page and its scripts hold no survey data: a browser loads them, then sends the token
    assert c.get("/").status_code == 200 and c.get("/static/gbnnmap.js").status_code == 200
    assert c.post("/").status_code in (401, 405) and c.get("/static/nothing.js").status_code == 404
    for method, path in [("get", "/api/status"), ("get", "/api/survey.geojson"), ("post", "/api/obstacles"),
                         ("delete", "/api/obstacles/x"), ("get", "/api/nothing")]:
        assert getattr(c, method)(path).status_code == 401
        r = getattr(c, method)(path, headers={"Authorization": "Bearer wrong-token-value"})
        assert r.status_code == 401
    ok = c.get("/api/status", headers={"Authorization": f"Bearer {TOKEN}"})
    assert ok.status_code == 200


def test_ids_in_urls_are_checked(service):
    assert client(service).delete("/api/obstacles/bad%20id").status_code == 400
