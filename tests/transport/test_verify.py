"""The read-back verifier: exactly what ArduSub changes passes, anything else is caught.

The right read-backs come from two places that do not use the verifier: the SITL's own answers
(``data/ardusub_readback.json``, recorded on ArduSub 4.7.0-dev) and the mock's store
(``sitl.mission_store.stored_form``, itself checked against the same recording).
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport.verify import differences, expected_readback, item_differences, stored_z
from sitl.mission_store import stored_form

M = mavlink
DATA = Path(__file__).parent / "data" / "ardusub_readback.json"


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def recorded() -> list[tuple[MissionItem, MissionItem]]:
    d = json.loads(DATA.read_text())
    rows = []
    for i, r in enumerate(d["items"], 1):
        s, g = (MissionItem(seq=i, **dict(zip(d["fields"], r[k]))) for k in ("sent", "got"))
        rows.append((s, g))
    return rows


def as_stored(it: MissionItem) -> MissionItem:
    """What the mock (SITL-checked) stores for ``it``."""
    msg = M.MAVLink_mission_item_int_message(1, 1, it.seq, it.frame, it.command, 0, it.autocontinue, it.param1,
                                             it.param2, it.param3, it.param4, it.x, it.y, it.z, 0)
    out = stored_form(msg)
    assert isinstance(out, MissionItem), f"the mock refuses {it}: {out}"
    return out


def home() -> MissionItem:
    return MissionItem.waypoint(0, 47.397742, 8.545594, 0.0, frame=M.MAV_FRAME_GLOBAL)


def mission_planner_style() -> Mission:
    """What the project and other tools write: a DO_CHANGE_SPEED in frame 3 (Mission Planner), in
    frame 2 (the project), waypoints in frames 3 and 6 with awkward depths, a NaN yaw, a loiter
    end, a LAND with param4 0 and an RTL carrying a position it does not keep."""
    items = [home(),
             MissionItem(seq=1, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=M.MAV_CMD_DO_CHANGE_SPEED,
                         param1=1.0, param2=1.5, param3=-1.0, x=473978000, y=85456000, z=-2.0),
             MissionItem.waypoint(2, 47.3978, 8.5457, -2.0074, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                  acceptance_radius=1.5),
             MissionItem(seq=3, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=M.MAV_CMD_NAV_WAYPOINT,
                         param1=2.0, param4=math.nan, x=473979000, y=85457000, z=-2.995),
             MissionItem(seq=4, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_DO_CHANGE_SPEED,
                         param1=1.0, param2=0.8, param3=-1.0),
             MissionItem.waypoint(5, 47.3980, 8.5458, -0.004),
             MissionItem(seq=6, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_NAV_LOITER_UNLIM,
                         param3=5.0, x=473980000, y=85458000, z=-2.0),
             MissionItem(seq=7, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_NAV_LAND,
                         x=473980000, y=85458000, z=0.0),
             MissionItem(seq=8, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                         x=473980000, y=85458000, z=-3.0)]
    return Mission.from_items(items, name="mp-style")


def right_readback(sent: Mission) -> Mission:
    return Mission.from_items([replace(sent.items[0], x=0, y=0)] + [as_stored(it) for it in sent.items[1:]])


# -- what ArduSub changes passes -----------------------------------------------------------------

def test_every_recorded_sitl_readback_is_expected_exactly():
    rows = recorded()
    assert len(rows) >= 50
    for s, g in rows:
        assert item_differences(s, g) == [], f"recorded item {s}: the SITL returned {g}"
    sent = Mission.from_items([home()] + [s for s, _ in rows])
    got = Mission.from_items([home()] + [g for _, g in rows])
    assert differences(sent, got) == []


def test_the_mock_stores_what_the_sitl_stored():
    for s, g in recorded():
        assert as_stored(s) == g, f"sent {s}"


@pytest.mark.parametrize("z, back", [(-2.0074, -2.0), (-2.0099, -2.0), (-2.995, -2.99), (-0.004, 0.0),
                                     (-0.0099, 0.0), (-2.01, -2.01), (-0.29, -0.29), (-8.19, -8.18),
                                     (2.995, 2.99), (-3.0, -3.0), (502.0077, 502.0)])
def test_z_is_truncated_to_the_centimetre_from_its_float32(z, back):
    assert stored_z(z) == f32(round(back * 100) * f32(0.01))


def test_a_mission_planner_style_mission_reads_back_clean():
    sent = mission_planner_style()
    got = right_readback(sent)
    assert differences(sent, got) == []
    # and what those read-backs are: the spec's list, item by item
    speed, wp, _, speed2, shallow, loiter, land, rtl = got.items[1:]
    assert (speed.frame, speed.x, speed.y, speed.z) == (M.MAV_FRAME_GLOBAL, 0, 0, 0.0)
    assert speed2.frame == M.MAV_FRAME_GLOBAL and (speed2.param1, speed2.param2, speed2.param3) == (1.0, f32(0.8), -1.0)
    assert wp.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT and wp.z == -2.0 and wp.param2 == 0.0
    assert shallow.z == 0.0
    assert loiter.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT and loiter.param3 == 5.0
    assert land.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT and land.param4 == 1.0
    assert (rtl.frame, rtl.x, rtl.y, rtl.z) == (M.MAV_FRAME_GLOBAL, 0, 0, 0.0)


def test_item_0_is_not_compared():
    sent = mission_planner_style()
    got = right_readback(sent)
    got = Mission.from_items([replace(got.items[0], x=1, y=2, z=488.0, frame=M.MAV_FRAME_GLOBAL)] + list(got.items[1:]))
    assert differences(sent, got) == []


# -- anything else is caught ---------------------------------------------------------------------

def _mutated(got: Mission, seq: int, **change) -> Mission:
    items = list(got.items)
    items[seq] = replace(items[seq], **change)
    return Mission.from_items(items)


def _ulp(v: float, direction: float) -> float:
    return struct.unpack("<f", struct.pack("<i", struct.unpack("<i", struct.pack("<f", v))[0] + direction))[0]


WP, WP_NAN, SPEED_MP, SPEED, SHALLOW, LOITER, LAND, RTL = 2, 3, 1, 4, 5, 6, 7, 8
WRONG = [
    ("lat", WP, lambda g: dict(x=g.x + 1)),
    ("lon", WP, lambda g: dict(y=g.y - 1)),
    ("lat of the loiter", LOITER, lambda g: dict(x=g.x - 10)),
    ("lon of the land", LAND, lambda g: dict(y=g.y + 10)),
    ("z one centimetre deeper", WP, lambda g: dict(z=f32(g.z - 0.01))),
    ("z one centimetre shallower", WP_NAN, lambda g: dict(z=f32(g.z + 0.01))),
    ("z rounded instead of truncated", WP, lambda g: dict(z=f32(-2.01))),
    ("z beyond a centimetre", WP, lambda g: dict(z=f32(g.z - 0.5))),
    ("z one float32 step off", WP_NAN, lambda g: dict(z=_ulp(g.z, 1))),
    ("z of a shallow item kept", SHALLOW, lambda g: dict(z=f32(-0.004))),
    ("command", WP, lambda g: dict(command=M.MAV_CMD_NAV_SPLINE_WAYPOINT)),
    ("command of a DO item", SPEED, lambda g: dict(command=M.MAV_CMD_DO_SET_SERVO)),
    ("param1 (hold time)", WP_NAN, lambda g: dict(param1=3.0)),
    ("param2 (radius not dropped)", WP, lambda g: dict(param2=1.5)),
    ("param3", WP, lambda g: dict(param3=1.0)),
    ("param4 (yaw)", WP_NAN, lambda g: dict(param4=math.nan)),
    ("param4 (yaw) set", WP, lambda g: dict(param4=90.0)),
    ("speed param1", SPEED, lambda g: dict(param1=0.0)),
    ("speed param2", SPEED, lambda g: dict(param2=f32(0.9))),
    ("speed param3", SPEED_MP, lambda g: dict(param3=50.0)),
    ("speed param4", SPEED_MP, lambda g: dict(param4=1.0)),
    ("land param4 as sent", LAND, lambda g: dict(param4=0.0)),
    ("land param1", LAND, lambda g: dict(param1=5.0)),
    ("loiter radius", LOITER, lambda g: dict(param3=-5.0)),
    ("frame", WP, lambda g: dict(frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)),
    ("frame absolute", WP_NAN, lambda g: dict(frame=M.MAV_FRAME_GLOBAL)),
    ("frame of a DO item kept", SPEED_MP, lambda g: dict(frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT)),
    ("position of a DO item kept", SPEED_MP, lambda g: dict(x=473978000, y=85456000)),
    ("z of a DO item kept", SPEED_MP, lambda g: dict(z=-2.0)),
    ("frame of the land", LAND, lambda g: dict(frame=M.MAV_FRAME_GLOBAL)),
    ("frame of the RTL kept", RTL, lambda g: dict(frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT)),
    ("autocontinue", WP, lambda g: dict(autocontinue=0)),
    ("autocontinue of a DO item", SPEED, lambda g: dict(autocontinue=0)),
]


@pytest.mark.parametrize("what, seq, change", WRONG, ids=[w[0] for w in WRONG])
def test_a_wrong_readback_is_caught(what, seq, change):
    sent = mission_planner_style()
    good = right_readback(sent)
    bad = _mutated(good, seq, **change(good.items[seq]))
    assert bad.items[seq] != good.items[seq], what
    diffs = differences(sent, bad)
    assert len(diffs) == 1 and diffs[0].startswith(f"item {seq}: "), (what, diffs)
    field = next(iter(change(good.items[seq])))
    assert f"{field} sent" in diffs[0], diffs


@pytest.mark.parametrize("n", [-1, 1])
def test_a_wrong_count_is_caught(n):
    sent = mission_planner_style()
    good = list(right_readback(sent).items)
    got = Mission.from_items(good[:n] if n < 0 else good + [good[-1]])
    assert differences(sent, got)[0] == f"{len(got)} items on the vehicle, {len(sent)} sent"


def test_the_last_item_is_compared_too():
    sent = mission_planner_style()
    good = right_readback(sent)
    assert differences(sent, _mutated(good, len(good) - 1, command=M.MAV_CMD_NAV_LAND))


def test_a_wrong_nan_yaw_is_caught_both_ways():
    """NaN only passes where ArduSub returns NaN (never, for these commands)."""
    sent = mission_planner_style()
    good = right_readback(sent)
    assert differences(sent, _mutated(good, WP, param4=math.nan))
    odd = Mission.from_items([*sent.items[:WP], replace(sent.items[WP], command=M.MAV_CMD_NAV_TAKEOFF,
                                                         param1=math.nan), *sent.items[WP + 1:]])
    assert differences(odd, _mutated(good, WP, command=M.MAV_CMD_NAV_TAKEOFF, param1=0.0))


def test_an_unmodelled_command_is_expected_back_as_sent():
    it = MissionItem(seq=1, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_DO_SET_ROI_LOCATION,
                     param1=1.5, x=473980000, y=85458000, z=-2.0)
    e = expected_readback(it)
    assert (e.frame, e.param1, e.x, e.y, e.z) == (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 1.5, it.x, it.y, -2.0)
    assert item_differences(it, replace(e, param1=1.0)) == ["param1"]


def test_several_differences_are_listed_up_to_the_limit():
    sent = mission_planner_style()
    good = right_readback(sent)
    items = [replace(it, autocontinue=0) if it.seq else it for it in good.items]
    diffs = differences(sent, Mission.from_items(items), limit=3)
    assert len(diffs) == 4 and diffs[-1] == "..." and all("autocontinue" in d for d in diffs[:3])


def test_a_partial_comparison_checks_only_its_range():
    sent = mission_planner_style()
    good = right_readback(sent)
    bad = _mutated(_mutated(good, WP, z=-2.5), LAND, param4=0.0)
    assert differences(sent, bad, seqs=range(LOITER, LAND + 1))[0].startswith(f"item {LAND}: ")
    assert differences(sent, bad, seqs=range(SPEED, LOITER + 1)) == []
    assert differences(sent, bad, seqs=range(WP, WP + 1))[0].startswith(f"item {WP}: ")
