"""Replans and the swept water (issue 23): the remainder judged by the water the vehicle's own
track has not swept yet, every replan finished to the water's edges, the track checked exactly."""

import numpy as np
import shapely

from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.path.swath import SweptWater, swept_share, track_clear, water_m
from gbnn_mission.pipeline import plan_survey, track_metres
from gbnn_mission.replan.remainder import replan
from tests.test_survey_grade import _rect


def _track_m(grid, r, home):
    return track_metres(grid, r.missions, home)


def test_a_replan_sweeps_what_the_vehicle_left_and_not_what_it_swept():
    s = _rect(160, 100)
    p = plan_survey(s, cell_size=10, lane_angle=0, options=MissionOptions(depth=3))
    g = p.grid
    water = water_m(g)
    # the vehicle sailed the first six lanes through their centres (its own fixes), no lane ends
    sw = SweptWater(water, g.cell_size)
    covered = np.zeros_like(g.navigable)
    for x in range(6):
        ys = range(g.height) if x % 2 == 0 else range(g.height - 1, -1, -1)
        for y in ys:
            if g.navigable[y, x]:
                e, n = g.cell_to_metres([[x, y]])[0]
                sw.add(e, n)
                covered[y, x] = True
    lon, lat = g.cell_to_lonlat([[6, 0]])[0]
    r = replan(g, g.navigable, covered, float(lon), float(lat), options=MissionOptions(depth=3),
               home_latlon=p.launch_latlon, swept_m=sw.swept)
    assert r.track is not None and len(r.missions)
    track = _track_m(g, r, p.launch_latlon)
    # the replan's track and the fixes together sweep the water, the lanes' ends included
    assert swept_share(track, water, g.cell_size, swept=sw.swept) >= 0.999
    # judged by the swept water, not by cells: without it, the covered cells' squares count as
    # swept, and the ends of the six lanes (beyond their squares' centres' swath) are left
    r2 = replan(g, g.navigable, covered, float(lon), float(lat), options=MissionOptions(depth=3),
                home_latlon=p.launch_latlon)
    t2 = _track_m(g, r2, p.launch_latlon)
    assert swept_share(t2, water, g.cell_size, swept=sw.swept) < swept_share(track, water, g.cell_size,
                                                                             swept=sw.swept)


def test_a_horizon_replan_ends_on_its_last_cell_and_its_track_is_checked_exactly():
    s = _rect(160, 100)
    g = grid_survey(s, cell_size=10, lane_angle=0)
    covered = np.zeros_like(g.navigable)
    lon, lat = g.cell_to_lonlat([[0, 0]])[0]
    r = replan(g, g.navigable, covered, float(lon), float(lat), options=MissionOptions(depth=3),
               home_latlon=(float(lat), float(lon)), horizon=25)
    assert not r.complete
    assert np.allclose(r.track[-1], r.route.cells[-1])   # the next horizon starts where this one holds
    # an obstacle posted on the first lane's end, beyond its last cell's centre: the track's lane
    # end runs into it, the route's cells do not
    e, n = g.cell_to_metres([[0, 0]])[0]
    u, v = g.frame.to_grid(e, n)
    ob = g.frame.geometry_from_grid(shapely.box(float(u) - 1, float(v) - 4.9, float(u) + 1, float(v) - 4.5))
    assert not track_clear(g, r.track, ob)
    assert track_clear(g, r.track, g.frame.geometry_from_grid(shapely.box(-500, -500, -400, -400)))


def test_the_edge_stage_does_not_sail_past_an_obstacle_into_water_the_cells_cannot_reach():
    # a survey three cells wide cut across by an obstacle whose clearance blocks a row of cells
    # and leaves a strip of water at each side: the planner's cells cannot pass it, so nor may
    # the edge stage's passes (else the far side's cells count as reachable and left; seen on the
    # SITL: done at 0.45 of the cells)
    s = _rect(30, 80)
    p = plan_survey(s, cell_size=10, lane_angle=0, options=MissionOptions(depth=3))
    g = p.grid
    (e0, n0), (e1, n1) = g.cell_to_metres([[0, 0], [g.width - 1, g.height - 1]])
    mid = 0.5 * (n0 + n1)
    hazard = shapely.box(e0 - 5 + 4, mid - 4, e1 + 5 - 4, mid + 4)  # 4 m of water at each side
    free = g.navigable.copy()
    ys = [y for y in range(g.height) if abs(g.cell_to_metres([[0, y]])[0][1] - mid) < 10]
    free[ys, :] = False
    lon, lat = g.cell_to_lonlat([[0, 0]])[0]
    r = replan(g, free, np.zeros_like(free), float(lon), float(lat), options=MissionOptions(depth=3),
               home_latlon=p.launch_latlon, hazards_m=hazard, swept_m=shapely.Polygon(),
               edge_water=g.navigable.copy())
    far = max(ys) + 1  # the first row beyond the blocked band
    pts = g.cell_to_metres(np.asarray(r.track, float))
    assert pts[:, 1].max() < g.cell_to_metres([[0, far]])[0][1] - 0.5 * g.cell_size, "sailed past the obstacle"
    assert track_clear(g, r.track, hazard)
