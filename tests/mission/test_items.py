"""MissionItem.waypoints (made in bulk) against MissionItem.waypoint one by one, and Mission's
numbering rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import MissionError
from gbnn_mission.mission import mavcodes
from gbnn_mission.mission.items import Mission, MissionItem

latlon = st.tuples(st.floats(-90, 90, allow_nan=False), st.floats(-180, 180, allow_nan=False))


def _same(a: MissionItem, b: MissionItem) -> None:
    assert a == b
    assert list(vars(a).items()) == list(vars(b).items())
    assert [type(v) for v in vars(a).values()] == [type(v) for v in vars(b).values()]


@settings(max_examples=60, deadline=None)
@given(st.lists(latlon, max_size=30), st.integers(0, 5), st.sampled_from([0.0, 1.5]))
def test_waypoints_are_the_waypoint_items(pts, first, radius):
    # halves of 1e-7 degree included: rounded to even, as round() does
    pts = pts + [(-42.95000005, 147.40000015), (0.00000025, -0.00000035)]
    got = MissionItem.waypoints(first, pts, -2.0, frame=mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                acceptance_radius=radius)
    want = [MissionItem.waypoint(first + i, lat, lon, -2.0, acceptance_radius=radius)
            for i, (lat, lon) in enumerate(pts)]
    assert len(got) == len(want)
    for a, b in zip(got, want):
        _same(a, b)


def test_waypoints_of_an_array_and_of_none():
    pts = np.array([[-42.95, 147.4], [-42.951, 147.401]])
    for a, b in zip(MissionItem.waypoints(1, pts, -3.0), MissionItem.waypoints(1, pts.tolist(), -3.0)):
        _same(a, b)
    assert MissionItem.waypoints(1, [], -3.0) == []


@pytest.mark.parametrize("bad, name", [((math.nan, 147.0), "latitude"), ((-42.0, math.inf), "longitude")])
def test_waypoints_name_the_first_number_not_finite(bad, name):
    with pytest.raises(MissionError, match=f"waypoint 4: {name} (nan|inf)"):
        MissionItem.waypoints(2, [(-42.0, 147.0), (-42.0, 147.0), bad, bad], -2.0)
    with pytest.raises(MissionError, match="waypoint 2: z nan"):
        MissionItem.waypoints(2, [(-42.0, 147.0)], math.nan)


def test_from_items_keeps_numbered_items_and_renumbers_others():
    wps = MissionItem.waypoints(1, [(-42.0, 147.0), (-42.1, 147.1)], -2.0)
    home = MissionItem.waypoint(0, -42.0, 147.0, 0.0).with_seq(0)
    numbered = [MissionItem(**{**vars(home), "current": 1}), *wps]
    m = Mission.from_items(numbered)
    assert all(a is b for a, b in zip(m.items, numbered))
    again = Mission.from_items([wps[1], wps[0], home])
    assert [it.seq for it in again.items] == [0, 1, 2]
    assert [it.current for it in again.items] == [1, 0, 0]
    assert Mission.from_items([]).items == ()


def test_mission_names_the_first_item_out_of_order():
    wps = MissionItem.waypoints(0, [(-42.0, 147.0)] * 4, -2.0)
    with pytest.raises(MissionError, match="item 2 has seq 3; seq must run 0..3"):
        Mission((wps[0], wps[1], wps[3], wps[2]))


def test_column_is_each_items_field_as_floats_kept():
    m = Mission.from_items([MissionItem.waypoint(0, -42.0, 147.0, 0.0).with_seq(0),
                            *MissionItem.waypoints(1, [(-42.5, 147.25), (-42.75, 147.5)], -2.5)])
    for name in ("x", "y", "z", "command", "seq"):
        col = m.column(name)
        assert col.dtype == float and col.tolist() == [float(getattr(it, name)) for it in m.items]
        assert m.column(name) is col and not col.flags.writeable
    assert Mission(()).column("x").shape == (0,)
