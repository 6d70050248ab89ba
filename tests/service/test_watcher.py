import json

from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from gbnn_mission.service.watcher import FolderWatcher
from tests.service.conftest import polygon_feature


def test_files_add_replace_and_remove_their_obstacles(tmp_path, survey_file):
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey_file), "cell_size_m": 10.0, "lane_angle": 0.0},
        "vehicle": {"connect": "tcpout://127.0.0.1:9"},
        "service": {"state_dir": str(tmp_path / "state"), "watch_dir": str(tmp_path / "in")},
    })
    s = Service(cfg)
    d = tmp_path / "in"
    d.mkdir()
    w = FolderWatcher(s, d, 1.0)
    (d / "boat one.geojson").write_text(json.dumps(polygon_feature(10, 10, 20, 20, id="b", buffer_m=1)))
    w.scan()
    assert list(s.obstacles.items) == ["boat_one.b"] and s._dirty
    n1 = s.free().sum()
    (d / "boat one.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        polygon_feature(30, 30, 40, 60, id="b"), polygon_feature(0, 70, 5, 75, id="c")]}))
    w.scan()
    assert sorted(s.obstacles.items) == ["boat_one.b", "boat_one.c"] and s.free().sum() < n1
    (d / "broken.geojson").write_text("{nope")
    w.scan()
    assert any(e["kind"] == "watch-error" and "broken.geojson" in e["message"] for e in s.store.events())
    assert len(s.obstacles) == 2
    (d / "boat one.geojson").unlink()
    w.scan()
    assert not len(s.obstacles) and s.free().sum() == 60
    # restart: the obstacles file in the state folder brings them back
    (d / "x.geojson").write_text(json.dumps(polygon_feature(10, 10, 20, 20, id="k")))
    w.scan()
    s2 = Service(cfg)
    assert list(s2.obstacles.items) == ["x.k"] and s2.store.resumed
