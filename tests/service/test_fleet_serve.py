"""serve with a fleet: three mock ArduSubs (each on its own 127.0.0.1 port, sped up) share one
survey; one is killed mid-survey and the others finish its cells; it comes back and gets a share.

"Swept" is judged from each mock's true state, recorded at every simulation step (at most 0.1 s
of its clock whatever the speed-up, :class:`Recorded`) with the wall clock, against the service's
cell assignment at that moment (:attr:`Service.owner_history`): a cell is swept by a vehicle
when its true track passes within 0.3 cell of the centre while the cell is in its share. Transits
over another's share are allowed and not counted as sweeping. Every wait is bounded.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from gbnn_mission.errors import InputError
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from sitl.mock_vehicle import MockVehicle
from tests.service.conftest import (
    HOME,
    M_LAT,
    inside_clearance,
    polygon_feature,
    sim_sleep,
)

pytestmark = pytest.mark.slow

#: The mocks' speed-up (10 before).
SPEEDUP = 40.0
#: Over MAVSDK: the mavsdk_server process answers the mock's mission requests in wall time, and a
#: mock asks again after 1 s of its clock (as ArduSub does); at 50 (20 ms) an item sent twice
#: arrived out of sequence and the upload failed, under load. 25 gives it 40 ms.
MAVSDK_SPEEDUP = 25.0
#: The fleet's wall-clock knobs. rejoin_s and reconnect_s are as many of the mocks' seconds as they
#: were at speed-up 10 (10 s and 3 s): a vehicle comes back as far into the survey as it did
#: then. silent_s stays 1 s of wall time (40 s of the mocks'): it is how long a busy machine may
#: starve the link's reader before a live vehicle counts as silent, and that does not speed up.
SILENT_S = 1.0
REJOIN_S = 10.0 / SPEEDUP
RECONNECT_S = 3.0 / SPEEDUP
#: Ground-station heartbeats per second of a mock's clock (conftest.heartbeat_hz sends one): a
#: heartbeat thread kept waiting leaves a gap of that wait plus a period.
HEARTBEATS_PER_SIM_S = 4.0
#: The mock's GCS failsafe (5 s of its clock without a ground-station heartbeat) is 125 ms of wall
#: time at 40, and the test process's heartbeat threads (three, beside three mocks, their readers
#: and the service) are scheduled by a busy machine, not by the mocks' clock: under -n 2 on these
#: 2 cores gaps of 150-300 ms were measured between two heartbeats a mock received, and vehicles
#: disarmed so mid-survey at 25 and at 40. A recorded mock counts a ground station silent only
#: once it has heard none for this much wall time too (speed-up 10's 500 ms), then its 5 s.
GCS_SILENT_WALL_S = 0.5
SWEEP_REACH = 0.3   # cells: a lane through the centres passes at ~0
COVER_REACH = 0.45  # cells: the service's own rule (coverage.py)


def heartbeat_hz(mock) -> float:
    return HEARTBEATS_PER_SIM_S * mock.speedup


def wait(pred, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def events(service, kind):
    return [e for e in service.store.events(5000) if e["kind"] == kind]


def dock(east_m: float) -> tuple[float, float, float]:
    """A dock on the survey's south lane, ``east_m`` east of HOME (lat, lon, alt)."""
    return (HOME[0], HOME[1] + east_m / (M_LAT * np.cos(np.radians(HOME[0]))), 0.0)


