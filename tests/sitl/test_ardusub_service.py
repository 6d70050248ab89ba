"""The replanning service on the real ArduSub SITL (marked ``sitl``): the three end actions flown to
the end with the state the service reports, a survey split into parts flown part by part, the
obstacle-ahead hand-over checked against the vehicle's own track, and the service killed
(SIGKILL) and restarted mid-survey. The vehicle's clock (time_boot_ms) times everything."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import Point, Polygon

from gbnn_mission.service.runner import Service
from gbnn_mission.transport import ArduSubMode
from tests.sitl.conftest import (
    HOME,
    box_geojson,
    ll,
    ne,
    service_config,
    sim_wait,
    sitl_tier,
    wait_for,
)

pytestmark = [*sitl_tier, pytest.mark.timeout(300)]


def near_vehicle(tmp_path, rec, n0, e0, n1, e1):
    """A survey box north n0..n1, east e0..e1 metres from where the vehicle is now (tests share
    one SITL; each starts where the last one left the vehicle)."""
    n, e = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)
    return box_geojson(tmp_path / "box.geojson", n + n0, e + e0, n + n1, e + e1)


def events(service, kind):
    return [e for e in service.store.events(1000) if e["kind"] == kind]


@pytest.mark.parametrize("end", ["loiter", "surface", "rtl"])
def test_end_action_flown_to_the_end(tmp_path, vehicle, open_link, end):
    """16 m x 12 m at 4 m cells; the service reports done at the last survey waypoint whatever
    the end item, and the vehicle then does what ArduSub does with that end item."""
    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    survey = near_vehicle(tmp_path, rec, -2, -6, 14, 6)  # the vehicle (home for rtl) inside, on a cell
    service = Service(service_config(tmp_path, survey, vehicle.url, end=end))
    try:
        service.start()
        mission = service.vehicles[0].current.mission
        last_wp = service.vehicles[0].current.last_wp[0]
        if end != "rtl":
            assert len(mission) == last_wp + 2, "one end item after the last survey waypoint"
        assert service.wait_done(sim_wait(200)), service.status()
        t_done = rec.now
        st = service.status()
        assert st["state"] == "done" and st["coverage_rate"] == 1.0, st
        wait_for(lambda: rec.reached_at(last_wp) is not None, 5, "REACHED of the last waypoint on the watch link")
        # let the end item play out for 30 s of the vehicle's time
        wait_for(lambda: rec.now > t_done + 30, sim_wait(30), "30 s after done")
        st = service.status()
        assert st["state"] == "done"
        v = watch.status()
        last = rec.fixes[-1]
        lat, lon = mission.items[last_wp].lat, mission.items[last_wp].lon
        off = math.dist(ne(last.lat, last.lon), ne(lat, lon))
        if end == "loiter":
            # NAV_LOITER_UNLIM never completes: holds there in AUTO at depth, item = the loiter
            assert v.armed and v.mode == ArduSubMode.AUTO and v.mission_state == mavlink.MISSION_STATE_ACTIVE, v
            assert v.mission_seq == last_wp + 1
            assert off < 1.5 and abs(last.z + 2.0) < 0.2, (off, last.z)
        elif end == "surface":
            # NAV_LAND is ArduSub's surface: it rises at the last waypoint, then the mission completes
            assert last.z > -0.3, f"still at {-last.z:.2f} m 30 s after the surface item"
            assert off < 1.5 and v.armed and v.mission_state == mavlink.MISSION_STATE_COMPLETE, (off, v)
        else:
            # rtl is written as waypoints back home (ArduSub skips a RETURN_TO_LAUNCH item: "Bad alt
            # frame"), then NAV_LAND there: the service is done before it, the vehicle sails home
            # and surfaces, and the mission completes
            land = mission.items[-1]
            assert land.command == mavlink.MAV_CMD_NAV_LAND and last_wp + 2 < len(mission)
            wait_for(lambda: watch.status().mission_state == mavlink.MISSION_STATE_COMPLETE, sim_wait(120),
                     "the way home and the surfacing")
            wait_for(lambda: rec.fixes[-1].z > -0.3, sim_wait(30), "at the surface")
            last, v = rec.fixes[-1], watch.status()
            off = math.dist(ne(last.lat, last.lon), ne(land.lat, land.lon))
            assert off < 1.5 and v.armed, (off, v)
            assert not any("Bad alt frame" in t for _, t in rec.texts)
        print(f"end {end}: after done {v.mode_name} armed={v.armed} state={v.mission_state} seq={v.mission_seq} "
              f"{off:.1f} m from the last waypoint, z {last.z:.2f}; texts {[t for _, t in rec.texts][-4:]}")
    finally:
        service.stop()


def test_split_survey_flown_part_by_part(tmp_path, vehicle, open_link):
    """max_items 5 (home, 3 waypoints, end): the survey is flown in parts, each handed over when
    the last one finished, to 100%; no part on the vehicle exceeds 5 items."""
    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    survey = near_vehicle(tmp_path, rec, 0, -4, 16, 8)
    service = Service(service_config(tmp_path, survey, vehicle.url, max_items=5, end="loiter"))
    try:
        service.start()
        assert service.store.load_mission(1)["parts"] >= 2
        assert service.wait_done(sim_wait(400)), service.status()
        versions = [e["version"] for e in events(service, "mission")]
        parts = [e for e in events(service, "mission") if "part complete" in e["message"]]
        assert len(parts) >= 1, "the next part followed the first"
        assert all(len(service.store.load_mission(v)["items"]) <= 5 for v in versions)
        assert service.status()["coverage_rate"] == 1.0
        assert all(f.armed for f in rec.fixes if f.mode == ArduSubMode.AUTO and f.t > rec.fixes[0].t + 1), \
            "never disarmed while sailing"
    finally:
        service.stop()


def _lane_motion(rec):
    """(north, east, unit heading) when the vehicle sails a lane (north or south) at speed."""
    if len(rec.fixes) < 2:
        return None
    a, b = rec.fixes[-2], rec.fixes[-1]
    (n0, e0), (n1, e1) = ne(a.lat, a.lon), ne(b.lat, b.lon)
    dt = max(b.t - a.t, 1e-3)
    vn, ve = (n1 - n0) / dt, (e1 - e0) / dt
    if b.mode == ArduSubMode.AUTO and abs(vn) > 0.5 and abs(ve) < 0.15:
        return n1, e1, math.copysign(1.0, vn)
    return None


def test_obstacle_ahead_handover_keeps_the_clearance(tmp_path, vehicle, open_link):
    """An obstacle posted (HTTP API) 22 m ahead of the vehicle on its lane, clearance 3 m: the
    service holds, replans and resumes; the vehicle's own track never comes within the clearance,
    and the survey finishes with every reachable cell covered."""
    import httpx

    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    survey = near_vehicle(tmp_path, rec, -2, -6, 54, 6)
    south = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)[0] - 2
    service = Service(service_config(tmp_path, survey, vehicle.url, end="loiter", obstacle_clearance_m=3.0))
    try:
        service.start()
        # a lane leg with room ahead: 22 m to the obstacle, 5 m more to the lane's end (at speed-up
        # 10 the service's reaction in wall time, about 1 s on a busy machine, counts ten times)
        lo, hi = south + 2, south + 54
        at = wait_for(lambda: (m := _lane_motion(rec)) and lo < m[0] + 28 * m[2] < hi and m,
                      sim_wait(200), "the vehicle sailing a lane with room ahead", sitl=vehicle)
        n, e, d = at
        cn = n + 22 * d
        box = Polygon([(e - 1, cn - 1), (e + 1, cn - 1), (e + 1, cn + 1), (e - 1, cn + 1)])  # (east, north)
        ring = [list(reversed(ll(y, x))) for x, y in box.exterior.coords]
        t_post, wall_post, wall_post_t = rec.now, time.monotonic(), time.time()
        r = httpx.post(f"http://127.0.0.1:{service.api_port}/api/obstacles", timeout=10,
                       headers={"Content-Type": "application/geo+json"}, content=json.dumps(
            {"type": "Feature", "properties": {"id": "rock", "buffer_m": 3.0},
             "geometry": {"type": "Polygon", "coordinates": [ring]}}))
        assert r.status_code == 202, r.text
        try:
            wait_for(lambda: any(e["version"] == 2 for e in events(service, "mission")), sim_wait(60),
                     "mission v2 handed over")
        except AssertionError:
            evs = [(round(e["t"] - time.time(), 1), e["kind"], e["message"][:200]) for e in service.store.events(50)]
            raise AssertionError(f"no mission v2: {evs}, state {service.state}") from None
        wall_v2 = time.monotonic() - wall_post
        held = wait_for(lambda: next((f.t for f in rec.track(t_post) if f.mode == ArduSubMode.POSHOLD), None),
                        10, "POSHOLD on the vehicle")
        resumed = wait_for(lambda: next((f.t for f in rec.track(held) if f.mode == ArduSubMode.AUTO), None),
                           10, "AUTO again")
        assert service.wait_done(sim_wait(500)), service.status()
        track = rec.track(t_post)
        closest = min(box.distance(Point(ne(f.lat, f.lon)[::-1])) for f in track)
        if closest < 3.0:
            ph = next(f for f in track if f.mode == ArduSubMode.POSHOLD)
            print("timeline (wall, s after the post): obstacles event",
                  [round(e["t"] - wall_post_t, 2) for e in events(service, "obstacles")], "POSHOLD seen",
                  round(ph.wall - wall_post_t, 2), "v2", [round(e["t"] - wall_post_t, 2) for e in events(service, "mission")])
            for v in (1, 2):
                print("v", v, [(round(ne(i["lat"], i["lon"])[0], 1), round(ne(i["lat"], i["lon"])[1], 1), i["command"])
                               for i in service.store.load_mission(v)["items"]])
            print("track", [(round(f.t, 1), *[round(x, 1) for x in ne(f.lat, f.lon)], f.mode) for f in track[::3]])
        assert closest >= 3.0, (f"the track came {closest:.2f} m from the obstacle (clearance 3 m) "
                                f"{[(e['kind'], e['message'][:150]) for e in service.store.events(1000)]}; at {at}, box {box}")
        st = service.status()
        assert st["coverage_rate"] == 1.0 and st["navigable_cells"] < int(service.base_free.sum()), (
            st, [(e["kind"], e["message"][:300]) for e in service.store.events(1000)])
        v2 = service.store.load_mission(2)
        print(f"hand-over: POSHOLD {held - t_post:.1f} s after the post, AUTO again {resumed - t_post:.1f} s "
              f"(vehicle time, speed-up {vehicle.speedup:g}); v2 verified and started {wall_v2:.2f} s (wall) after "
              f"the post, planning {v2['planning_seconds']:.2f} s, hand-over {v2['handoff_seconds']:.2f} s; "
              f"closest {closest:.1f} m to the obstacle (clearance 3 m)")
    finally:
        service.stop()


def _write_toml(path, survey, url, state):
    path.write_text(f"""
