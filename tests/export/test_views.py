"""export/views.py: the GeoJSON and JSON views the service's API serves."""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import shape

from gbnn_mission.export import views
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions, build_mission
from tests.conftest import EXAMPLES


@pytest.fixture(scope="module")
def grid():
    s = Survey.from_file(EXAMPLES / "harbour.survey.geojson", obstacles=[EXAMPLES / "harbour.obstacles.geojson"],
                         clearance=1)
    return grid_survey(s, cell_size=5)


def test_covered_runs_merge_each_row_and_cover_the_cells(grid):
    covered = np.zeros(grid.navigable.shape, bool)
    covered[2, 3:7] = True  # one run of 4 cells
    covered[4, 1] = covered[4, 3] = True  # two runs of 1
    fc = views.covered_runs(grid, covered)
    (feat,) = fc["features"]
    polys = feat["geometry"]["coordinates"]
    assert len(polys) == 3

    def metres(c):
        return np.column_stack(grid.lonlat_to_metres(c[:, 0], c[:, 1]))
    area_m = sum(shapely.transform(shape({"type": "Polygon", "coordinates": p}), metres).area for p in polys)
    assert math.isclose(area_m, 6 * grid.cell_size ** 2, rel_tol=1e-3)  # lon/lat rounded to 1e-8 degrees
    assert views.covered_runs(grid, np.zeros_like(covered)) == {"type": "FeatureCollection", "features": []}


def test_mission_line_items_and_track(grid):
    ys, xs = np.nonzero(grid.navigable)
    path = np.column_stack([xs[:6], ys[:6]])
    mission = build_mission(path, grid, MissionOptions(depth=2.0))[0]
    items = views.mission_items(mission)
    assert [it["seq"] for it in items] == list(range(len(mission)))
    line = views.mission_line(mission)["features"][0]
    assert line["properties"]["items"] == len(mission)
    assert len(line["geometry"]["coordinates"]) == sum(1 for it in mission.items[1:] if it.has_position)
    assert views.mission_line(None)["features"] == [] and views.mission_items(None) == []
    track = [(float(t), 147.0 + t * 1e-5, -42.0, -2.0) for t in range(20)]
    thin = views.track_line(track, max_points=5)["features"][0]
    assert thin["properties"]["fixes"] == 20
    assert thin["geometry"]["coordinates"][0] == [147.0, -42.0]
    assert thin["geometry"]["coordinates"][-1] == [track[-1][1], track[-1][2]]  # the last fix kept
    assert views.track_line(track[:1])["features"] == []


def test_survey_layer_tagged_and_merged(grid):
    layer = views.survey_layer(grid)
    kinds = [f["properties"]["kind"] for f in layer["features"]]
    assert kinds[0] == "survey" and kinds.count("keepout") == len(grid.keepouts)
    tagged = views.tagged(layer, vehicle="v1")
    assert all(f["properties"]["vehicle"] == "v1" for f in tagged["features"])
    assert len(views.merged([layer, tagged])["features"]) == 2 * len(layer["features"])


def test_status_position():
    from gbnn_mission.transport import ArduSubMode
    from gbnn_mission.transport.base import VehicleStatus
    st = VehicleStatus(armed=True, mode=ArduSubMode.AUTO, lat=-42.9, lon=147.3, z=-2.0, heading_deg=90.0,
                       mission_seq=3, mission_state=3)
    assert views.status_position(st) == {"lat": -42.9, "lon": 147.3, "z": -2.0, "heading_deg": 90.0, "mode": "AUTO",
                                         "armed": True, "mission_seq": 3, "mission_state": 3}
    assert views.status_position(VehicleStatus())["mode"] is None