class Recorded(MockVehicle):
    """A mock that records its true state after every simulation step, with the wall clock:
    ``samples`` gets (monotonic time, lat, lon, z, armed, mode). A step is at most 0.1 s of the
    mock's clock at any speed-up (0.2 m at 2 m/s) and none is missed on a busy machine, where a
    thread sampling every 10 ms of wall time sees a vehicle at speed-up 40 move 0.8 m or more.
    Its GCS failsafe waits GCS_SILENT_WALL_S of wall time before its own 5 s."""

    def __init__(self, *args, samples: list | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.samples = [] if samples is None else samples
        self._hb_seen: float | None = None  # the mock's last ground-station heartbeat (its clock)
        self._hb_wall = 0.0                 # ... and when it came (wall)

    def _step(self, dt: float) -> None:
        hb = self._last_gcs_hb  # set by the mock when a heartbeat arrives
        if hb is not None and hb != self._hb_seen:
            self._hb_wall = time.monotonic()
        if hb is not None and time.monotonic() - self._hb_wall < GCS_SILENT_WALL_S:
            self._last_gcs_hb = self.sim_time  # heard within GCS_SILENT_WALL_S: not silent yet
        self._hb_seen = self._last_gcs_hb
        super()._step(dt)
        self.samples.append((time.monotonic(), *self.nav.latlon(), self.nav.z, self.armed, self.mode))


def samples_of(mocks: dict) -> dict[str, list]:
    """Each vehicle's recorded true states (a mock that came back appends to its predecessor's)."""
    return {name: m.samples for name, m in mocks.items()}


def _at_cells(grid, rows, reach: float):
    """(y, x, ok) of each row's true position: the cell whose centre lies within ``reach`` cell of
    it, ok False where none does. ``reach`` < 0.5: only the centre of the cell the point is in can
    be that near, so this is the same as testing every centre."""
    lon = np.array([r[2] for r in rows], float)
    lat = np.array([r[1] for r in rows], float)
    e, n = grid.lonlat_to_metres(lon, lat)
    u, w = grid.frame.to_grid(e, n)
    u, w = np.asarray(u, float) / grid.cell_size, np.asarray(w, float) / grid.cell_size
    x, y = np.floor(u).astype(int), np.floor(w).astype(int)
    ok = (u - x - 0.5) ** 2 + (w - y - 0.5) ** 2 <= reach ** 2
    ok &= (x >= 0) & (x < grid.width) & (y >= 0) & (y < grid.height)
    return np.where(ok, y, 0), np.where(ok, x, 0), ok


def sailing(rows) -> list:
    """The rows of a vehicle armed in AUTO."""
    return [r for r in rows if r[4] and r[5] == ArduSubMode.AUTO]


def swept_cells(service, samples: dict) -> dict[str, np.ndarray]:
    """Per vehicle, [y, x] cells its true track swept while they were in its share."""
    grid = service.grid
    times = np.array([t for t, _ in service.owner_history])
    owners = np.stack([o for _, o in service.owner_history]) if service.owner_history else None
    out = {}
    for v in service.vehicles:
        mine = np.zeros(grid.navigable.shape, bool)
        rows = sailing(samples[v.name])
        if rows and owners is not None:
            k = np.searchsorted(times, np.array([r[0] for r in rows]), side="right") - 1
            y, x, ok = _at_cells(grid, rows, SWEEP_REACH)
            ok &= k >= 0
            ok &= owners[np.maximum(k, 0), y, x] == v.index
            mine[y[ok], x[ok]] = True
        out[v.name] = mine
    return out


def passed_cells(service, samples: dict) -> np.ndarray:
    """[y, x] cells any vehicle's true track passed over (within 0.45 cell), armed in AUTO."""
    out = np.zeros(service.grid.navigable.shape, bool)
    for rows in samples.values():
        rows = sailing(rows)
        if rows:
            y, x, ok = _at_cells(service.grid, rows, COVER_REACH)
            out[y[ok], x[ok]] = True
    return out


@pytest.fixture
def fleet_files(tmp_path):
    """A 100 m x 60 m survey (60 cells at 10 m) whose south lane runs through the docks."""
    f = tmp_path / "survey.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 55, 95, name="box")]}))
    return f


@pytest.fixture
def small_files(tmp_path):
    """Its south half: 100 m x 30 m, 30 cells at 10 m (ten a vehicle), for the tests whose property
    does not need the whole survey; it sails in half the time."""
    f = tmp_path / "small.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [polygon_feature(-5, -5, 25, 95, name="box")]}))
    return f


def start_mocks(docks_east, speedup: float = SPEEDUP) -> dict:
    """Recorded mocks v1, v2, ... on free 127.0.0.1 ports, docked ``docks_east`` m east of HOME
    (those started are stopped if one fails)."""
    out = {}
    try:
        for k, east in enumerate(docks_east):
            out[f"v{k + 1}"] = Recorded(speedup=speedup, home=dock(east)).start()
    except BaseException:
        for m in out.values():
            m.stop()
        raise
    return out


@pytest.fixture
def mocks(request):
    """Three mocks, each on its own free 127.0.0.1 port, docked 0, 40 and 80 m east of HOME (at
    SPEEDUP, or the speed-up given as the fixture's parameter)."""
    out = start_mocks((0.0, 40.0, 80.0), getattr(request, "param", SPEEDUP))
    try:
        yield out
    finally:
        for m in out.values():
            if m is not None:
                m.stop()


#: The end of the missions in the tests that divide the survey again mid-way (a dropout, a rejoin,
#: a restart). With the default loiter a vehicle done stays at depth at its last waypoint for ever,
#: and a share given late in the survey whose track passes it within the separation and the
#: sideways margins (5 + 1.4 m: under a 10 m cell) waits for it for ever (separation-hold every 5 s
#: of its clock; seen at speed-up 40 in 1 run of 10 of the failsafe test): a limit of the service
#: the tests are not about. The three-vehicle and obstacle tests keep the default.
REDIVIDE_END = "surface"


def fleet_config(tmp_path, survey, mocks, *, cell: float = 10.0, transport: str = "pymavlink",
                 end: str = "loiter", **fleet) -> ServiceConfig:
    return ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": cell, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "speed_m_s": 2.0, "end": end},
        "vehicle": [{"name": name, "connect": m.url, "transport": transport, "timeout_s": 10.0,
                     "heartbeat_hz": heartbeat_hz(m)} for name, m in mocks.items()],
        # a small survey: 2 cells (the default) cannot be kept between vehicles that loiter at their ends
        "fleet": {"silent_s": SILENT_S, "rejoin_s": REJOIN_S, "reconnect_s": RECONNECT_S, "separation_m": 5.0,
                  **fleet},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.2},
    })


