"""Cell path -> ArduSub items: merged legs, frames, speed, end, splitting, refusals."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import MissionError, ParameterError
from gbnn_mission.mission.build import MissionOptions, build_mission, turning_points
from tests.checkers import check_mission_seq


class FlatGrid:
    """cell (x, y) -> lon = x * 1e-4, lat = 45 + y * 1e-4: enough to check the item logic."""

    def cell_to_lonlat(self, cells):
        c = np.asarray(cells, float).reshape(-1, 2)
        return np.column_stack([c[:, 0] * 1e-4, 45 + c[:, 1] * 1e-4])


def lanes(width, height):
    """A boustrophedon over width x height cells, lanes along y."""
    path = []
    for x in range(width):
        ys = range(height) if x % 2 == 0 else range(height - 1, -1, -1)
        path += [(x, y) for y in ys]
    return path


def test_turning_points_only():
    path = lanes(4, 10)
    idx = turning_points(path)
    assert len(idx) == 8  # two ends of each of the 4 lanes
    m, = build_mission(path, FlatGrid(), MissionOptions(depth=3))
    check_mission_seq(m)
    wps = [it for it in m.items[1:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert len(wps) == 8
    assert all(it.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and it.z == -3 for it in wps)
    assert (wps[1].lat, wps[1].lon) == pytest.approx((45 + 9e-4, 0.0))


def test_home_speed_and_ends():
    path = lanes(2, 3)
    m, = build_mission(path, FlatGrid(), MissionOptions(depth=2, speed=0.7, acceptance_radius=1.5),
                       launch_latlon=(44.9999, -0.0001))
    home, speed = m.items[0], m.items[1]
    assert home.frame == mavlink.MAV_FRAME_GLOBAL and (home.lat, home.lon) == (44.9999, -0.0001)
    assert speed.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and speed.param2 == 0.7
    assert m.items[2].param2 == 1.5
    assert m.items[-1].command == mavlink.MAV_CMD_NAV_LAND and m.items[-1].z == 0.0
    assert m.items[-1].x == m.items[-2].x
    # rtl: ArduSub skips a RETURN_TO_LAUNCH item, so the way back is waypoints, then home, then LAND
    with pytest.raises(MissionError, match="route back home"):
        build_mission(path, FlatGrid(), MissionOptions(end="rtl"))
    rtl, = build_mission(path, FlatGrid(), MissionOptions(end="rtl"), launch_latlon=(44.9999, -0.0001),
                         return_cells=[(1, 1), (0, 0)])
    assert mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH not in [it.command for it in rtl.items]
    assert rtl.items[-1].command == mavlink.MAV_CMD_NAV_LAND
    assert (rtl.items[-2].lat, rtl.items[-2].lon) == (44.9999, -0.0001) == (rtl.items[-1].lat, rtl.items[-1].lon)
    assert rtl.items[-2].command == mavlink.MAV_CMD_NAV_WAYPOINT and rtl.items[-2].z == -2.0
    loi, = build_mission(path, FlatGrid(), MissionOptions(end="loiter", depth=4))
    assert loi.items[-1].command == mavlink.MAV_CMD_NAV_LOITER_UNLIM and loi.items[-1].z == -4


def test_altitude_uses_the_terrain_frame():
    m, = build_mission(lanes(2, 3), FlatGrid(), MissionOptions(altitude=1.5))
    wps = [it for it in m.items if it.command == mavlink.MAV_CMD_NAV_WAYPOINT][1:]
    assert {it.frame for it in wps} == {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
    assert {it.z for it in wps} == {1.5}


@pytest.mark.parametrize("max_items", [8, 12, 40])
def test_altitude_mission_descends_in_the_depth_frame_first(max_items):
    """The first part descends (depth frame, over the first survey waypoint) before any
    terrain-frame item; later parts start at altitude where the last ended, without a descent."""
    path = lanes(6, 5)
    parts = build_mission(path, FlatGrid(), MissionOptions(altitude=10, descent_depth=41, speed=0.8,
                                                           max_items=max_items))
    terrain = (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT)
    for k, p in enumerate(parts):
        check_mission_seq(p)
        assert len(p) <= max_items
        nav = [it for it in p.items[1:] if it.command < mavlink.MAV_CMD_NAV_LAST]
        if k == 0:
            first, second = nav[0], nav[1]
            assert first.command == mavlink.MAV_CMD_NAV_WAYPOINT
            assert first.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and first.z == -41
            assert (first.x, first.y) == (second.x, second.y) and second.frame in terrain
            nav = nav[1:]
        wps = [it for it in nav if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
        assert {it.frame for it in wps} <= set(terrain) and {it.z for it in wps} == {10}
    assert len(parts) > 1 or max_items == 40


@pytest.mark.parametrize("max_items", [6, 7, 10, 20])
def test_split_parts_start_where_the_last_ended(max_items):
    path = lanes(9, 5)
    full, = build_mission(path, FlatGrid(), MissionOptions(speed=1.0, max_items=1000))
    parts = build_mission(path, FlatGrid(), MissionOptions(speed=1.0, max_items=max_items))
    assert len(parts) > 1
    seen = []
    for k, p in enumerate(parts):
        check_mission_seq(p)
        assert len(p) <= max_items
        assert p.items[1].command == mavlink.MAV_CMD_DO_CHANGE_SPEED
        wps = [(it.x, it.y) for it in p.items if it.command == mavlink.MAV_CMD_NAV_WAYPOINT][1:]
        if seen:
            assert wps[0] == seen[-1]  # starts where the last part ended
            wps = wps[1:]
        seen += wps
        ends = [it for it in p.items if it.command == mavlink.MAV_CMD_NAV_LAND]
        assert len(ends) == (1 if k == len(parts) - 1 else 0)
    expect = [(it.x, it.y) for it in full.items if it.command == mavlink.MAV_CMD_NAV_WAYPOINT][1:]
    assert seen == expect


def test_no_split_refuses():
    with pytest.raises(MissionError, match=r"needs 2[0-9] items .* --max-items is 10; allow splitting"):
        build_mission(lanes(9, 5), FlatGrid(), MissionOptions(max_items=10, split=False))


@pytest.mark.parametrize("kw, match", [
    (dict(depth=-3), r"above the surface \(z = \+3 m"),
    (dict(depth=2, altitude=1), "not both"),
    (dict(altitude=0), "--altitude 0"),
    (dict(speed=0), "--speed 0"),
    (dict(end="sink"), "--end 'sink'"),
    (dict(max_items=3), "--max-items 3 is too small"),
    (dict(acceptance_radius=-1), "--acceptance-radius"),
    (dict(depth=3, descent_depth=40), "--descent-depth goes with --altitude"),
    (dict(altitude=10, descent_depth=-40), "--descent-depth -40 must be > 0"),
    (dict(altitude=10, descent_depth=float("nan")), "--descent-depth nan"),
])
def test_bad_options(kw, match):
    with pytest.raises(ParameterError, match=match):
        MissionOptions(**kw)


def test_empty_path():
    with pytest.raises(MissionError, match="path is empty"):
        build_mission(np.zeros((0, 2)), FlatGrid())


def test_waypoints_are_waypoint_item_by_item():
    import math

    import pytest

    from gbnn_mission.errors import MissionError
    from gbnn_mission.mission.items import MissionItem
    rng = np.random.default_rng(5)
    lls = [tuple(v) for v in rng.uniform(-80, 80, (50, 2)).tolist()] + [(-42.95, 147.4), (0.0, -0.0)]
    for z, frame, radius in ((-2.0, 6, 0.0), (3, 11, 1.5)):
        got = MissionItem.waypoints(4, lls, z, frame=frame, acceptance_radius=radius)
        assert got == [MissionItem.waypoint(4 + i, lat, lon, z, frame=frame, acceptance_radius=radius)
                       for i, (lat, lon) in enumerate(lls)]
    for bad in ([(1.0, 2.0), (math.nan, 3.0)], [(1.0, math.inf)]):
        with pytest.raises(MissionError) as one:
            for i, (lat, lon) in enumerate(bad):
                MissionItem.waypoint(7 + i, lat, lon, -2.0)
        with pytest.raises(MissionError) as many:
            MissionItem.waypoints(7, bad, -2.0)
        assert str(many.value) == str(one.value)
    with pytest.raises(MissionError, match="waypoint 7: z nan"):
        MissionItem.waypoints(7, [(1.0, 2.0)], math.nan)
