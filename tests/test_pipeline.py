"""End to end on lake-bay: legs clear on the exported coordinates, coverage, parts."""

import json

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