def check_once_each(service, samples):
    """Every reachable cell passed over by some true track, and none swept by two vehicles."""
    st = service.status()
    assert st["coverage_rate"] == 1.0, st
    reach = service.reachable()
    passed = passed_cells(service, samples)
    missed = reach & ~passed
    assert not missed.any(), f"{int(missed.sum())} reachable cells no true track passed over"
    swept = swept_cells(service, samples)
    count = np.sum(list(swept.values()), axis=0)
    assert int(np.count_nonzero(count > 1)) == 0, "cells swept by more than one vehicle"
    return swept


# -- config ---------------------------------------------------------------------------------

def test_vehicle_entries_make_a_fleet_and_a_single_table_does_not(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[survey]\nfile = "s.geojson"\ncell_size_m = 4\n'
                 '[[vehicle]]\nconnect = "tcpout://127.0.0.1:5760"\n'
                 '[[vehicle]]\nname = "blue"\nconnect = "tcpout://127.0.0.1:5770"\ntransport = "mavsdk"\n'
                 'dock = "-42.8781,147.3322"\n[fleet]\nsilent_s = 2.5\n')
    cfg = ServiceConfig.from_file(f)
    assert cfg.is_fleet and [v.name for v in cfg.vehicles] == ["v1", "blue"]
    assert cfg.vehicles[1].transport == "mavsdk" and cfg.vehicles[1].dock_latlon == (-42.8781, 147.3322)
    assert cfg.vehicle == cfg.vehicles[0] and cfg.fleet.silent_s == 2.5
    single = ServiceConfig.from_dict({"survey": {"file": "s", "cell_size_m": 4},
                                      "vehicle": {"connect": "tcpout://127.0.0.1:5760"}})
    assert not single.is_fleet and single.vehicles == ()


@pytest.mark.parametrize("vehicles, words", [
    ([{"connect": "tcpout://127.0.0.1:1"}, {"connect": "tcpout://127.0.0.1:1"}], "same connect URL"),
    ([{"connect": "a", "name": "x"}, {"connect": "b", "name": "x"}], "named alike"),
    ([{"connect": "a"}, {"connect": "b", "dock": "200,1"}], r"vehicle\[2\]\.dock"),
    ([{"connect": "a"}, {"name": "b"}], r"vehicle\[2\]\.connect"),
    ([{"connect": "a", "name": "a b"}], r"vehicle\[1\]\.name"),
    ([], "at least one"),
])
def test_bad_vehicle_entries_name_the_entry(vehicles, words):
    with pytest.raises(InputError, match=words):
        ServiceConfig.from_dict({"survey": {"file": "s", "cell_size_m": 4}, "vehicle": vehicles})


