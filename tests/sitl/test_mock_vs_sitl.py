"""The mock ArduSub against the real one: the same scenarios, what a client sees compared.

Each scenario runs on the mock (always) and on the ArduSub SITL (``ARDUSUB_SITL`` set, marker
``sitl``): read-back of every kind of item the project and other tools write, a mission ending
in NAV_LOITER_UNLIM (with a DO item after a waypoint), one ending in NAV_RETURN_TO_LAUNCH, one
ending in NAV_LAND, and the POSHOLD stop under way (``handoff.hold``). A client sees the
read-back items, the MISSION_CURRENT (seq, state) sequence, the MISSION_ITEM_REACHED sequence,
the modes, and where the vehicle ends. The mock-only tests check the mock against the facts
measured on the SITL (2026-12-16, ArduSub 4.7.0-dev, sub.parm, speed-up 5); the SITL tests check
that the mock and the SITL agree, scenario by scenario. All scenarios share one vehicle, in order.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport import ArduSubMode, connect, handoff
from sitl.ardusub_sitl import ENV, ArduSubSITL
from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle

M = mavlink
ACTIVE, COMPLETE = M.MISSION_STATE_ACTIVE, M.MISSION_STATE_COMPLETE
SITL_PARM = Path(__file__).resolve().parents[3] / "shared" / "sitl" / "sub.parm"
SITL_SPEEDUP = 5.0
MOCK_SPEEDUP = 50.0
needs_sitl = pytest.mark.skipif(not os.environ.get(ENV), reason=f"{ENV} is not set: no ArduSub SITL binary to run")
LINK = dict(heartbeat_hz=10.0, command_timeout=1.0, readback_timeout=10.0)
#: The mock's link: a heartbeat per simulated second (the GCS failsafe counts 5 of them), and a
#: short wait per protocol step (the mock answers in milliseconds; ArduSub is silent for an unknown
#: parameter, so the "unknown" scenario waits out every try: 6 x 1.5 s by default)
MOCK_LINK = {**LINK, "heartbeat_hz": MOCK_SPEEDUP, "item_timeout": 0.2}


def latlon(north: float, east: float) -> tuple[int, int]:
    """x, y (1e-7 deg) of a point north/east metres from the default home (the SITL's too)."""
    lat = DEFAULT_HOME[0] + north / 111_320.0
    lon = DEFAULT_HOME[1] + east / (111_320.0 * math.cos(math.radians(DEFAULT_HOME[0])))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def en(lat: float, lon: float) -> tuple[float, float]:
    return ((lon - DEFAULT_HOME[1]) * 111_320.0 * math.cos(math.radians(DEFAULT_HOME[0])),
            (lat - DEFAULT_HOME[0]) * 111_320.0)


def at(command: int, north: float = 0.0, east: float = 0.0, z: float = 0.0, *,
       frame: int = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, **params) -> MissionItem:
    x, y = latlon(north, east) if (north or east) else (0, 0)
    return MissionItem(seq=0, frame=frame, command=command, x=x, y=y, z=z, **params)


def mission(*items: MissionItem, name: str = "scenario") -> Mission:
    home = MissionItem.waypoint(0, DEFAULT_HOME[0], DEFAULT_HOME[1], 0.0, frame=M.MAV_FRAME_GLOBAL)
    return Mission.from_items([home, *items], name=name)


WP, SPEED, LOITER, LAND, RTL = (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_NAV_LOITER_UNLIM,
                                M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)

#: Every kind of item the project writes, and what Mission Planner / QGroundControl write.
READBACK = mission(
    at(SPEED, frame=M.MAV_FRAME_MISSION, param1=1.0, param2=1.5, param3=-1.0),  # as the project writes it
    at(SPEED, 4, 4, -2.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, param1=1.0, param2=1.2,
       param3=-1.0),  # as Mission Planner writes it
    at(WP, 4, 4, -2.0074, param2=1.5),
    at(WP, 5, 4, -2.995, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, param1=2.5, param4=math.nan),  # QGC: NaN yaw
    at(WP, 6, 4, -0.004),
    at(WP, 7, 4, -8.19, param3=1.0, param4=45.0),
    at(M.MAV_CMD_CONDITION_DELAY, 1, 1, -1.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, param1=3.5),
    at(M.MAV_CMD_DO_JUMP, param1=2, param2=1),
    at(LOITER, 8, 4, -2.0, param3=-3.5),
    at(LAND, 8, 4, 0.0),
    at(RTL, 8, 4, -2.0),
    name="readback")


# -- what a client sees ------------------------------------------------------------------------

@dataclass
class Seen:
    """One scenario as the client saw it (times are the vehicle's clock, s)."""
    readback: list = field(default_factory=list)
    current: list = field(default_factory=list)     # (seq, state), consecutive duplicates dropped
    reached: list = field(default_factory=list)
    modes: list = field(default_factory=list)       # (mode, armed), consecutive duplicates dropped
    texts: list = field(default_factory=list)
    end: tuple = ()                                  # (east, north, z) at the end
    extra: dict = field(default_factory=dict)


class Observer:
    """Records MISSION_CURRENT, REACHED, modes and texts from ``link`` into the current Seen."""

    def __init__(self, link):
        self.link, self.seen = link, None
        link.add_listener(self._on)

    def start(self) -> Seen:
        self.seen = Seen()
        return self.seen

    def stop(self) -> None:
        self.seen = None

    def _on(self, name: str, f: dict) -> None:
        s = self.seen
        if s is None:
            return
        if name == "MISSION_CURRENT":
            key = (f["seq"], f.get("mission_state"))
            if not s.current or s.current[-1] != key:
                s.current.append(key)
        elif name == "MISSION_ITEM_REACHED":
            s.reached.append(f["seq"])
        elif name == "HEARTBEAT" and f.get("type") == M.MAV_TYPE_SUBMARINE:
            key = (f["custom_mode"], bool(f["base_mode"] & M.MAV_MODE_FLAG_SAFETY_ARMED))
            if not s.modes or s.modes[-1] != key:
                s.modes.append(key)
        elif name == "STATUSTEXT":
            t = f["text"]
            s.texts.append((t.decode(errors="replace") if isinstance(t, (bytes, bytearray)) else str(t)).rstrip("\x00"))


def wait_sim(link, predicate, sim_s: float, wall_s: float) -> bool:
    """Wait until ``predicate(status)`` or ``sim_s`` of the vehicle's clock pass (bounded by wall)."""
    t0 = link.wait_status(lambda s: s.fix_time_s is not None, wall_s).fix_time_s
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        st = link.status()
        if predicate(st):
            return True
        if st.fix_time_s - t0 >= sim_s:
            return False
        time.sleep(0.01)
    return False


def where(link) -> tuple[float, float, float]:
    st = link.status()
    e, n = en(st.lat, st.lon)
    return (round(e, 2), round(n, 2), round(st.z, 2))


def fly(link, obs: Observer, m: Mission, until, *, sim_s: float, then_s: float, wall_s: float) -> Seen:
    """Hold, upload ``m``, set-current 1, AUTO; watch until ``until(status, seen)`` (plus ``then_s``)."""
    if link.status().mode == ArduSubMode.AUTO:
        handoff.hold(link, timeout=wall_s)
    link.upload(m)
    handoff.resume(link, seq=1)
    seen = obs.start()
    wait_sim(link, lambda s: until(s, seen), sim_s, wall_s)
    wait_sim(link, lambda s: False, then_s, wall_s)
    obs.stop()
    seen.end = where(link)
    return seen


def scenarios(link) -> dict[str, Seen]:
    """Run every scenario on one vehicle, in order; what the client saw in each."""
    obs = Observer(link)
    out = {}
    # a SITL just booted answers MISSION_COUNT with NO_SPACE until its storage is up: wait for fixes
    link.wait_status(lambda s: s.lat is not None, 60)
    link.upload(READBACK)
    out["readback"] = Seen(readback=list(link.download().items[1:]))
    # AUTO and POSHOLD need a position estimate (SITL: about 40 s simulated after boot)
    end = time.monotonic() + 60
    while True:
        try:
            link.arm()
            link.set_mode(ArduSubMode.POSHOLD)
            break
        except Exception:
            if time.monotonic() > end:
                raise
            time.sleep(0.5)
    # a DO item after a waypoint, then a loiter end; 6 m legs at 1 m depth
    out["loiter"] = fly(link, obs, mission(at(WP, 6, 0, -1.0), at(SPEED, frame=M.MAV_FRAME_MISSION, param1=1.0,
                                                                   param2=1.0, param3=-1.0),
                                           at(WP, 6, 6, -1.0), at(LOITER, 0, 6, -1.0), name="loiter"),
                        lambda s, seen: s.mission_seq == 4, sim_s=60, then_s=15, wall_s=30)
    out["rtl"] = fly(link, obs, mission(at(WP, 6, 6, -1.0), at(RTL, 3, 3, -1.0), name="rtl"),
                     lambda s, seen: s.mission_state == COMPLETE, sim_s=40, then_s=6, wall_s=30)
    out["land"] = fly(link, obs, mission(at(WP, 6, 0, -2.0), at(LAND, 6, 0, 0.0), name="land"),
                      lambda s, seen: s.mission_state == COMPLETE, sim_s=60, then_s=4, wall_s=30)
    # under way north at full speed, then hold(): how long, how far, how slow
    stop = fly(link, obs, mission(at(WP, 40, 0, -1.0), name="stop"),
               lambda s, seen: s.fix_time_s is not None and s.speed_m_s is not None and s.speed_m_s > 0.7
               and abs(s.z + 1.0) < 0.3, sim_s=40, then_s=3, wall_s=30)
    speed_sailing = link.status().speed_m_s
    speeds = []
    link.add_listener(lambda n, f: speeds.append((f["time_boot_ms"] / 1000, math.hypot(f["vx"], f["vy"]) / 100,
                                                  f["lat"] / 1e7, f["lon"] / 1e7))
                      if n == "GLOBAL_POSITION_INT" else None)
    t_wall = time.monotonic()
    link.set_mode(ArduSubMode.POSHOLD)  # measured from the ACK: the link's latency left out
    before = link.status()
    handoff.hold(link, timeout=20)
    t_wall = time.monotonic() - t_wall
    held = link.status()
    wait_sim(link, lambda s: False, 2.0, 10)
    after = link.status()
    # what a holding vehicle reports while a hand-over uploads its next mission (runner.py: a
    # COMPLETE counts only after an ACTIVE that came after the read-back)
    link.upload(mission(at(WP, 40, 6, -1.0), at(WP, 30, 6, -1.0), name="next"))
    wait_sim(link, lambda s: False, 1.5, 10)
    uploaded = link.status()
    stop.extra = dict(state_held=after.mission_state, state_after_upload=uploaded.mission_state,
                      mode_after_upload=uploaded.mode, speed_before=speed_sailing, speed_at_ack=before.speed_m_s,
                      hold_sim_s=held.fix_time_s - before.fix_time_s, hold_wall_s=t_wall, speed_held=held.speed_m_s,
                      past_m=en(held.lat, held.lon)[1] - en(before.lat, before.lon)[1],
                      drift_after_m=math.dist(en(after.lat, after.lon), en(held.lat, held.lon)),
                      max_speed_after=max(v for t, v, _, _ in speeds if t >= held.fix_time_s),
                      mode=after.mode)
    out["stop"] = stop
    link.set_mode(ArduSubMode.POSHOLD)
    link.disarm()
    return out


@pytest.fixture(scope="module")
def mock_seen():
    with MockVehicle(speedup=MOCK_SPEEDUP) as v, connect(v.url, "pymavlink", connect_timeout=10, **MOCK_LINK) as link:
        yield scenarios(link)


@pytest.fixture(scope="module")
def sitl_seen():
    parm = str(SITL_PARM) if SITL_PARM.exists() else None
    with ArduSubSITL.from_env(speedup=SITL_SPEEDUP, defaults=parm) as sitl, \
            connect(sitl.url, "pymavlink", connect_timeout=60, **LINK) as link:
        yield scenarios(link)


# -- mock only: the mock does what the SITL was measured doing -----------------------------------

def test_mock_readback_is_the_sitls(mock_seen):
    """The stored forms recorded on the SITL (tests/transport/data) for these kinds of items."""
    got = mock_seen["readback"].readback
    speed, speed_mp, wp, wp_nan, shallow, deep, delay, jump, loiter, land, rtl = got
    for it in (speed, speed_mp, delay, jump, rtl):
        assert (it.frame, it.x, it.y, it.z) == (M.MAV_FRAME_GLOBAL, 0, 0, 0.0), it
    assert (speed_mp.param1, speed_mp.param3) == (1.0, -1.0) and abs(speed_mp.param2 - 1.2) < 1e-6
    assert (wp.z, wp.param2, wp_nan.z, wp_nan.param1, wp_nan.param4) == (-2.0, 0.0, -2.990000009536743, 2.0, 0.0)
    assert shallow.z == 0.0 and deep.z == -8.179999351501465 and (deep.param3, deep.param4) == (0.0, 0.0)
    assert (delay.param1, jump.param1, jump.param2) == (3.5, 2.0, 1.0)
    assert (loiter.frame, loiter.param3) == (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, -3.0)
    assert (land.frame, land.param4) == (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 1.0)


def test_mock_loiter_end_never_completes(mock_seen):
    s = mock_seen["loiter"]
    # SITL: REACHED 2 (the DO item; the waypoint before it gets none), 3, then nothing for the loiter
    assert s.reached == [2, 3], s
    assert s.current == [(1, ACTIVE), (3, ACTIVE), (4, ACTIVE)], s
    assert s.modes == [(ArduSubMode.AUTO, True)], s
    assert math.dist(s.end[:2], (6.0, 0.0)) < 0.3, f"holds on the loiter point: {s.end}"


def test_mock_rtl_item_is_skipped_and_the_vehicle_holds(mock_seen):
    s = mock_seen["rtl"]
    # SITL: "Bad alt frame" (home is an absolute altitude), no REACHED for it, COMPLETE, holds at item 1
    assert s.reached == [1] and s.current == [(1, ACTIVE), (2, COMPLETE)], s
    assert "Bad alt frame" in s.texts and s.modes == [(ArduSubMode.AUTO, True)], s
    assert math.dist(s.end[:2], (6.0, 6.0)) < 0.3, f"holds on item 1, not sailed home (or to 0, 0): {s.end}"


def test_mock_land_surfaces_then_completes(mock_seen):
    s = mock_seen["land"]
    assert s.reached == [1, 2] and s.current == [(1, ACTIVE), (2, ACTIVE), (2, COMPLETE)], s
    assert s.modes == [(ArduSubMode.AUTO, True)] and s.end[2] > -0.3, s  # SITL: -0.11 m, armed in AUTO
    assert math.dist(s.end[:2], (0.0, 6.0)) < 0.3, s


def test_mock_poshold_stops_as_the_sitl_does(mock_seen):
    x = mock_seen["stop"].extra
    assert x["speed_before"] > 0.7
    # SITL: 0.82 m/s to under 0.1 m/s in 1.7 s, 0.63 m past the command point; hold() then needs
    # 0.5 s more of fixes under 0.1 m/s
    assert 1.6 <= x["hold_sim_s"] <= 3.5, x
    assert 0.3 <= x["past_m"] <= 1.2, x
    assert x["speed_held"] < 0.1 and x["max_speed_after"] < 0.1 and x["drift_after_m"] < 0.2, x
    assert x["mode"] == ArduSubMode.POSHOLD
    # SITL (2026-12-17): MISSION_CURRENT still says ACTIVE in POSHOLD, and after a new mission's
    # upload while holding; only the resume starts the new one (the service's end-of-part rule)
    assert x["state_held"] == x["state_after_upload"] == ACTIVE, x
    assert x["mode_after_upload"] == ArduSubMode.POSHOLD


# -- with the SITL: the mock and the real vehicle agree ------------------------------------------

@pytest.mark.sitl
@needs_sitl
def test_sitl_readback_is_the_mocks(sitl_seen, mock_seen):
    for s, m in zip(sitl_seen["readback"].readback, mock_seen["readback"].readback, strict=True):
        for f in ("command", "frame", "x", "y", "z", "param1", "param2", "param3", "param4", "autocontinue"):
            assert getattr(s, f) == getattr(m, f), f"item {s.seq} {f}: SITL {s}, mock {m}"


@pytest.mark.sitl
@needs_sitl
@pytest.mark.parametrize("scenario", ["loiter", "rtl", "land"])
def test_sitl_mission_ends_like_the_mock(sitl_seen, mock_seen, scenario):
    s, m = sitl_seen[scenario], mock_seen[scenario]
    assert s.reached == m.reached, (s, m)
    assert s.current == m.current, (s, m)
    assert s.modes == m.modes, (s, m)
    assert math.dist(s.end[:2], m.end[:2]) < 1.0 and abs(s.end[2] - m.end[2]) < 0.3, (s.end, m.end)
    if scenario == "rtl":
        assert "Bad alt frame" in s.texts


@pytest.mark.sitl
@needs_sitl
def test_sitl_hold_waits_for_a_real_stop_like_the_mock(sitl_seen, mock_seen):
    s, m = sitl_seen["stop"].extra, mock_seen["stop"].extra
    assert s["speed_before"] > 0.7 and s["speed_held"] < 0.1 and s["max_speed_after"] < 0.1, s
    # both are measured from the last fix before the POSHOLD ACK, which at 3 Hz comes up to 0.33 s
    # (0.3 m at 0.9 m/s) before it on each vehicle, and the hold's end is a fix too: in 4 runs the
    # SITL held in 2.33 s and 0.69-0.91 m, the mock in 2.29-3.01 s and 0.41-0.69 m (a clean
    # clone's run failed the old 0.5 m by 1 mm)
    assert abs(s["hold_sim_s"] - m["hold_sim_s"]) < 1.2, (s, m)
    assert abs(s["past_m"] - m["past_m"]) < 0.7, (s, m)
    assert s["mode"] == ArduSubMode.POSHOLD
    for k in ("state_held", "state_after_upload", "mode_after_upload"):
        assert s[k] == m[k], (k, s, m)


# -- WPNAV_RADIUS: the parameter protocol, and where MISSION_ITEM_REACHED fires -----------------
# Measured on the SITL (2026-12-16, speed-up 5, 20 m legs at 1 m/s, 1 m depth; distance of the
# last fix before each REACHED): WPNAV_RADIUS 5 cm: 0.05-0.06 m (and the third waypoint, 0.11 m
# off, never REACHED in 120 s); 50 cm: 0.16-0.18 m; 200 cm: 0.14-0.20 m; 500 cm: 0.14-0.18 m.
# ArduSub never makes a waypoint "fast" (it gives AC_WPNav no next leg), so each is reached when
# the s-curve target has arrived AND the vehicle is within WPNAV_RADIUS: a radius under the
# vehicle's tracking error (about 0.2 m here) delays REACHED, a larger one changes nothing. The
# mock does the same (sitl/navigation.py, ARRIVAL_M); 5 cm is left out here (the SITL may never
# get that close).

RADIUS_LEGS = ((10.0, 0.0), (10.0, 10.0))  # (north, east) of the waypoints after home


def radius_scenarios(link) -> dict:
    """Parameter reads and writes as a client sees them, then the distance to each waypoint at
    its REACHED with WPNAV_RADIUS 50 cm and 500 cm."""
    from gbnn_mission.errors import TransportError
    from gbnn_mission.transport.params import set_acceptance_radius

    out: dict = {}
    link.wait_status(lambda s: s.lat is not None, 60)
    out["default"] = link.get_param("WPNAV_RADIUS")
    out["float32"] = link.set_param("WPNAV_RADIUS", 150.4)
    out["unchecked"] = link.set_param("WPNAV_RADIUS", -5.0)  # stored: ArduSub checks no range
    try:
        link.get_param("NO_SUCH_PARAM")
        out["unknown"] = "answered"
    except TransportError as err:
        out["unknown"] = err.result
    out["set"] = set_acceptance_radius(link, 0.5)
    link.upload(mission(at(WP, 0.001, 0, -1.0), name="start"))
    end = time.monotonic() + 60
    while True:  # AUTO and POSHOLD need a position estimate (SITL: about 40 s simulated)
        try:
            link.arm()
            link.set_mode(ArduSubMode.POSHOLD)
            break
        except Exception:
            if time.monotonic() > end:
                raise
            time.sleep(0.5)
    fixes, at_reached = [], {}

    def on(name, f):
        if name == "GLOBAL_POSITION_INT":
            fixes.append(en(f["lat"] / 1e7, f["lon"] / 1e7))
        elif name == "MISSION_ITEM_REACHED" and fixes and f["seq"] not in at_reached:
            at_reached[f["seq"]] = fixes[-1]
    link.add_listener(on)
    for radius in (0.5, 5.0):
        set_acceptance_radius(link, radius)
        if link.status().mode == ArduSubMode.AUTO:
            handoff.hold(link, timeout=30)
        link.upload(mission(at(WP, 0.001, 0, -1.0), *(at(WP, n, e, -1.0) for n, e in RADIUS_LEGS), name="radius"))
        at_reached.clear()
        handoff.resume(link, seq=1)
        wait_sim(link, lambda s: s.mission_state == COMPLETE, 90, 45)
        legs = ((0.0, 0.0),) + RADIUS_LEGS
        out[f"reached_m_{radius:g}"] = {seq: round(math.dist(at_reached[seq], (e, n)), 2)
                                        for seq, (n, e) in enumerate(legs, start=1)
                                        if seq in at_reached and seq > 1}
    link.set_mode(ArduSubMode.POSHOLD)
    link.disarm()
    return out


@pytest.fixture(scope="module")
def mock_radius():
    with MockVehicle(speedup=MOCK_SPEEDUP) as v, connect(v.url, "pymavlink", connect_timeout=10, **MOCK_LINK) as link:
        yield radius_scenarios(link)


@pytest.fixture(scope="module")
def sitl_radius():
    parm = str(SITL_PARM) if SITL_PARM.exists() else None
    with ArduSubSITL.from_env(speedup=SITL_SPEEDUP, defaults=parm) as sitl, \
            connect(sitl.url, "pymavlink", connect_timeout=60, **LINK) as link:
        yield radius_scenarios(link)


def test_mock_params_answer_as_the_sitl_was_measured(mock_radius):
    r = mock_radius
    assert (r["default"].value, r["default"].type) == (200.0, M.MAV_PARAM_TYPE_REAL32)
    assert r["float32"].value == 150.39999389648438 and r["unchecked"].value == -5.0
    assert r["unknown"] == "TIMEOUT"  # silence for a name the vehicle lacks
    assert r["set"].describe() == "WPNAV_RADIUS set to 50 cm (0.5 m), read back 50"


@pytest.mark.parametrize("radius", ["0.5", "5"])
def test_mock_reaches_each_waypoint_where_the_sitl_does(mock_radius, radius):
    # SITL: 0.14-0.18 m from the waypoint (last fix before REACHED) at 50 and at 500 cm; a fix
    # every 1/3 s at up to 1 m/s: the last one before REACHED may be up to 0.33 m farther out
    got = mock_radius[f"reached_m_{radius}"]
    assert set(got) == {2, 3}, mock_radius
    assert all(d <= 0.15 + 0.35 for d in got.values()), mock_radius


@pytest.mark.sitl
@needs_sitl
def test_sitl_params_are_the_mocks(sitl_radius, mock_radius):
    for k in ("default", "float32", "unchecked"):
        assert sitl_radius[k] == mock_radius[k], (k, sitl_radius[k], mock_radius[k])
    assert sitl_radius["unknown"] == mock_radius["unknown"] == "TIMEOUT"
    assert sitl_radius["set"] == mock_radius["set"]


@pytest.mark.sitl
@needs_sitl
@pytest.mark.parametrize("radius", ["0.5", "5"])
def test_sitl_reaches_each_waypoint_where_the_mock_does(sitl_radius, mock_radius, radius):
    s, m = sitl_radius[f"reached_m_{radius}"], mock_radius[f"reached_m_{radius}"]
    assert set(s) == set(m) == {2, 3}, (s, m)
    assert all(d <= 0.5 for d in s.values()), s  # a 5 m radius does not make it 5 m short
    assert all(abs(s[k] - m[k]) < 0.4 for k in s), (s, m)
