"""The mock ArduSub behaves as spec/ardusub.md measured (raw pymavlink client)."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M
from shapely.geometry import Polygon

from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle
from tests.checkers import check_track_avoids


class Raw:
    """A bare MAVLink 2 client over TCP: send, and wait (bounded) for a message type."""

    def __init__(self, url):
        host, port = url.removeprefix("tcpout://").split(":")
        self.s = socket.create_connection((host, int(port)), timeout=2)
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.buf = []

    def send(self, msg):
        self.s.sendall(msg.pack(self.mav))

    def wait(self, kind, timeout=2.0, cond=lambda m: True):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self.buf:
                if m.get_type() == kind and cond(m):
                    self.buf.remove(m)
                    return m
            self.s.settimeout(max(0.01, end - time.monotonic()))
            try:
                self.buf += self.mav.parse_buffer(self.s.recv(65536)) or []
            except TimeoutError:
                pass
        return None


@pytest.fixture
def mock():
    v = MockVehicle(speedup=10).start()
    yield v
    v.stop()


def item(seq, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=-1.0, **kw):
    lat, lon, _ = DEFAULT_HOME
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, kw.get("cmd", M.MAV_CMD_NAV_WAYPOINT), 0, 0,
                                              0, 3.0, 0, float("nan"), int(lat * 1e7) + 100 * seq, int(lon * 1e7),
                                              z, 0)


@pytest.mark.parametrize("frame", [1, 4, 7, 8, 9])
def test_unsupported_frames_refused(mock, frame):
    c = Raw(mock.url)
    c.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    assert c.wait("MISSION_REQUEST").seq == 0  # legacy request, as ArduPilot asks
    c.send(item(0))
    assert c.wait("MISSION_REQUEST").seq == 1
    c.send(item(1, frame=frame))
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_readback_changes_resend_and_timeout(mock):
    c = Raw(mock.url)
    c.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    c.wait("MISSION_REQUEST")
    c.send(item(0, z=55.0))                 # the uploaded home is ignored
    c.wait("MISSION_REQUEST")
    c.send(item(1, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, z=1.234))
    t = time.monotonic()
    first = c.wait("MISSION_REQUEST", cond=lambda m: m.seq == 2)
    again = c.wait("MISSION_REQUEST", cond=lambda m: m.seq == 2)  # resent after 1 s simulated
    assert first and again and 0.05 < time.monotonic() - t < 0.5
    ack = c.wait("MISSION_ACK", timeout=2.0)  # 8 s simulated without an item: cancelled
    assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    items = mock.mission()
    assert len(items) == 2 and items[0].z == 0.0 and items[0].frame == 0
    assert items[1].frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT and abs(items[1].z - 1.23) < 1e-6
    assert items[1].param2 == 0.0 and items[1].param4 == 0.0 and items[1].autocontinue == 1


def test_partial_beyond_count_rejected(mock):
    c = Raw(mock.url)
    c.send(M.MAVLink_mission_write_partial_list_message(1, 1, 1, 3, 0))
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ERROR
    assert "Flight plan update rejected" in mock.statustexts


def test_skips_positive_z_and_bursts_reached_when_disarmed(mock):
    c = Raw(mock.url)
    c.send(M.MAVLink_mission_count_message(1, 1, 4, 0))
    for seq, z in ((0, 0.0), (1, 5.0), (2, -1.0), (3, -1.0)):
        c.wait("MISSION_REQUEST", cond=lambda m, s=seq: m.seq == s)
        c.send(item(seq, z=z))
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, M.SUB_MODE_AUTO, 0, 0, 0, 0, 0))
    assert c.wait("COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED
    assert mock.wait_until(lambda v: v.mission_state == M.MISSION_STATE_COMPLETE, 2.0)
    assert "Alt above home must be negative" in mock.statustexts
    assert mock.reached == [2, 3]  # item 1 skipped (no REACHED); the rest in one burst, disarmed
    lat, lon, z = mock.position
    assert (lat, lon, z) == pytest.approx(DEFAULT_HOME[:2] + (0.0,))


def test_sonar_sees_an_obstacle_and_track_avoids_it(mock):
    lat, lon, _ = DEFAULT_HOME
    d = 10 / 111_319.5  # 10 m north
    square = Polygon([(lon - 1e-4, lat + d), (lon + 1e-4, lat + d), (lon + 1e-4, lat + 2 * d), (lon - 1e-4, lat + 2 * d)])
    mock.add_obstacle(square)
    c = Raw(mock.url)
    od = c.wait("OBSTACLE_DISTANCE", timeout=2.0)
    assert od is not None and abs(od.distances[0] - 1000) <= 2  # north: 10 m
    assert od.distances[36] == od.max_distance + 1               # south: nothing
    check_track_avoids(mock.track(), [square])
    assert not mock.entered_obstacle()


def test_listen_url_must_be_loopback():
    with pytest.raises(ValueError, match="127.0.0.1"):
        MockVehicle("tcp://0.0.0.0:0")


def test_gcs_failsafe_counts_only_the_heartbeats_of_sysid_255():
    """As ArduSub (spec/ardusub.md): once a ground station of sysid 255 has been seen (ArduPilot
    arms the GCS failsafe only then), one of another sysid does not keep the vehicle armed."""
    from pymavlink import mavutil
    for sysid, stays_armed in ((251, False), (245, False), (255, True)):
        with MockVehicle(speedup=20.0) as v:
            first = mavutil.mavlink_connection(v.url.replace("tcpout://", "tcp:"), source_system=255,
                                               source_component=190, autoreconnect=False)
            first.wait_heartbeat(timeout=5)
            first.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            time.sleep(0.05)
            first.close()  # the first ground station leaves
            conn = mavutil.mavlink_connection(v.url.replace("tcpout://", "tcp:"), source_system=sysid,
                                              source_component=190, autoreconnect=False)
            try:
                conn.wait_heartbeat(timeout=5)
                conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                assert v.wait_until(lambda v: v.armed, 2.0), "armed"
                end = time.monotonic() + 0.6  # 12 simulated s, over the 5 s failsafe
                while time.monotonic() < end:
                    conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    time.sleep(0.05)
                assert v.armed == stays_armed, f"sysid {sysid}"
            finally:
                conn.close()


def test_gcs_failsafe_waits_the_wall_time_it_is_given_as_well():
    """gcs_silent_wall_s (for tests at high speed-ups): the 5 s of the mock's clock pass in 100 ms
    at 50x, yet it disarms only once 0.4 s of wall time have passed without a heartbeat too."""
    from pymavlink import mavutil
    with MockVehicle(speedup=50.0, gcs_silent_wall_s=0.4) as v:
        conn = mavutil.mavlink_connection(v.url.replace("tcpout://", "tcp:"), source_system=255,
                                          source_component=190, autoreconnect=False)
        try:
            conn.wait_heartbeat(timeout=5)
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert v.wait_until(lambda v: v.armed, 2.0), "armed"
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            silent_from, t_sim = time.monotonic(), v.sim_time
            while v.sim_time - t_sim < 8.0:  # over the 5 s of its clock...
                time.sleep(0.01)
            if time.monotonic() - silent_from < 0.3:  # ... well within the wall time (a busy machine: skip)
                assert v.armed, "disarmed after 5 s of its clock although the wall time had not passed"
            assert v.wait_until(lambda v: not v.armed, 3.0), "the failsafe never tripped"
            assert time.monotonic() - silent_from >= 0.4
            assert any("GCS Failsafe" in t for t in v.statustexts)
        finally:
            conn.close()


@pytest.mark.parametrize("speedup", [10.0, 50.0, 100.0])
def test_streams_keep_their_simulated_rates_at_any_speedup(speedup):
    """GLOBAL_POSITION_INT at 3 Hz and MISSION_CURRENT at 2 Hz of the vehicle's clock, whatever
    the speed-up (the mock steps at most 0.1 s of its clock; at 0.25 s steps 3 Hz would be 2 Hz)."""
    with MockVehicle(speedup=speedup) as v:
        c = Raw(v.url)
        c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        times = {"GLOBAL_POSITION_INT": [], "MISSION_CURRENT": []}
        first = c.wait("GLOBAL_POSITION_INT", timeout=5.0)
        assert first is not None
        t0 = first.time_boot_ms
        # the fixes that came in the same read as the first (several on a busy machine) count too
        times["GLOBAL_POSITION_INT"] += [m.time_boot_ms for m in c.buf if m.get_type() == "GLOBAL_POSITION_INT"]
        end = time.monotonic() + 20.0
        while time.monotonic() < end and (not times["GLOBAL_POSITION_INT"]
                                          or times["GLOBAL_POSITION_INT"][-1] < t0 + 30_000):
            c.s.settimeout(0.5)
            try:
                msgs = c.mav.parse_buffer(c.s.recv(65536)) or []
            except TimeoutError:
                continue
            for m in msgs:
                if m.get_type() == "GLOBAL_POSITION_INT":
                    times["GLOBAL_POSITION_INT"].append(m.time_boot_ms)
                elif m.get_type() == "MISSION_CURRENT":
                    times["MISSION_CURRENT"].append(v.sim_time * 1000)
        gps = [t for t in times["GLOBAL_POSITION_INT"] if t <= t0 + 30_000]
        assert gps and gps[-1] - t0 > 29_000, "30 s of the vehicle's clock were streamed"
        assert 88 <= len(gps) <= 92, f"{len(gps)} fixes in 30 simulated s (3 Hz: 90)"
        assert 55 <= len(times["MISSION_CURRENT"]) <= 66
        c.s.close()


def test_a_loop_held_up_slows_the_clock_instead_of_jumping():
    """A loop held up (here: its lock held for 0.3 s of wall time) advances the vehicle's clock by
    at most MAX_LAG_S of wall time (20 ms: 1 s at speed-up 50) per iteration, as a SITL under load runs
    slower than asked; the old clamp of 0.1 s wall jumped 5 s, the whole GCS failsafe, at once."""
    with MockVehicle(speedup=50.0) as v:
        time.sleep(0.1)
        with v._lock:
            before = v.sim_time
            time.sleep(0.3)
        released = time.monotonic()
        while time.monotonic() - released < 0.03:
            time.sleep(0.001)
        advance, elapsed = v.sim_time - before, time.monotonic() - released
        # the held-up iteration and the next count 1 s each at most; then 50 s per wall second
        assert advance <= 2 * 1.0 + 50 * elapsed + 0.5, f"the clock jumped {advance:.2f} s in {elapsed:.3f} s"
        t_wall, t_sim = time.monotonic(), v.sim_time
        time.sleep(0.4)
        rate = (v.sim_time - t_sim) / (time.monotonic() - t_wall)
        assert rate > 10, f"and runs on afterwards ({rate:.0f} simulated s per wall s)"