def test_a_division_with_end_rtl_returns_each_vehicle_to_its_dock(tmp_path, fleet_files):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from gbnn_mission.fleet import divide
    from gbnn_mission.fleet.assign import missions_home
    docks = [dock(0.0), dock(40.0)]
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(fleet_files), "cell_size_m": 10.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "end": "rtl"},
        "vehicle": [{"connect": f"tcpout://127.0.0.1:{9 + k}", "dock": f"{d[0]:.7f},{d[1]:.7f}"}
                    for k, d in enumerate(docks)],
        "service": {"state_dir": str(tmp_path / "state"), "port": 0}})
    service = Service(cfg)  # not started: nothing connects
    try:
        starts = [(3, 3), (7, 4)]  # mid-survey: where the vehicles hold, not their docks
        held = [tuple(service.grid.cell_to_lonlat([c])[0][::-1]) for c in starts]
        fp = divide(service.grid, starts, launch_latlons=held, options=service.options, separation_m=0.0)
        for v, vp, d in zip(service.vehicles, fp.vehicles, docks):
            planned = vp.plan.missions
            assert abs(planned[-1].items[-1].lat - held[v.index][0]) < 1e-6  # divide's: back to where it held
            missions = missions_home(service.grid, vp, service.options, v.home)
            last = missions[-1].items[-1]
            assert last.command == mavlink.MAV_CMD_NAV_LAND
            assert abs(last.lat - d[0]) < 1e-6 and abs(last.lon - d[1]) < 1e-6, "lands at its dock"
            assert abs(missions[0].items[0].lat - d[0]) < 1e-6, "home is the dock"
            # the survey part is the plan's own: the same first waypoints
            assert [(it.lat, it.lon) for it in missions[0].items[1:6]] == \
                [(it.lat, it.lon) for it in planned[0].items[1:6]]
    finally:
        service.stop()


def test_a_hand_over_that_fails_after_its_read_back_keeps_its_version_in_the_state_folder(tmp_path, fleet_files):
    # the vehicle holds the verified mission (its resume failed): a restarted service numbers the
    # next one after it, never the same version for another mission
    from gbnn_mission.errors import TransportError
    from gbnn_mission.fleet import divide
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(fleet_files), "cell_size_m": 10.0, "lane_angle": 0.0},
        "vehicle": [{"connect": f"tcpout://127.0.0.1:{9 + k}"} for k in range(2)],
        "service": {"state_dir": str(tmp_path / "state"), "port": 0}})
    service = Service(cfg)  # not started: nothing connects
    try:
        starts = [(1, 1), (8, 4)]
        fp = divide(service.grid, starts, launch_latlons=[tuple(service.grid.cell_to_lonlat([c])[0][::-1])
                                                          for c in starts], options=service.options)
        v, vp = service.vehicles[0], fp.vehicles[0]

        class Link:  # the upload verified, then the resume refused
            def upload(self, mission):
                return mission

            def status(self):
                from gbnn_mission.transport.base import VehicleStatus
                return VehicleStatus(lat=vp.launch_latlon[0], lon=vp.launch_latlon[1], armed=True,
                                     mode=ArduSubMode.POSHOLD)

            def statustexts(self):
                return []

            def link_lost(self):
                return False

            def close(self):
                pass

        def refuse(*_a, **_k):
            raise TransportError("AUTO refused", call="set_mode", result="DENIED")

        v.link, v.operate = Link(), True
        service._resume = refuse
        assert service._give(v, vp, "test", service.free(), False) is None and v.state == "held"
        assert v.version == 1 and "AUTO refused" in v.last_error
    finally:
        service.stop()
    assert Service(cfg).vehicles[0].version == 1, "the state folder has the version the vehicle holds"


# -- three mock vehicles --------------------------------------------------------------------

@pytest.mark.parametrize("transport, mocks, survey, cells", [
    ("pymavlink", SPEEDUP, "fleet_files", 60),
    # three links made at once crashed MAVSDK's native library (made one at a time now); slower
    # (MAVSDK_SPEEDUP), on the small survey
    ("mavsdk", MAVSDK_SPEEDUP, "small_files", 30),
], indirect=["mocks"], ids=["pymavlink", "mavsdk"])
def test_three_vehicles_cover_the_survey_each_cell_swept_once(request, tmp_path, mocks, transport, survey, cells):
    service = Service(fleet_config(tmp_path, request.getfixturevalue(survey), mocks, transport=transport))
    try:
        service.start()
        st = service.status()
        assert [v["name"] for v in st["vehicles"]] == ["v1", "v2", "v3"]
        assert len({v["colour"] for v in st["vehicles"]}) == 3
        assert all(v["share_cells"] > 0 and v["mission_version"] == 1 for v in st["vehicles"]), st["vehicles"]
        # every cell is someone's: still to cover in a share, or already swept (a vehicle handed
        # over first may have swept its entry cell while the others' hand-overs ran)
        assert sum(v["share_cells"] for v in st["vehicles"]) + st["covered_cells"] == cells, st["vehicles"]
        assert service.wait_done(90), service.status()
    finally:
        service.stop()
    swept = check_once_each(service, samples_of(mocks))
    for name, own in swept.items():
        assert own.sum() >= cells // 6, f"{name} swept only {int(own.sum())} cells of the {cells}"
    mine = np.sum(list(swept.values()), axis=0)
    assert sum(int(c.sum()) for c in swept.values()) == cells, \
        f"cells no vehicle swept while in its share (y, x): {np.argwhere(service.reachable() & (mine == 0)).tolist()}"
    for m in mocks.values():
        assert not m.entered_obstacle()
    lines = service.track_geojson()["features"]
    assert sorted(f["properties"]["vehicle"] for f in lines) == ["v1", "v2", "v3"]


