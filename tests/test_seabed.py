"""gbnn_mission/seabed.py: the no-go limits of depth and altitude missions, the no-go water as
obstacles, and an altitude mission's descent from the seabed under its first waypoint."""

from __future__ import annotations

import pytest

from gbnn_mission.errors import ParameterError
from gbnn_mission.geo.bathymetry import Bathymetry
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from gbnn_mission.seabed import no_go_limits, no_go_obstacles, with_seabed_descent
from tests.conftest import EXAMPLES
from tests.geo.seabed_files import depth_raster

SURVEY = Survey.from_file(EXAMPLES / "harbour.survey.geojson")


@pytest.mark.parametrize("options, under_keel, max_depth, want", [
    (MissionOptions(depth=3), 1.0, None, (4.0, None)),
    (MissionOptions(depth=3), 0.5, 10.0, (3.5, None)),
    (MissionOptions(altitude=10, descent_depth=20), 1.0, None, (11.0, None)),
    (MissionOptions(altitude=10, descent_depth=20), 2.0, 40.0, (12.0, 50.0)),
])
def test_limits(options, under_keel, max_depth, want):
    assert no_go_limits(options, under_keel=under_keel, max_depth=max_depth) == want


@pytest.mark.parametrize("options, kw, match", [
    (MissionOptions(depth=30), dict(under_keel=1.0, max_depth=20.0), "--depth 30 is below the vehicle's depth rating"),
    (MissionOptions(altitude=5, descent_depth=30), dict(under_keel=1.0, max_depth=20.0), "--descent-depth 30 is below"),
    (MissionOptions(depth=3), dict(under_keel=float("nan"), max_depth=None), "--under-keel nan"),
    (MissionOptions(depth=3), dict(under_keel=1.0, max_depth=0.0), "--max-depth 0.0"),
])
def test_refusals(options, kw, match):
    with pytest.raises(ParameterError, match=match):
        no_go_limits(options, **kw)


def test_shoal_becomes_an_obstacle_inside_the_survey(tmp_path):
    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif"), area_lonlat=SURVEY.area)
    s, areas = no_go_obstacles(SURVEY, b, MissionOptions(depth=3), under_keel=1.0, max_depth=None)
    assert [a.cause for a in areas] == ["shallow water"] and len(s.obstacles) == 1
    assert s.obstacles[0].cause == "shallow water" and SURVEY.area.buffer(1e-3).covers(s.obstacles[0].geometry)
    _, none = no_go_obstacles(SURVEY, b, MissionOptions(depth=1), under_keel=1.0, max_depth=None)
    assert none == []   # 3 m of water is enough at 1 m + 1 m


def test_descent_from_the_seabed(tmp_path):
    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif", deep=25.37), area_lonlat=SURVEY.area)
    o = MissionOptions(altitude=5, descent_depth=1.0)
    plan = with_seabed_descent(plan_survey(SURVEY, cell_size=10, options=o), b, o)
    first = plan.missions[0].items[1]
    assert first.frame == mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and first.z == -20.37
    assert plan.layers.missions == plan.missions and plan.report["depth_plan"][0]["depth_m"] == 20.37
    shallow = Bathymetry.from_file(depth_raster(tmp_path / "s.tif", deep=4.0), area_lonlat=SURVEY.area)
    with pytest.raises(ParameterError, match="is 4 m deep in s.tif: no depth to descend to at --altitude 5"):
        with_seabed_descent(plan_survey(SURVEY, cell_size=10, options=o), shallow, o)


@pytest.mark.parametrize("options", [MissionOptions(depth=3), MissionOptions(altitude=4, descent_depth=10)],
                         ids=["depth", "altitude"])
def test_every_leg_stays_clear_of_the_no_go_water(tmp_path, options):
    """The shoal (3 m, no-go at 3 m + 1 m and at 4 m + 1 m) is kept clear by every leg of the plan,
    the checker of every planned survey (tests/checkers.py) on the exported coordinates."""
    from tests.checkers import check_legs_clear, check_mission_seq

    b = Bathymetry.from_file(depth_raster(tmp_path / "d.tif"), area_lonlat=SURVEY.area)
    s, areas = no_go_obstacles(SURVEY, b, options, under_keel=1.0, max_depth=None)
    assert [a.cause for a in areas] == ["shallow water"]
    p = plan_survey(s, cell_size=6, options=options)
    for m in p.missions:
        check_mission_seq(m)
    shoal = [a.geometry for a in areas]
    assert check_legs_clear(list(p.missions), SURVEY.area, shoal, p.grid.epsg, launch=p.launch_latlon) > 10
