"""Round trips, golden files and third-party readers for .waypoints and .plan."""

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from gbnn_mission.errors import GBNNMissionError, InputError, MissionError
from gbnn_mission.export import read_mission
from gbnn_mission.export.qgc_plan import parse_plan, read_plan
from gbnn_mission.export.waypoints import (
    parse_waypoints,
    read_waypoints,
    render_waypoints,
)
from tests.checkers import check_mission_seq
from tests.export.golden_case import GOLDEN, golden_outputs

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gen")
    plan, files = golden_outputs(folder)
    for p, text in files.items():
        p.write_text(text)
    return plan, files


def test_writer_reproduces_the_golden_files(generated):
    _, files = generated
    assert len(files) == 6  # 3 parts x 2 formats
    for path, text in files.items():
        assert (GOLDEN / path.name).read_text() == text, f"{path.name} differs from the golden file"


def test_round_trip(generated):
    plan, files = generated
    for k, m in enumerate(plan.missions, start=1):
        for ext in ("waypoints", "plan"):
            path = next(p for p in files if p.name == f"harbour.part{k}.{ext}")
            back = read_mission(path)
            check_mission_seq(back)
            assert len(back) == len(m)
            for a, b in zip(m.items, back.items):
                assert (a.frame, a.command, a.x, a.y) == (b.frame, b.command, b.x, b.y)
                assert (a.param1, a.param2, a.param3, a.param4, a.z) == \
                       pytest.approx((b.param1, b.param2, b.param3, b.param4, b.z))


@pytest.mark.parametrize("part", [1, 2, 3])
def test_pymavlink_loads_the_golden_waypoints(part):
    path = GOLDEN / f"harbour.part{part}.waypoints"
    ours = read_waypoints(path)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(ours)
    for i, it in enumerate(ours.items):
        w = loader.wp(i)
        assert (w.seq, w.frame, w.command) == (it.seq, it.frame, it.command)
        assert abs(w.x - it.lat) <= 1e-7 and abs(w.y - it.lon) <= 1e-7
        assert w.z == pytest.approx(it.z)


@pytest.mark.parametrize("part", [1, 2, 3])
def test_mavsdk_imports_the_golden_plan(mission_raw, part):
    ours = read_plan(GOLDEN / f"harbour.part{part}.plan")
    data = mission_raw.import_qgroundcontrol_mission(str(GOLDEN / f"harbour.part{part}.plan"))
    items = data.mission_items
    # MAVSDK puts plannedHomePosition first, as item 0, like our reader
    assert len(items) == len(ours)
    for a, b in zip(ours.items, items):
        assert (a.frame, a.command) == (b.frame, b.command) or a.seq == 0
        assert abs(a.x - b.x) <= 1 and abs(a.y - b.y) <= 1  # 1e-7 degrees
        assert a.z == pytest.approx(b.z)
    assert data.geofence_items and data.rally_items


@pytest.mark.parametrize("part", [1, 2, 3])
def test_mavsdk_imports_the_golden_waypoints(mission_raw, part):
    ours = read_waypoints(GOLDEN / f"harbour.part{part}.waypoints")
    items = mission_raw.import_mission_planner_mission(
        str(GOLDEN / f"harbour.part{part}.waypoints")).mission_items
    # MAVSDK 4.1 inserts its own home item before the file's rows: compare the rows
    rows = items[-len(ours):]
    for a, b in zip(ours.items, rows):
        assert (a.frame, a.command) == (b.frame, b.command)
        assert abs(a.x - b.x) <= 1 and abs(a.y - b.y) <= 1
        assert a.z == pytest.approx(b.z)
        assert (a.param1, a.param2) == pytest.approx((b.param1, b.param2))


def test_fence_in_the_plan():
    doc = json.loads((GOLDEN / "harbour.part1.plan").read_text())
    fence = doc["geoFence"]
    inc = [p for p in fence["polygons"] if p["inclusion"]]
    exc = [p for p in fence["polygons"] if not p["inclusion"]]
    assert len(inc) == 1 and len(exc) == 3  # ship, cable, island
    assert fence["circles"][0]["circle"]["radius"] == 5.0  # the buoy's buffer_m
    assert doc["rallyPoints"]["points"] and doc["mission"]["plannedHomePosition"][:2] == \
        pytest.approx([-42.87953005, 147.33073155], abs=1e-7)


@pytest.mark.parametrize("text, match", [
    ("", "not 'QGC WPL 110'"),
    ("QGC WPL 110\n", "no items"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t0\n", "11 columns"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t91\t2\t0\t1\n", "out of range"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tx\t2\t0\t1\n", "not a number"),
    ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t1\t2\t0\t1\n", "seq must run 0"),
])
def test_bad_waypoints(text, match):
    with pytest.raises(MissionError, match=match):
        parse_waypoints(text, name="x.waypoints")


@pytest.mark.parametrize("doc, match", [
    ({"fileType": "Plan"}, "no \"mission\""),
    ({"fileType": "Plan", "mission": {"items": [], "plannedHomePosition": [1, 2]}}, "expected \\[lat"),
    ({"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem"}],
                                      "plannedHomePosition": [1, 2, 0]}}, "'ComplexItem' items"),
])
def test_bad_plan(doc, match):
    with pytest.raises(MissionError, match=match):
        parse_plan(json.dumps(doc), name="x.plan")


def test_read_mission_dispatch(tmp_path):
    with pytest.raises(InputError, match="unknown mission file extension '.txt'"):
        read_mission(tmp_path / "m.txt")
    with pytest.raises(InputError, match="no such file"):
        read_mission(tmp_path / "m.waypoints")


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(st.one_of(st.integers(-5, 300), st.floats(allow_nan=True), st.text(max_size=3)),
                         min_size=10, max_size=13), max_size=5))
def test_fuzz_waypoints_reader(rows):
    text = "QGC WPL 110\n" + "\n".join("\t".join(str(v) for v in r) for r in rows)
    try:
        m = parse_waypoints(text)
    except GBNNMissionError as err:
        assert str(err)
        return
    check_mission_seq(m)
    text = render_waypoints(m)
    assert render_waypoints(parse_waypoints(text)) == text


@settings(max_examples=200, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=4),
                    lambda k: st.lists(k, max_size=7) | st.dictionaries(st.sampled_from(
                        ["fileType", "mission", "items", "plannedHomePosition", "type", "params",
                         "command", "frame"]), k, max_size=5), max_leaves=25))
def test_fuzz_plan_reader(value):
    if isinstance(value, dict):
        value["fileType"] = "Plan"
    try:
        parse_plan(json.dumps(value))
    except GBNNMissionError as err:
        assert str(err)
