"""End to end on lake-bay: legs clear on the exported coordinates, coverage, parts."""

import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import shape

from gbnn_mission.export import read_mission
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from tests.checkers import check_legs_clear, check_mission_seq


@pytest.fixture(scope="module")
def lake_bay_4m(shared_scenarios):
    geo = shared_scenarios / "geo"
    s = Survey.from_file(geo / "lake-bay.survey.geojson", obstacles=[geo / "lake-bay.obstacles.geojson"],
                         clearance=2)
    return plan_survey(s, cell_size=4, start_latlon=(47.3030, 8.5530),
                       options=MissionOptions(depth=3, speed=1.0))


def test_lake_bay_coverage_and_report(lake_bay_4m):
    r = lake_bay_4m.report
    assert r["crs"] == "EPSG:32632" and r["cell_size_m"] == 4
    assert r["navigable_coverage_rate"] == 1.0 and r["unreachable_cells"] == 0
    assert r["coverage_rate"] > 0.97  # of the whole survey area, obstacles and clearances included
    assert r["mission_parts"] == len(lake_bay_4m.missions) >= 1
    assert all(n <= 655 for n in r["mission_items"])
    assert r["sweep"] == "lanes" and r["diagonal_moves"] < 0.03 * r["covered_cells"]
    assert r["path_length_m"] <= 1.08 * r["floor_m"]  # survey-grade: within 8% of the floor
    json.dumps(r, allow_nan=False)


def test_lake_bay_legs_clear_on_exported_files(lake_bay_4m, tmp_path, shared_scenarios):
    from gbnn_mission.export import write_outputs
    plan = lake_bay_4m
    written = write_outputs([tmp_path / "lb.waypoints", tmp_path / "lb.plan"], plan.layers, plan.fence)
    for ext in ("waypoints", "plan"):
        parts = [read_mission(p) for p in sorted(written) if p.suffix == f".{ext}"]
        for m in parts:
            check_mission_seq(m)
        survey = shape(json.loads((shared_scenarios / "geo" / "lake-bay.survey.geojson").read_text())
                       ["features"][0]["geometry"])
        keep = [k.geometry for k in plan.layers.keepouts]
        n = check_legs_clear(parts, survey, keep, 32632, launch=plan.launch_latlon)
        assert n == plan.report["waypoint_count"]


def test_split_vs_no_split_and_terrain_frame(shared_scenarios):
    geo = shared_scenarios / "geo"
    s = Survey.from_file(geo / "lake-bay.survey.geojson", obstacles=[geo / "lake-bay.obstacles.geojson"])
    p = plan_survey(s, cell_size=12, options=MissionOptions(altitude=2.0, end="rtl", max_items=100))
    assert len(p.missions) > 1
    wps = [it for m in p.missions for it in m.items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert {it.frame for it in wps} == {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
    # rtl is written as a clear route back to home, then LAND there (ArduSub skips an RTL item)
    last = p.missions[-1].items
    assert last[-1].command == mavlink.MAV_CMD_NAV_LAND
    assert (last[-2].lat, last[-2].lon) == pytest.approx(p.launch_latlon, abs=1e-7)
    keep = [k.geometry for k in p.layers.keepouts]
    check_legs_clear(list(p.missions), s.area, keep, p.grid.epsg, launch=p.launch_latlon)


def _track_item_by_item(grid, missions, launch_latlon):
    """track_metres as it was written before its items were read as arrays."""
    import numpy as np
    lat, lon = [launch_latlon[0]], [launch_latlon[1]]
    for m in missions:
        for it in m.items[1:]:
            if it.has_position and (it.lat, it.lon) != (lat[-1], lon[-1]):
                lat.append(it.lat)
                lon.append(it.lon)
    e, n = grid.lonlat_to_metres(np.array(lon), np.array(lat))
    pts = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
    step = np.r_[np.inf, np.hypot(*np.diff(pts, axis=0).T)] if len(pts) > 1 else np.full(len(pts), np.inf)
    return pts[step > 0.01]


@pytest.mark.parametrize("options", [MissionOptions(end="rtl", max_items=60), MissionOptions(speed=0.8, end="loiter"),
                                     MissionOptions(altitude=2, max_items=40)], ids=["rtl-parts", "speed-loiter", "terrain"])
def test_track_and_waypoint_count_are_those_item_by_item(options):
    """The track the report measures (read as arrays) is the one of the item-by-item loop it
    replaced, bit for bit, with RTL and speed items, parts that start where the last ended, and a
    launch point at the dock; the waypoint count is that of NAV_WAYPOINT items."""
    from gbnn_mission.pipeline import track_metres
    examples = Path(__file__).resolve().parent.parent / "gbnn_mission" / "examples"
    s = Survey.from_file(examples / "harbour.survey.geojson", obstacles=[examples / "harbour.obstacles.geojson"],
                         clearance=1)
    p = plan_survey(s, cell_size=8, start_latlon=(-42.88010, 147.33205), options=options)
    assert len(p.missions) > 1 or options.max_items > 60
    got = track_metres(p.grid, p.missions, p.launch_latlon)
    want = _track_item_by_item(p.grid, p.missions, p.launch_latlon)
    assert got.tobytes() == want.tobytes() and len(got) > 10
    n_wp = sum(sum(1 for it in m.items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT) for m in p.missions)
    assert p.report["waypoint_count"] == n_wp - (len(p.missions) - 1)


def test_snapped_moves_a_point_onto_the_nearest_vertex_within_reach_only():
    from gbnn_mission.pipeline import snapped
    to = np.array([[0.0, 0.0], [0.0, 0.015], [5.0, 5.0]])
    pts = np.array([[0.004, 0.011], [5.03, 5.0], [0.001, -0.001], [9.0, 9.0]])
    got = snapped(pts, to, 0.02)
    assert got.tolist() == [[0.0, 0.015], [5.03, 5.0], [0.0, 0.0], [9.0, 9.0]]
    assert snapped(pts, np.zeros((0, 2)), 0.02).tolist() == pts.tolist()


def test_the_collector_is_paused_while_planning_and_left_as_it_was():
    import gc

    from gbnn_mission.pipeline import collector_paused
    seen = []

    @collector_paused
    def work(fail=False):
        seen.append(gc.isenabled())
        if fail:
            raise ValueError("bad input")
    assert gc.isenabled()
    work()
    assert seen == [False] and gc.isenabled()
    with pytest.raises(ValueError):
        work(fail=True)
    assert gc.isenabled()
    gc.disable()
    try:
        work()
        assert not gc.isenabled()   # a caller's own pause is kept
    finally:
        gc.enable()