[survey]
file = "{survey}"
cell_size_m = 4.0
lane_angle = 0.0
[mission]
depth_m = 2.0
end = "loiter"
[vehicle]
connect = "{url}"
transport = "pymavlink"
heartbeat_hz = 10.0
timeout_s = 30.0
[service]
state_dir = "{state}"
port = 0
retry_delay_s = 0.5
""")
    return path


def test_service_killed_and_restarted_mid_survey(tmp_path, vehicle, open_link):
    """``serve`` killed with SIGKILL mid-survey: with no ground station left the GCS failsafe
    disarms the vehicle; a new ``serve`` on the same state folder keeps the covered cells,
    re-arms, and finishes the survey (--exit-when-done exits with 100%)."""
    import numpy as np

    # the watch link sends one HEARTBEAT only, so the failsafe sees the service's absence
    watch, rec = open_link("pymavlink", url=vehicle.urls[1], heartbeat_hz=0.01)
    survey = near_vehicle(tmp_path, rec, -2, -4, 18, 8)
    state = tmp_path / "state"
    toml = _write_toml(tmp_path / "serve.toml", survey, vehicle.url, state)
    cmd = [sys.executable, "-m", "gbnn_mission.cli", "serve", "--config", str(toml), "--exit-when-done"]
    log = open(tmp_path / "serve-1.log", "w")
    first = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
    try:
        def under_way():
            if first.poll() is not None:
                raise AssertionError(f"serve exited: {(tmp_path / 'serve-1.log').read_text()[-2000:]}")
            return rec.reached_at(3) is not None and rec.armed
        try:
            # starting serve (interpreter, compiled kernels, first plan) takes 5-30 s on a busy machine
            wait_for(lambda: [under_way()] and (state / "missions" / "v1.json").exists(), 120,
                     "serve's first mission")  # (under_way raises if serve exited)
            wait_for(under_way, sim_wait(200), "the survey under way (REACHED 3)", sitl=vehicle)
        except AssertionError as err:
            evs = (state / "events.jsonl").read_text()[-3000:] if (state / "events.jsonl").exists() else "no events"
            raise AssertionError(f"{err}; serve: {(tmp_path / 'serve-1.log').read_text()[-1500:]}; {evs}; "
                                 f"reached {rec.reached[-5:]}, texts {rec.texts[-5:]}") from None
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        t_kill = rec.now
        covered_before = int(np.load(state / "covered.npy").sum())
        assert covered_before > 0
        wait_for(lambda: not rec.armed, sim_wait(20), "the GCS failsafe disarming the vehicle")
        assert any("heartbeat lost" in t.lower() for _, t in rec.texts), [t for _, t in rec.texts][-5:]
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=sim_wait(400) + 120)
        assert second.returncode == 0, second.stderr[-2000:]
        assert "done, coverage 100.0%" in second.stdout, second.stdout
        evs = [json.loads(line) for line in (state / "events.jsonl").read_text().splitlines()]
        assert any(e["kind"] == "start" and "resumed" in e["message"] for e in evs)
        assert int(np.load(state / "covered.npy").sum()) >= covered_before
        assert any(f.armed and f.t > t_kill for f in rec.fixes), "re-armed after the restart"
    finally:
        if first.poll() is None:
            first.kill()
            first.wait(10)
        log.close()


def test_upload_hold_on_a_vehicle_under_way(tmp_path, vehicle, open_link, capsys):
    """``gbnn-mission upload --hold`` while the vehicle sails: POSHOLD, stopped (reported speed
    under 0.1 m/s) before the upload, verified, resumed at the new item 1, which it then sails to."""
    from gbnn_mission.cli import main
    from gbnn_mission.export.waypoints import render_waypoints
    from gbnn_mission.mission.items import Mission, MissionItem

    link, rec = open_link("pymavlink", url=vehicle.urls[1])
    here = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)
    home = MissionItem.waypoint(0, *HOME, 0.0, frame=mavlink.MAV_FRAME_GLOBAL)
    a = Mission.from_items([home, MissionItem.waypoint(0, *ll(here[0] + 40, here[1]), -2.0)], name="A")
    b1 = ll(here[0], here[1] + 12)
    b = Mission.from_items([home, MissionItem.waypoint(0, *b1, -2.0), MissionItem.waypoint(0, *ll(here[0] + 4, here[1] + 12), -2.0)],
                           name="B")
    link.upload(a)
    link.start()
    wait_for(lambda: rec.fixes[-1].speed > 0.6, sim_wait(60), "under way at 0.6 m/s")
    path = tmp_path / "b.waypoints"
    path.write_text(render_waypoints(b))
    t0 = rec.now
    rc = main(["upload", str(path), "--connect", vehicle.url, "--transport", "pymavlink", "--hold",
               "--heartbeat-hz", "10", "--timeout", "30"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "held the vehicle in POSHOLD" in out and "resumed in AUTO at item 1" in out

    def held_and_back():  # the watch link may still be reading what came during the upload
        track = rec.track(t0)
        held = next((f for f in track if f.mode == ArduSubMode.POSHOLD), None)
        back = held and next((f for f in track if f.t > held.t and f.mode == ArduSubMode.AUTO), None)
        return back and (track, held, back)
    track, held, back = wait_for(held_and_back, 10, "POSHOLD, then AUTO, on the watch link")
    holding = [f for f in track if held.t <= f.t < back.t]
    assert min(f.speed for f in holding) < 0.1, "stopped before the upload"
    assert max(f.speed for f in holding[-2:]) < 0.15, "still stopped when resumed"
    on = link.download()
    assert [(it.x, it.y) for it in on.items[1:]] == [(it.x, it.y) for it in b.items[1:]]
    wait_for(lambda: rec.reached_at(1, back.t) is not None, sim_wait(60), "REACHED 1 of the new mission")
    f = rec.fixes[-1]
    assert math.dist(ne(f.lat, f.lon), ne(*b1)) < 3.0
    # no part of A was flown after the hold: never farther north than where it stopped + 2 m
    assert max(ne(x.lat, x.lon)[0] for x in rec.track(back.t)) < ne(held.lat, held.lon)[0] + 2.0
