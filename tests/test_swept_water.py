"""Swept water through the pipeline (issue 23): every shipped and shared survey's exported track
sweeps its target share of the navigable water (checked against an independent computation), every
leg stays inside the survey and clear of every grown obstacle, the report, PNG and HTML say it."""

import json
import math

import numpy as np
import pytest

from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.path.swath import water_m
from gbnn_mission.pipeline import measure_swept, plan_survey, track_metres
from tests.checkers import check_legs_clear
from tests.conftest import EXAMPLES
from tests.path.test_swath import independent_share

#: issue 23's targets: 0.995, and 0.99 on a survey under 100 m across
SHARE, SHARE_SMALL = 0.995, 0.99


def small_survey(tmp_path):
    """The SITL's small survey: 50 x 60 m with a 6 x 8 m rock (2 m clearance) (bench/swath.py)."""
    lat0, lon0 = 47.397742, 8.545594
    dlat, dlon = 1 / 111_320.0, 1 / (111_320.0 * math.cos(math.radians(lat0)))

    def ring(x0, y0, x1, y1):
        return [[lon0 + x * dlon, lat0 + y * dlat] for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))]
    s, o = tmp_path / "small.survey.geojson", tmp_path / "small.obstacles.geojson"
    s.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [ring(10, 10, 60, 70)]}}]}))
    o.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "rock", "buffer_m": 2},
         "geometry": {"type": "Polygon", "coordinates": [ring(30, 35, 36, 43)]}}]}))
    return Survey.from_file(s, obstacles=[o])


CASES = [("lake-bay", 4.0), ("lake-bay", 10.0), ("harbour", 10.0), ("harbour", 5.0),
         ("harbour.kml", 10.0), ("harbour-fence.plan", 10.0), ("small", 5.0)]


def load(name, shared_scenarios, tmp_path) -> Survey:
    if name == "lake-bay":
        geo = shared_scenarios / "geo"
        return Survey.from_file(geo / "lake-bay.survey.geojson", obstacles=[geo / "lake-bay.obstacles.geojson"],
                                clearance=2)
    if name == "harbour":
        return Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                                obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    if name == "small":
        return small_survey(tmp_path)
    return Survey.from_file(EXAMPLES / name, clearance=1)


@pytest.mark.parametrize("name,cell", CASES, ids=[f"{n}-{c:g}m" for n, c in CASES])
def test_each_survey_sweeps_its_water_to_the_edges(name, cell, shared_scenarios, tmp_path):
    survey = load(name, shared_scenarios, tmp_path)
    p = plan_survey(survey, cell_size=cell, options=MissionOptions(depth=3))
    g, r = p.grid, p.report
    minx, miny, maxx, maxy = g.area_m.bounds
    target = SHARE_SMALL if max(maxx - minx, maxy - miny) < 100 else SHARE
    track = track_metres(g, p.missions, p.launch_latlon)
    share = independent_share(track, water_m(g), cell)
    assert share >= target, f"{name} at {cell:g} m: {share:.4f} of the water swept (target {target})"
    assert r["swept_share"] == pytest.approx(share, abs=1e-3)
    # the report's water left comes from the edge stage's (path/swath_update.py), with the
    # waypoints' 1e-7 degree rounding undone: the exported track's whole swath leaves the same
    # water to the 1 cm the rounding moves a waypoint
    whole = measure_swept(g, track)
    assert r["swept_share"] == pytest.approx(whole.share, abs=1e-6)
    assert r["unswept_water_m2"] == pytest.approx(whole.water_m2 * (1 - whole.share), abs=1e-6 * whole.water_m2)
    # before issue 23 the same survey swept less: the centres' route, kept by edges=None
    old = plan_survey(survey, cell_size=cell, options=MissionOptions(depth=3), edges=None)
    assert old.report["swept_share"] < r["swept_share"]
    # the cells are still all covered, and coverage_rate still counts them
    assert r["navigable_coverage_rate"] == 1.0 and r["coverage_rate"] == old.report["coverage_rate"]
    keep = [k.geometry for k in p.layers.keepouts]
    n = check_legs_clear(list(p.missions), survey.area, keep, g.epsg, launch=p.launch_latlon)
    assert n == r["waypoint_count"]


def test_edge_margin_keeps_the_track_off_the_edge_and_reports_its_cost():
    survey = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                              obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    p = plan_survey(survey, cell_size=5, options=MissionOptions(depth=3), edge_margin=3.0)
    g = p.grid
    assert p.report["edge_margin_m"] == 3.0
    inner = survey.area  # checked in metres, the survey grown inwards by the margin (less 1 cm)
    import shapely
    inner_m = g.area_m.buffer(-3.0 + 0.01)
    track = track_metres(g, p.missions, p.launch_latlon)
    legs = shapely.linestrings(np.stack([track[:-1], track[1:]], axis=1))
    assert shapely.covers(inner_m, legs).all()
    keep = [k.geometry for k in p.layers.keepouts]
    check_legs_clear(list(p.missions), inner, keep, g.epsg, launch=p.launch_latlon)
    free = plan_survey(survey, cell_size=5, options=MissionOptions(depth=3))
    assert p.report["swept_share"] <= free.report["swept_share"]


def test_report_png_and_html_say_the_swept_share(tmp_path):
    from gbnn_mission.report import mapplot
    survey = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                              obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    old = plan_survey(survey, cell_size=10, options=MissionOptions(depth=3), edges=None)
    r = old.report
    assert 0.8 < r["swept_share"] < 0.95
    assert r["unswept_water_m2"] == pytest.approx(r["navigable_water_m2"] * (1 - r["swept_share"]))
    assert old.layers.unswept.area > 0 and old.layers.swept_share == r["swept_share"]
    png = mapplot.render_png(old.layers)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    page = mapplot.render_html(old.layers)
    assert f"{100 * r['swept_share']:.2f}% of the navigable water swept" in page
    assert '"unswept":{"type":"MultiPolygon"' in page or '"unswept":{"type":"Polygon"' in page
