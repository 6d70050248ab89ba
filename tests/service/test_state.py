import numpy as np
import pytest

from gbnn_mission.errors import ServiceError
from gbnn_mission.service.state import StateStore, fingerprint


def test_resume_keeps_everything(tmp_path):
    s = StateStore(tmp_path / "st", "abc")
    assert not s.resumed
    cov = np.zeros((3, 4), bool)
    cov[1, 2] = True
    s.save_covered(cov)
    s.save_obstacles({"type": "FeatureCollection", "features": []})
    s.save_mission(3, {"items": []})
    s.append_event({"kind": "x"})
    s.append_track([(1.0, 8.5, 47.3, 2.0)])
    s2 = StateStore(tmp_path / "st", "abc")
    assert s2.resumed and s2.meta["mission_version"] == 3
    assert np.array_equal(s2.load_covered((3, 4)), cov)
    assert s2.load_obstacles()["type"] == "FeatureCollection"
    assert s2.load_mission(3) == {"items": []} and s2.events()[-1]["kind"] == "x"
    assert s2.load_track() == [[1.0, 8.5, 47.3, 2.0]]


def test_other_survey_is_refused(tmp_path):
    StateStore(tmp_path / "st", "abc")
    with pytest.raises(ServiceError, match="belongs to another survey"):
        StateStore(tmp_path / "st", "def")


def test_wrong_shape_and_torn_track(tmp_path):
    s = StateStore(tmp_path, "abc")
    s.save_covered(np.zeros((2, 2), bool))
    with pytest.raises(ServiceError, match="does not fit"):
        s.load_covered((3, 3))
    (tmp_path / "track.jsonl").write_text('[1, 2, 3, 4]\n[5, 6, 7')
    assert s.load_track() == [[1, 2, 3, 4]]


def test_fingerprint_changes_with_input():
    assert fingerprint("a", b"b") != fingerprint("a", b"c")


def test_events_come_from_memory_and_the_file_agrees(tmp_path, monkeypatch):
    # /api/status asks for the last events several times a second: from memory, not by reading
    # the whole log again; what memory no longer holds comes from the file
    from gbnn_mission.service import state
    monkeypatch.setattr(state, "RECENT_EVENTS", 5)
    s = state.StateStore(tmp_path, "fp")
    for k in range(8):
        s.append_event({"t": k, "kind": "k", "message": str(k)})
    monkeypatch.setattr(s, "_read_events", lambda limit: (_ for _ in ()).throw(AssertionError("read the file")))
    assert [e["t"] for e in s.events(3)] == [5, 6, 7]
    monkeypatch.undo()
    monkeypatch.setattr(state, "RECENT_EVENTS", 5)
    assert [e["t"] for e in s.events(8)] == list(range(8))  # beyond memory: the file
    again = state.StateStore(tmp_path, "fp")  # a restarted service: the newest from the file
    assert [e["t"] for e in again.events(5)] == [3, 4, 5, 6, 7]
