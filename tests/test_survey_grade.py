"""Survey-grade paths through the pipeline: lanes on open water, clear legs, replans keep lanes."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from gbnn_mission.replan.remainder import replan
from tests.checkers import check_legs_clear, check_track_covers

LAT0, LON0 = -33.85, 151.25  # southern and eastern hemisphere, UTM 56S


def _rect(w_m: float, h_m: float, *, lat0=LAT0, lon0=LON0) -> Survey:
    dlat = h_m / 111_320.0
    dlon = w_m / (111_320.0 * np.cos(np.radians(lat0)))
    poly = Polygon([(lon0, lat0), (lon0 + dlon, lat0), (lon0 + dlon, lat0 + dlat), (lon0, lat0 + dlat)])
    return Survey(poly, (), "rect")


def _wps(plan):
    return [it for m in plan.missions for it in m.items[1:] if it.command == 16]


def test_lane_aligned_open_survey_two_waypoints_per_lane_and_no_diagonal():
    s = _rect(200, 120)
    # the route through the cell centres (edges=None): exactly the lanes
    p = plan_survey(s, cell_size=10, lane_angle=0, options=MissionOptions(depth=3), edges=None)
    r = p.report
    lanes = int(np.count_nonzero(p.grid.navigable.any(axis=0)))  # columns with water
    assert r["navigable_coverage_rate"] == 1.0
    assert r["diagonal_moves"] == 0 and r["transit_length_m"] == 0
    assert r["waypoint_count"] == 2 * lanes
    assert r["path_length_m"] == pytest.approx(r["floor_m"] - 10, abs=0.5)  # one cell fewer moves than cells
    assert r["turns"] == 2 * lanes - 2
    # finished to the edges (the default): the same lanes, each end run on by at most a spacing
    # (the survey, square in lon/lat, is 1 degree off the lanes in UTM), a pass along the edges
    # the lanes slant away from, and the whole water swept
    e = plan_survey(s, cell_size=10, lane_angle=0, options=MissionOptions(depth=3)).report
    assert e["swept_share"] >= 0.9999 > r["swept_share"]
    assert r["path_length_m"] < e["path_length_m"] <= r["path_length_m"] + 2 * lanes * 10 + 2 * 120
    assert 2 * lanes <= e["waypoint_count"] <= 2 * lanes + 6
    # the duration counts ArduSub's stop at every waypoint and its turns (mission/duration.py)
    from gbnn_mission.mission.duration import estimate_duration_s
    from gbnn_mission.pipeline import track_metres
    track = track_metres(p.grid, p.missions, p.launch_latlon)
    assert r["estimated_duration_s"] == pytest.approx(estimate_duration_s(track, depth_m=3.0))
    assert r["estimated_duration_s"] > r["length_duration_s"] + 2 * lanes * 1.0


def test_paper_sweep_still_available_and_longer_on_obstacles(shared_scenarios):
    geo = shared_scenarios / "geo"
    s = Survey.from_file(geo / "lake-bay.survey.geojson", obstacles=[geo / "lake-bay.obstacles.geojson"],
                         clearance=2)
    lanes = plan_survey(s, cell_size=8, options=MissionOptions(depth=3))
    paper = plan_survey(s, cell_size=8, options=MissionOptions(depth=3), sweep="paper")
    assert paper.report["sweep"] == "paper" and lanes.report["sweep"] == "lanes"
    assert lanes.report["covered_cells"] == paper.report["covered_cells"]
    assert lanes.report["path_length_m"] < paper.report["path_length_m"]
    assert lanes.report["waypoint_count"] < paper.report["waypoint_count"]
    assert paper.report["diagonal_moves"] > lanes.report["diagonal_moves"]
    d = np.diff(lanes.result.path, axis=0)
    sweeping = np.isin(np.array(lanes.result.kinds), ["rule", "template"])
    assert not np.any(np.all(d[sweeping] != 0, axis=1)), "lanes: only transits move diagonally"
    # the exported waypoints, back in cells, pass over every covered cell
    for p in (lanes, paper):
        wps = [(it.lon, it.lat) for m in p.missions for it in m.items[1:] if it.command == 16]
        e, n = p.grid.lonlat_to_metres(np.array([w[0] for w in wps]), np.array([w[1] for w in wps]))
        u, v = p.grid.frame.to_grid(e, n)
        cells = np.column_stack([np.asarray(u), np.asarray(v)]) / p.grid.cell_size - 0.5
        check_track_covers(cells, p.result.covered, tol=0.5 + 1e-3)
    keep = [k.geometry for k in lanes.layers.keepouts]
    for p in (lanes, paper):
        n = check_legs_clear(list(p.missions), s.area, keep, p.grid.epsg, launch=p.launch_latlon)
        assert n == p.report["waypoint_count"]


def test_bad_sweep_is_refused_with_the_choices():
    from gbnn_mission.errors import ParameterError
    with pytest.raises(ParameterError, match="lanes"):
        plan_survey(_rect(50, 50), cell_size=10, sweep="diagonal")


def test_replan_mid_survey_keeps_lanes_and_the_covered_cells():
    s = _rect(160, 100)
    p = plan_survey(s, cell_size=10, lane_angle=0, options=MissionOptions(depth=3))
    g = p.grid
    covered = np.zeros_like(g.navigable)
    covered[:, :6] = True  # six lanes already swept
    free = g.navigable.copy()
    free[4:6, 9:11] = False  # a new obstacle in the rest
    lon, lat = g.cell_to_lonlat([[6, 0]])[0]
    r = replan(g, free, covered, float(lon), float(lat), options=MissionOptions(depth=3),
               home_latlon=p.launch_latlon, heading_deg=None)
    assert r.start_cell == (6, 0) and not r.vehicle_blocked
    legs = np.diff(r.route.cells, axis=0)
    sweep_legs = legs[~r.route.transit]
    assert np.all((sweep_legs[:, 0] == 0) | (sweep_legs[:, 1] == 0)), "sweeping legs run along or across lanes"
    visited = np.zeros_like(free)
    visited[r.path[:, 1], r.path[:, 0]] = True
    assert (visited | covered)[free].all()
    assert visited[:, :6].sum() <= 2  # the swept lanes are not sailed again


def test_rtl_end_sails_back_round_the_obstacles_and_surfaces_at_home(shared_scenarios):
    """ArduSub skips a RETURN_TO_LAUNCH item (measured on the SITL): rtl is a clear route back."""
    geo = shared_scenarios / "geo"
    s = Survey.from_file(geo / "lake-bay.survey.geojson", obstacles=[geo / "lake-bay.obstacles.geojson"],
                         clearance=2)
    p = plan_survey(s, cell_size=8, start_latlon=(47.3030, 8.5530), options=MissionOptions(depth=3, end="rtl"))
    last = p.missions[-1].items
    assert last[-1].command == 21 and (last[-2].lat, last[-2].lon) == pytest.approx((47.3030, 8.5530), abs=1e-7)
    assert all(it.command != 20 for m in p.missions for it in m.items)  # no RETURN_TO_LAUNCH item
    keep = [k.geometry for k in p.layers.keepouts]
    check_legs_clear(list(p.missions), s.area, keep, p.grid.epsg, launch=p.launch_latlon)