def test_a_vehicle_killed_mid_survey_the_others_finish_its_cells_and_it_comes_back(tmp_path, fleet_files, mocks):
    service = Service(fleet_config(tmp_path, fleet_files, mocks, end=REDIVIDE_END))
    port = mocks["v2"].link.address[1]
    try:
        service.start()
        assert service.shares()["v2"] > 0
        # a tenth covered: it is found silent SILENT_S later (40 s of the others' clock, some 30%
        # more) and comes back with a third of the survey or more left
        wait(lambda: service.status()["coverage_rate"] > 0.1, 90, "a tenth covered")
        mocks["v2"].stop()  # killed: its link goes silent
        killed = time.monotonic()
        out = wait(lambda: events(service, "dropout"), 10, "the dropout")[0]
        assert out["vehicle"] == "v2" and "link silent" in out["cause"] and out["cells"] > 0
        heard = service.vehicles[1].status()  # the last fix the service had of it
        div = wait(lambda: [d for d in service.divisions if "dropped out" in d["reason"]
                            and "all_verified_s" in d], 15, "the re-division")[0]
        assert div["vehicles"] == ["v1", "v3"] and div["cells"] > 0
        assert div["all_verified_s"] < 5.0, div  # the 2 s target is bench/fleet_serve.py's
        assert time.monotonic() - killed < 15
        # the division's shares (the live ones shrink as v1 and v3 sail them): every cell left is
        # v1's or v3's, none v2's
        shared = service.owner_history[-1][1]
        assert service.shares()["v2"] == 0 and not (shared == 1).any()
        assert int(np.count_nonzero(shared == 0) + np.count_nonzero(shared == 2)) == div["cells"]
        # it comes back (on the same port, from its dock) and is given a share again
        mocks["v2"] = Recorded(f"tcp://127.0.0.1:{port}", speedup=SPEEDUP, home=dock(40.0),
                               samples=mocks["v2"].samples).start()
        wait(lambda: events(service, "rejoin"), 30, "v2 back")
        t_back = time.monotonic()
        again = wait(lambda: [d for d in service.divisions if "back" in d["reason"]
                              and "all_verified_s" in d], 15, "the division with v2")[0]
        # before, it "rejoined" while still silent (between fleet.silent_s and the transport's
        # link_timeout_s: not yet declared lost), could not be held and was left out, again and again
        assert "v2" in again["vehicles"], [e["message"] for e in events(service, "dropout")]
        assert (service.owner_history[-1][1] == 1).any(), "v2 has a share again"
        assert service.wait_done(150), service.status()
    finally:
        service.stop()
    # what it swept between the last fix the service heard and its death the service cannot know
    # of: those cells are rightly swept again by the vehicle given them (a few, more on a loaded
    # machine, where the fixes in flight are more)
    samples = samples_of(mocks)
    rows = samples["v2"]
    before = [k for k, r in enumerate(rows) if r[0] <= killed]
    if before and heard.lat is not None:
        k = min(before, key=lambda k: (rows[k][1] - heard.lat) ** 2 + (rows[k][2] - heard.lon) ** 2)
        samples["v2"] = rows[:k + 1] + [r for r in rows[k + 1:] if r[0] > killed]
    swept = check_once_each(service, samples)
    # its share once back: a cell or two when the others were quick (a loaded machine), else more
    back_share = max((int((o == 1).sum()) for t, o in service.owner_history if t >= t_back), default=0)
    assert back_share < 3 or swept["v2"].sum() > 0, ([int((o == 1).sum()) for _, o in service.owner_history],
                                   [e["message"] for e in service.store.events(5000) if e.get("vehicle") == "v2"][-15:])
    # a share of a cell or two may be swept by the others' legs past it before it sails (then its
    # replan finds nothing left): it must sail only a share that is more
    v2_after = [s for s in sailing(mocks["v2"].samples) if s[0] > killed]
    assert back_share < 3 or v2_after, "the vehicle that came back sailed its share"


