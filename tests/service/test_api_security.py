"""The HTTP API against web pages on the operator's machine (issue 22): cross-site writes, DNS
rebinding, implausible obstacles, deep JSON, the watched folder's bad files, and TLS.

Most probes go through FastAPI's TestClient (no socket) to a service that is not connected; two
tests run a real service on the mock vehicle, one of them over HTTPS with a self-signed
certificate made here (``openssl``, skipped with the reason when it is absent)."""

from __future__ import annotations

import json
import shutil
import ssl
import subprocess
import threading
import time

import pytest

from gbnn_mission.errors import InputError
from gbnn_mission.replan import obstacles as obs
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from gbnn_mission.service.watcher import FolderWatcher
from tests.service.conftest import make_config, polygon_feature, sim_sleep

OWN = "http://127.0.0.1:8765"  # the address the TestClient's requests are made to
JSON = {"Content-Type": "application/json"}
#: about 16,000 km from the survey (near Zurich): the South Pacific
FAR = {"type": "Feature", "properties": {"id": "far", "buffer_m": 1.0},
       "geometry": {"type": "Point", "coordinates": [-171.0, -47.0]}}
DEEP = "[" * 100_000 + "]" * 100_000


def make_service(tmp_path, survey_file, **service) -> Service:
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
        "vehicle": {"connect": "tcpout://127.0.0.1:9"},
        "service": {"state_dir": str(tmp_path / "state"), "max_body_bytes": 1_000_000, **service},
    })
    return Service(cfg)


@pytest.fixture
def service(tmp_path, survey_file):
    return make_service(tmp_path, survey_file)


def client(service, base_url=OWN):
    from fastapi.testclient import TestClient  # not at collection (test_api.py)

    from gbnn_mission.service.api import create_app
    sv = service.cfg.service
    return TestClient(create_app(service, token=sv.token, max_body_bytes=sv.max_body_bytes), base_url=base_url)


def box(id_, **props) -> str:
    return json.dumps(polygon_feature(10, 10, 20, 20, id=id_, **props))


def events(service, kind):
    return [e for e in service.store.events(1000) if e["kind"] == kind]


# -- cross-site writes --------------------------------------------------------------------------

def test_a_write_that_is_not_json_is_415_and_json_or_geojson_is_taken(service):
    c = client(service)
    for kind in (None, "text/plain", "text/plain;charset=UTF-8", "application/x-www-form-urlencoded",
                 "multipart/form-data; boundary=x", "application/json; charset=latin-1", "application/jsonx"):
        r = c.post("/api/obstacles", content=box("a"), headers={} if kind is None else {"Content-Type": kind})
        assert r.status_code == 415, (kind, r.text)
        assert "application/json" in r.json()["error"] and repr(kind) in r.json()["error"]
        assert not len(service.obstacles)
    for kind in ("application/json", "Application/JSON", "application/geo+json",
                 "application/geo+json; charset=utf-8", 'application/json;charset="UTF-8"'):
        r = c.post("/api/obstacles", content=box("a"), headers={"Content-Type": kind})
        assert r.status_code == 202 and r.json() == {"ids": ["a"]}, (kind, r.text)


def test_a_foreign_origin_is_403_and_the_own_or_a_configured_one_is_not(tmp_path, survey_file):
    service = make_service(tmp_path, survey_file, allowed_origins=["https://ops.example:8443/"])
    c = client(service)
    for origin in ("http://evil.example", "null", "http://127.0.0.1:9999", "https://127.0.0.1:8765"):
        r = c.post("/api/obstacles", content=box("a"), headers={**JSON, "Origin": origin})
        assert r.status_code == 403 and repr(origin) in r.json()["error"], (origin, r.text)
        assert "service.allowed_origins" in r.json()["error"]
        assert c.get("/api/status", headers={"Origin": origin}).status_code == 403
    assert not len(service.obstacles)
    assert c.post("/api/obstacles", content=box("a"), headers={**JSON, "Origin": OWN}).status_code == 202
    assert c.delete("/api/obstacles/a", headers={"Origin": "http://evil.example"}).status_code == 403
    assert list(service.obstacles.items) == ["a"]
    ops = {**JSON, "Origin": "https://ops.example:8443"}
    assert c.post("/api/obstacles", content=box("b"), headers=ops).status_code == 202
    assert c.post("/api/obstacles", content=box("c"), headers=JSON).status_code == 202  # curl sends no Origin
    assert c.delete("/api/obstacles/a", headers={"Origin": OWN}).status_code == 202