def test_an_obstacle_replans_only_the_vehicles_whose_mission_it_touches(tmp_path, fleet_files, mocks):
    service = Service(fleet_config(tmp_path, fleet_files, mocks))
    try:
        service.start()
        owner = service.owner.copy()
        # an obstacle on cells of v3's share only (its far side), clearance 1 m
        ys, xs = np.nonzero(owner == 2)
        x = int(xs.max())
        y = int(np.median(ys[xs == x]))
        lon, lat = service.grid.cell_to_lonlat([(x, y)])[0]
        n = (lat - HOME[0]) * M_LAT
        e = (lon - HOME[1]) * M_LAT * np.cos(np.radians(HOME[0]))
        service.add_obstacles(json.dumps(polygon_feature(n - 2, e - 2, n + 2, e + 2, id="buoy", buffer_m=1.0)),
                              source="api")
        wait(lambda: any(e.get("vehicle") == "v3" and e.get("version", 0) >= 2 for e in events(service, "mission")),
             20, "v3 replanned")
        kept = {e["vehicle"] for e in events(service, "kept")}
        assert {"v1", "v2"} <= kept
        assert all(e.get("version") == 1 for e in events(service, "mission") if e.get("vehicle") in ("v1", "v2"))
        assert service.wait_done(90), service.status()
        assert service.status()["coverage_rate"] == 1.0
        assert not inside_clearance(service, mocks, "buoy"), "a vehicle sailed inside the buoy's clearance"
    finally:
        service.stop()


def test_a_vehicle_that_disarms_drops_out_is_never_rearmed_unasked_and_rejoins_once_armed(tmp_path, fleet_files,
                                                                                         mocks):
    # the single vehicle's rule (issue 22), now the fleet's too: a leak or the battery may have
    # disarmed it, so only someone else arms it again (before, the fleet armed it after rejoin_s)
    service = Service(fleet_config(tmp_path, fleet_files, mocks, end=REDIVIDE_END))
    v3 = mocks["v3"]
    try:
        service.start()
        wait(lambda: service.status()["coverage_rate"] > 0.2, 90, "a fifth covered")
        with v3._lock:
            v3._disarm("Leak failsafe")  # the vehicle's own doing: STATUSTEXT and disarmed
        disarmed = time.monotonic()
        out = wait(lambda: events(service, "dropout"), 10, "the dropout")[0]
        assert out["vehicle"] == "v3" and ("failsafe" in out["cause"] or "disarmed" in out["cause"]), out
        div = wait(lambda: [d for d in service.divisions if "dropped out" in d["reason"]
                            and "all_verified_s" in d], 15, "the re-division")[0]
        assert div["vehicles"] == ["v1", "v2"] and service.shares()["v3"] == 0
        time.sleep(3 * REJOIN_S)
        assert not v3.armed and not events(service, "rejoin"), "armed again unasked"
        with v3._lock:  # the operator arms it, holding (as from QGroundControl)
            v3.mode = ArduSubMode.POSHOLD
            v3.armed = True
        armed = time.monotonic()
        wait(lambda: events(service, "rejoin"), 20, "v3 back once armed")
        again = wait(lambda: [d for d in service.divisions if "back" in d["reason"]
                              and "all_verified_s" in d], 15, "the division with v3")[0]
        assert again["vehicles"] == ["v1", "v2", "v3"]
        assert events(service, "rejoin")[0]["t"] - time.time() + time.monotonic() >= armed + REJOIN_S - 0.1
        assert service.wait_done(150), service.status()
    finally:
        service.stop()
    check_once_each(service, samples_of(mocks))
    first = next(s for s in v3.samples if s[0] > disarmed and s[4])
    assert first[0] >= armed - 0.1, f"armed {first[0] - disarmed:.2f} s after it disarmed, before the operator"


def test_serve_with_vehicle_entries_flies_the_fleet_until_done(tmp_path, small_files, mocks, capsys):
    from gbnn_mission.cli import main
    entries = "".join(f'[[vehicle]]\nname = "{name}"\nconnect = "{m.url}"\nheartbeat_hz = {heartbeat_hz(m)}\n'
                      for name, m in mocks.items())
    f = tmp_path / "fleet.toml"
    f.write_text(f'[survey]\nfile = "{small_files}"\ncell_size_m = 10.0\nlane_angle = 0.0\n'
                 '[mission]\ndepth_m = 2.0\nspeed_m_s = 2.0\nend = "surface"\n' + entries +
                 f'[fleet]\nseparation_m = 5.0\n[service]\nstate_dir = "{tmp_path / "state"}"\nport = 0\n')
    assert main(["serve", "--config", str(f), "--exit-when-done"]) == 0
    out = capsys.readouterr().out
    assert "done, coverage 100.0% (30/30 cells)" in out, out
    for name in mocks:
        assert f"  {name}: done, mission v" in out
    assert (tmp_path / "state" / "vehicles" / "v2" / "missions" / "v1.json").exists()


def test_a_restarted_fleet_service_resumes_the_survey_from_its_state_folder(tmp_path, small_files, mocks):
    cfg = fleet_config(tmp_path, small_files, mocks, end=REDIVIDE_END)
    first = Service(cfg)
    try:
        first.start()
        wait(lambda: first.status()["coverage_rate"] > 0.3, 90, "30% covered")
    finally:
        first.stop()  # the vehicles go on (then disarm: the GCS failsafe); the state is flushed
    kept = first.covered()
    versions = {v.name: v.version for v in first.vehicles}
    again = Service(cfg)
    try:
        assert again.store.resumed and (again.covered() == kept).all(), "every covered cell reloaded"
        again.start()
        restarted = events(again, "start")[-1]
        assert restarted["message"] == "resumed from the state folder"
        assert not (again.owner[kept] >= 0).any(), "no covered cell is given out again"
        # mission versions go on: each vehicle's first mission after the restart is the one after
        # its last. A hand-over that failed in start() is retried by the loop: waited for (1 run of
        # 10 with three workers had a version not yet up when start() returned)
        try:
            wait(lambda: all(v.version > versions[v.name] for v in again.vehicles), 30, "every vehicle's next mission")
        except AssertionError as err:
            since = [(e["kind"], e["message"]) for e in again.store.events(5000) if e["t"] >= restarted["t"]]
            raise AssertionError(f"{err}: versions {versions} -> {[v.version for v in again.vehicles]}; {since}") from None
        first_after = {}
        for e in events(again, "mission"):
            if e["t"] >= restarted["t"]:
                first_after.setdefault(e["vehicle"], e["version"])
        assert first_after == {name: n + 1 for name, n in versions.items()}, "mission versions go on"
        assert again.wait_done(150), again.status()
        assert again.status()["coverage_rate"] == 1.0
    finally:
        again.stop()


def test_a_failsafe_text_drops_a_sailing_vehicle_out_and_it_holds_instead_of_sailing_on(tmp_path, fleet_files,
                                                                                        mocks):
    # rejoin_s: 60 s of its clock (30 s before), longer than the 12 s it is watched holding
    service = Service(fleet_config(tmp_path, fleet_files, mocks, end=REDIVIDE_END, rejoin_s=1.5))
    v1 = mocks["v1"]
    try:
        service.start()
        wait(lambda: service.status()["coverage_rate"] > 0.15 and v1.mode == 3 and v1.armed, 90, "v1 sailing")
        with v1._lock:
            v1._text("Battery failsafe")  # a warning only: the vehicle itself sails on in AUTO
        out = wait(lambda: events(service, "dropout"), 10, "the dropout")[0]
        assert out["vehicle"] == "v1" and out["cause"] == "failsafe: 'Battery failsafe'", out
        assert v1.wait_until(lambda m: m.mode == 16, 5), "switched to POSHOLD"
        sim_sleep(v1, 2.0)  # its braking
        lat0, lon0, _ = v1.position
        sim_sleep(v1, 10.0)  # in AUTO it would have sailed 20 m
        lat1, lon1, _ = v1.position
        held = time.time()
        moved = np.hypot((lat1 - lat0) * M_LAT, (lon1 - lon0) * M_LAT * np.cos(np.radians(lat0)))
        assert moved < 1.0, f"the dropped vehicle moved {moved:.1f} m"
        assert all(e["t"] > held for e in events(service, "rejoin")), "watched holding after it was back"
        div = wait(lambda: [d for d in service.divisions if "dropped out" in d["reason"]
                            and "all_verified_s" in d], 15, "the re-division")[0]
        assert div["vehicles"] == ["v2", "v3"] and service.shares()["v1"] == 0
        rejoin = wait(lambda: events(service, "rejoin"), 20, "v1 back after rejoin_s without a failsafe text")[0]
        assert rejoin["t"] - out["t"] >= 1.5, (rejoin, out)
        assert service.wait_done(150), service.status()
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