# -- DNS rebinding -------------------------------------------------------------------------------

def test_a_rebinding_host_is_421_on_reads_and_deletes(service):
    c = client(service)
    assert c.post("/api/obstacles", content=box("a"), headers=JSON).status_code == 202
    evil = {"Host": "evil.example:8765"}
    for method, path in [("get", "/api/status"), ("get", "/api/mission"), ("get", "/api/obstacles.geojson"),
                         ("delete", "/api/obstacles/a"), ("get", "/")]:
        r = getattr(c, method)(path, headers=evil)
        assert r.status_code == 421, (path, r.text)
        assert "'evil.example:8765'" in r.json()["error"] and "service.allowed_hosts" in r.json()["error"]
    assert c.post("/api/obstacles", content=box("b"), headers={**JSON, **evil}).status_code == 421
    assert list(service.obstacles.items) == ["a"]
    for host in ("127.0.0.1:8765", "localhost:8765", "LOCALHOST", "[::1]:8765", "localhost.:8765"):
        assert c.get("/api/status", headers={"Host": host}).status_code == 200, host


def test_configured_host_names_and_an_all_addresses_bind(tmp_path, survey_file):
    named = make_service(tmp_path, survey_file, allowed_hosts=["Survey-PC.local"])
    assert client(named).get("/api/status", headers={"Host": "survey-pc.local:8765"}).status_code == 200
    assert client(named).get("/api/status", headers={"Host": "survey-pc.evil:8765"}).status_code == 421
    token = "0123456789abcdef-token"
    wide = make_service(tmp_path / "w", survey_file, host="0.0.0.0", token=token)
    auth = {"Authorization": f"Bearer {token}"}
    # bound to every address: asked by address it answers (no name, no rebinding), by a name not
    assert client(wide).get("/api/status", headers={**auth, "Host": "192.168.1.7:8765"}).status_code == 200
    assert client(wide).get("/api/status", headers={**auth, "Host": "evil.example:8765"}).status_code == 421
    with pytest.raises(InputError, match="service.allowed_hosts"):
        make_service(tmp_path / "x", survey_file, allowed_hosts=["http://a.example:80"])
    with pytest.raises(InputError, match="service.allowed_origins"):
        make_service(tmp_path / "y", survey_file, allowed_origins=["http://a.example/path"])


# -- plausibility --------------------------------------------------------------------------------

def test_a_huge_buffer_is_422_naming_the_feature_and_the_limit(service):
    limit = obs.default_max_buffer_m(service.grid)
    assert 14.5 < limit < 15.5  # a quarter of the 60 m x 100 m survey's smaller extent
    c = client(service)
    r = c.post("/api/obstacles", content=box("wall", buffer_m=1e6, name="quay"), headers=JSON)
    assert r.status_code == 422
    msg = r.json()["error"]
    assert "api, feature 0 ('quay')" in msg and "'wall'" in msg and "buffer_m 1e+06 m" in msg, msg
    assert f"{limit:g} m" in msg and "service.max_buffer_m" in msg, msg
    assert not len(service.obstacles) and not service._dirty
    st = c.get("/api/status").json()
    assert st["navigable_cells"] == 60 and st["state"] == "starting"
    assert c.post("/api/obstacles", content=box("ok", buffer_m=limit - 0.1), headers=JSON).status_code == 202


def test_max_buffer_m_is_configurable(tmp_path, survey_file):
    c = client(make_service(tmp_path, survey_file, max_buffer_m=4.0))
    r = c.post("/api/obstacles", content=box("a", buffer_m=5), headers=JSON)
    assert r.status_code == 422 and "over the 4 m" in r.json()["error"], r.text
    assert c.post("/api/obstacles", content=box("a", buffer_m=4), headers=JSON).status_code == 202


@pytest.mark.parametrize("value", ["5", True, [5], {"m": 5}])
def test_buffer_m_must_be_a_json_number(service, value):
    r = client(service).post("/api/obstacles", content=box("a", buffer_m=value), headers=JSON)
    assert r.status_code == 422, r.text
    assert f"buffer_m {json.dumps(value)} is not a JSON number" in r.json()["error"], r.text
    assert not len(service.obstacles)


def test_an_obstacle_far_outside_the_survey_is_stored_without_a_replan(service):
    c = client(service)
    r = c.post("/api/obstacles", content=json.dumps(FAR), headers=JSON)
    assert r.status_code == 202 and r.json() == {"ids": ["far"]}
    assert list(service.obstacles.items) == ["far"] and not service._dirty  # nothing for the loop to do
    ev = events(service, "obstacles")[-1]
    assert "wholly outside the survey area" in ev["message"] and "no replan" in ev["message"]
    assert ev["outside"] == ["far"]
    assert service.store.load_obstacles()["features"][0]["id"] == "far"  # stored
    assert c.delete("/api/obstacles/far").status_code == 202 and not service._dirty
    # one inside with it: a replan as before
    both = {"type": "FeatureCollection", "features": [FAR, polygon_feature(10, 10, 20, 20, id="in")]}
    assert c.post("/api/obstacles", content=json.dumps(both), headers=JSON).status_code == 202
    assert service._dirty


def test_the_number_of_obstacles_is_capped(tmp_path, survey_file):
    service = make_service(tmp_path, survey_file, max_obstacles=3)
    c = client(service)

    def layer(*ids):
        return json.dumps({"type": "FeatureCollection", "features": [
            polygon_feature(10, 10 + 5 * k, 12, 12 + 5 * k, id=i) for k, i in enumerate(ids)]})
    r = c.post("/api/obstacles", content=layer("a", "b", "c", "d"), headers=JSON)
    assert r.status_code == 422
    assert "would make 4 obstacles, over the 3 allowed (service.max_obstacles)" in r.json()["error"]
    assert not len(service.obstacles)
    assert c.post("/api/obstacles", content=layer("a", "b", "c"), headers=JSON).status_code == 202
    assert c.post("/api/obstacles", content=layer("d"), headers=JSON).status_code == 422
    assert c.post("/api/obstacles", content=layer("c"), headers=JSON).status_code == 202  # replaced: still 3
    assert c.delete("/api/obstacles/a").status_code == 202
    assert c.post("/api/obstacles", content=layer("d"), headers=JSON).status_code == 202
    assert sorted(service.obstacles.items) == ["b", "c", "d"]
    # the watched folder's files count too
    d = tmp_path / "in"
    d.mkdir()
    (d / "more.geojson").write_text(layer("e"))
    FolderWatcher(service, d, 1.0).scan()
    ev = events(service, "watch-error")[-1]
    assert ev["file"] == "more.geojson" and "service.max_obstacles" in ev["message"]
    assert sorted(service.obstacles.items) == ["b", "c", "d"]


def test_obstacles_that_wall_off_everything_are_not_a_survey_done_at_100_percent(service):
    covered = service.vehicles[0].tracker.covered
    covered[:3, :] = True  # the vehicle had covered these cells: 30 of 60
    c = client(service)
    r = c.post("/api/obstacles", content=json.dumps(polygon_feature(-10, -10, 60, 100, id="closed", buffer_m=0)),
               headers=JSON)
    assert r.status_code == 202
    st = c.get("/api/status").json()
    assert st["navigable_cells"] == 0 and st["reachable_cells"] == 0
    assert st["coverage_rate"] == pytest.approx(0.5)  # the survey's share covered, not 1.0
    ev = events(service, "no-navigable-cell")[-1]
    assert "none of the survey's 60 navigable cells" in ev["message"] and "50.0%" in ev["message"]