def test_a_fleet_vehicle_whose_sonar_alone_sees_a_rock_on_its_lane_sails_around_it(tmp_path, fleet_files, mocks):
    # before, service.sonar did nothing for [[vehicle]] entries: the vehicle sailed into the rock
    from shapely.geometry import LineString, Polygon

    service = Service(fleet_config(tmp_path, fleet_files, mocks))
    try:
        service.start()
        v3, mock3 = service.vehicles[2], mocks["v3"]
        # a rock on the middle of one of v3's lanes, 4 m square, that the service does not know of
        legs = [mock3._frame.to_en(it.lat, it.lon) for it in v3.current.mission.items[1:] if it.x or it.y]
        a, b = max(zip(legs, legs[1:]), key=lambda ab: abs(ab[1][1] - ab[0][1]))  # its longest north-south leg
        e, n = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        rock_en = Polygon([(e - 2, n - 2), (e + 2, n - 2), (e + 2, n + 2), (e - 2, n + 2)])
        assert LineString([a, b]).intersects(rock_en)
        rock = [(HOME[1] + x / (M_LAT * np.cos(np.radians(HOME[0]))), HOME[0] + y / M_LAT)
                for x, y in rock_en.exterior.coords[:-1]]
        for m in mocks.values():
            m.add_obstacle(rock)  # every vehicle's sonar can see it; only v3's lane crosses it
        wait(lambda: [o for o in service.obstacles.items.values() if o.source == "sonar"], 60, "a sonar obstacle")
        assert any("sonar contact" in e["message"] for e in events(service, "obstacles"))
        assert service.wait_done(120), service.status()
        for name, m in mocks.items():
            assert not m.entered_obstacle(), f"{name} sailed into the rock"
        assert service.status()["coverage_rate"] == 1.0
    finally:
        service.stop()


def test_an_obstacle_posted_while_a_vehicle_replans_is_checked_against_its_new_mission(tmp_path, fleet_files, mocks,
                                                                                       monkeypatch):
    # before, the vehicle being replanned was logged "kept ... is clear" unchecked and handed the
    # plan made on the old map: it sailed into the obstacle posted meanwhile
    from gbnn_mission.path.route import route_clear
    from gbnn_mission.service import handover as fleet_module

    service = Service(fleet_config(tmp_path, fleet_files, mocks))
    posted = {}
    real = fleet_module.replan

    def replan_then_post(*args, **kwargs):
        r = real(*args, **kwargs)
        if not posted and len(r.route.cells) > 4:  # the first replan: an obstacle on its new route
            x, y = (int(c) for c in r.route.cells[len(r.route.cells) // 2])
            lon, lat = service.grid.cell_to_lonlat([(x, y)])[0]
            n, e = (lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LAT * np.cos(np.radians(HOME[0]))
            service.add_obstacles(json.dumps(polygon_feature(n - 2, e - 2, n + 2, e + 2, id="late", buffer_m=1.0)),
                                  source="api")
            posted["cell"] = (x, y)
        return r

    monkeypatch.setattr(fleet_module, "replan", replan_then_post)
    try:
        service.start()
        v3 = service.vehicles[2]
        ys, xs = np.nonzero(service.owner == 2)
        x = int(xs.max())
        y = int(np.median(ys[xs == x]))
        lon, lat = service.grid.cell_to_lonlat([(x, y)])[0]
        n, e = (lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LAT * np.cos(np.radians(HOME[0]))
        service.add_obstacles(json.dumps(polygon_feature(n - 2, e - 2, n + 2, e + 2, id="first", buffer_m=1.0)),
                              source="api")
        wait(lambda: posted, 20, "the obstacle posted during v3's replan")
        # v3's mission is planned again with it: its legs clear of every obstacle known
        wait(lambda: v3.current is not None and v3.state in ("running", "done")
             and route_clear(v3.current.path, service.free()), 30, "v3's mission clear of the late obstacle")
        assert service.wait_done(120), service.status()
        assert not inside_clearance(service, mocks, "late"), "a vehicle sailed inside the late obstacle's clearance"
    finally:
        service.stop()