def test_a_fleet_takes_the_same_limits(tmp_path, survey_file):
    from gbnn_mission.service.runner import Service
    service = Service(ServiceConfig.from_dict({
        "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
        "vehicle": [{"connect": f"tcpout://127.0.0.1:{9 + k}"} for k in range(2)],
        "service": {"state_dir": str(tmp_path / "state"), "max_obstacles": 2},
    }))  # not started: nothing connects
    try:
        c = client(service)
        assert c.post("/api/obstacles", content=box("a", buffer_m=1e6), headers=JSON).status_code == 422
        assert c.post("/api/obstacles", content=box("a", buffer_m="5"), headers=JSON).status_code == 422
        assert c.post("/api/obstacles", content=json.dumps(FAR), headers=JSON).status_code == 202
        assert not service._dirty and events(service, "obstacles")[-1]["outside"] == ["far"]
        r = c.post("/api/obstacles", content=json.dumps(polygon_feature(-10, -10, 60, 100, id="all")), headers=JSON)
        assert r.status_code == 202 and service._dirty
        st = c.get("/api/status").json()
        assert st["navigable_cells"] == 0 and st["coverage_rate"] == 0.0  # nothing covered, not 100 %
        assert events(service, "no-navigable-cell")
        assert c.post("/api/obstacles", content=box("b"), headers=JSON).status_code == 422  # a third
    finally:
        service.stop()


# -- deep JSON -----------------------------------------------------------------------------------

def test_deeply_nested_json_is_400_not_a_recursion_error(service):
    c = client(service)
    r = c.post("/api/obstacles", content=DEEP, headers=JSON)
    assert r.status_code == 400 and "nested 100000 deep" in r.json()["error"], r.text
    inside = '{"type": "Feature", "properties": {"x": ' + "[" * 5000 + "]" * 5000 + '}, "geometry": null}'
    r = c.post("/api/obstacles", content=inside, headers=JSON)
    assert r.status_code == 400 and "deeper than the 64 levels allowed" in r.json()["error"], r.text
    assert not len(service.obstacles)


def test_the_watcher_survives_bad_files_and_loads_later_valid_ones(service, tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    (d / "deep.geojson").write_text(DEEP)
    (d / "latin1.geojson").write_bytes(b'{"type": "Feature", "properties": {"name": "\xe9"}}')
    (d / "boom.geojson").write_text(box("boom"))
    real = service.replace_source

    def replace_source(source, layer):  # a fault of ours on one file (not an InputError)
        if source == "folder:boom.geojson":
            raise RuntimeError("a bug")
        real(source, layer)
    service.replace_source = replace_source
    w = FolderWatcher(service, d, 0.02)
    t = threading.Thread(target=w.run, daemon=True)
    t.start()
    try:
        end = time.monotonic() + 10
        while len(events(service, "watch-error")) < 3 and time.monotonic() < end:
            time.sleep(0.02)
        (d / "good.geojson").write_text(box("g"))
        while "good.g" not in service.obstacles.items and time.monotonic() < end:
            time.sleep(0.02)
        assert "good.g" in service.obstacles.items, events(service, "watch-error")
        time.sleep(0.1)  # more passes over the bad files
        assert t.is_alive()
    finally:
        service._stop.set()
        t.join(5)
    errors = {e["file"]: e["message"] for e in events(service, "watch-error")}
    assert len(events(service, "watch-error")) == 3, "each bad file is reported once"
    assert "nested 100000 deep" in errors["deep.geojson"] and "deep.geojson" in errors["deep.geojson"]
    assert "latin1.geojson" in errors["latin1.geojson"] and "UnicodeDecodeError" in errors["latin1.geojson"]
    assert "RuntimeError: a bug" in errors["boom.geojson"] and "previous obstacles are kept" in errors["boom.geojson"]


# -- through a real service on the mock vehicle --------------------------------------------------

def test_a_running_service_refuses_the_probes_and_keeps_its_mission(tmp_path, survey_file, mock):
    import httpx
    service = Service(make_config(tmp_path, survey_file, mock, speed_m_s=1.0))
    try:
        service.start()
        url = f"http://127.0.0.1:{service.api_port}"
        assert service.state == "running" and service.vehicles[0].current.version == 1
        with httpx.Client(base_url=url, timeout=10) as c:
            evil = {"Host": f"evil.example:{service.api_port}"}
            assert c.get("/api/status", headers=evil).status_code == 421
            assert c.post("/api/obstacles", content=box("x"), headers={"Content-Type": "text/plain"}).status_code == 415
            foreign = {**JSON, "Origin": "http://evil.example"}
            assert c.post("/api/obstacles", content=box("x"), headers=foreign).status_code == 403
            assert c.post("/api/obstacles", content=box("x", buffer_m=1e6), headers=JSON).status_code == 422
            assert c.post("/api/obstacles", content=DEEP, headers=JSON).status_code == 400
            assert not len(service.obstacles)
            n = len(service.store.events(1000))
            assert c.post("/api/obstacles", content=json.dumps(FAR), headers=JSON).status_code == 202
            sim_sleep(mock, 5.0)
            later = service.store.events(1000)[n:]
            kinds = {e["kind"] for e in later}
            assert not kinds & {"mission", "kept", "handoff-failed", "plan-failed", "error"}, later  # no replan
            assert [e["outside"] for e in later if e["kind"] == "obstacles"] == [["far"]], later
            st = c.get("/api/status").json()
            assert st["state"] == "running" and st["mission_version"] == 1 and st["obstacles"] == 1
            assert st["vehicle"]["mode"] == "AUTO", st["vehicle"]
    finally:
        service.stop()


def self_signed(tmp_path):
    """A certificate for 127.0.0.1 and its key (PEM), made with openssl."""
    if shutil.which("openssl") is None:
        pytest.skip("neither the cryptography package nor the openssl command is installed")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                    "-nodes", "-keyout", str(key), "-out", str(cert), "-days", "1", "-subj", "/CN=127.0.0.1",
                    "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
                   check=True, capture_output=True, timeout=30)
    return cert, key


def test_tls_serves_the_page_and_the_api_over_https(tmp_path, survey_file, mock):
    import httpx
    cert, key = self_signed(tmp_path)
    with pytest.raises(InputError, match="service.tls_cert and service.tls_key together"):
        make_config(tmp_path, survey_file, mock, tls_cert=str(cert))
    service = Service(make_config(tmp_path, survey_file, mock, tls_cert=str(cert), tls_key=str(key)))
    assert service.cfg.service.scheme == "https"
    try:
        service.start()
        port = service.api_port
        trust = ssl.create_default_context(cafile=str(cert))
        with httpx.Client(base_url=f"https://127.0.0.1:{port}", verify=trust, timeout=10) as c:
            assert c.get("/").status_code == 200 and "<html" in c.get("/").text.lower()
            assert c.get("/api/status").json()["mission_version"] == 1
            own = {**JSON, "Origin": f"https://127.0.0.1:{port}"}
            assert c.post("/api/obstacles", content=json.dumps(FAR), headers=own).status_code == 202
            plain = {**JSON, "Origin": f"http://127.0.0.1:{port}"}  # another origin: the scheme differs
            assert c.post("/api/obstacles", content=json.dumps(FAR), headers=plain).status_code == 403
        with pytest.raises(httpx.HTTPError):  # no plain HTTP on the port
            httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=5)
    finally:
        service.stop()


def test_a_bad_certificate_is_said_at_start(tmp_path, survey_file):
    from gbnn_mission.service.api import make_server
    (tmp_path / "cert.pem").write_text("not a certificate")
    service = make_service(tmp_path, survey_file, tls_cert=str(tmp_path / "cert.pem"),
                           tls_key=str(tmp_path / "key.pem"))
    with pytest.raises(InputError, match="service.tls_cert .*cert.pem and service.tls_key .*key.pem: cannot be loaded"):
        make_server(service)
