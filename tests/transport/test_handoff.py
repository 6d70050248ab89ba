"""handoff.hold() against the mock (speed-up 5, times on its clock): it returns only once the
vehicle's reported speed has stayed low, never on a short slow-looking gap between fixes."""

from __future__ import annotations

import math
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import Mission, MissionItem
from gbnn_mission.transport import ArduSubMode, connect, handoff
from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle


def sail_north(v: MockVehicle, link, metres: float = 40.0) -> None:
    lat0, lon0, _ = DEFAULT_HOME
    link.upload(Mission.from_items([MissionItem.waypoint(0, lat0, lon0, 0.0, frame=0),
                                    MissionItem.waypoint(1, lat0 + metres / 111_320.0, lon0, -0.5)]))
    link.start()
    link.wait_status(lambda s: s.speed_m_s is not None and s.speed_m_s > 0.9, 5.0)


def true_speed(v: MockVehicle) -> float:
    with v._lock:
        return math.hypot(v.nav.vel[0], v.nav.vel[1])


#: The mock's speed-up here: the braking and hold() run on the vehicle's clock (fix times), so
#: only how long the test waits changes; one heartbeat per simulated second
SPEEDUP = 5.0


@pytest.fixture
def real_time():
    with MockVehicle(speedup=SPEEDUP) as v, connect(v.url, "pymavlink", heartbeat_hz=SPEEDUP, connect_timeout=5) as link:
        yield v, link


def sim_wait(v: MockVehicle, seconds: float) -> None:
    """Let ``seconds`` of the vehicle's clock pass (bounded in wall time)."""
    assert v.wait_until(lambda v, end=v.sim_time + seconds: v.sim_time >= end, 10 * seconds / SPEEDUP + 2)


def test_hold_waits_until_the_vehicle_reports_it_has_stopped(real_time):
    v, link = real_time
    sail_north(v, link)
    samples = []  # (the vehicle's time, true speed) all along, every 0.1 s of it
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            with v._lock:
                samples.append((v.sim_time, true_speed(v)))
            time.sleep(0.1 / SPEEDUP)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        t0, fix0 = v.sim_time, link.status().fix_time_s
        lat, lon = handoff.hold(link)
        t1 = v.sim_time
        st = link.status()
        sim_wait(v, 1.0)
    finally:
        stop.set()
        sampler.join(2)
    assert v.mode == ArduSubMode.POSHOLD
    # the mock brakes as the SITL does (0.82 -> under 0.1 m/s in about 1.7 s), and hold() then
    # wants 0.5 s more of fixes under 0.1 m/s: never the first slow-looking 0.2 s
    assert t1 - t0 >= 1.8, f"hold() returned after {t1 - t0:.2f} simulated s"
    assert t1 - t0 < 4.0, f"hold() took {t1 - t0:.2f} simulated s"
    assert st.fix_time_s - fix0 >= 1.8 and st.speed_m_s < 0.1
    during = [s for t, s in samples if t1 - 0.5 <= t <= t1]
    assert during and max(during) < 0.1, f"true speed up to {max(during):.2f} m/s in the last 0.5 s"
    assert max(s for t, s in samples if t >= t1) < 0.1
    assert max(s for t, s in samples if t0 <= t <= t0 + 0.3) > 0.5, "it was under way when hold() began"
    assert (lat, lon) == (st.lat, st.lon) or math.dist((lat, lon), (st.lat, st.lon)) < 1e-6


def test_hold_of_a_vehicle_that_does_not_stop_times_out_and_says_so(real_time):
    v, link = real_time
    sail_north(v, link)
    v.nav._brake = lambda dt: v.nav._move(dt)  # a vehicle carried by a current: POSHOLD never stops it
    t0 = time.monotonic()
    with pytest.raises(TransportError) as e:
        handoff.hold(link, timeout=0.5)  # wall seconds
    assert 0.45 <= time.monotonic() - t0 < 2.0
    assert e.value.result == "NOT_STOPPED" and e.value.call == "hold"
    assert "0.1 m/s" in str(e.value) and "left in POSHOLD" in str(e.value)
    assert v.mode == ArduSubMode.POSHOLD


def test_hold_of_a_stationary_vehicle_is_quick(real_time):
    v, link = real_time
    link.wait_status(lambda s: s.fix_time_s is not None, 5)
    t0 = v.sim_time
    handoff.hold(link)
    # three fixes at 3 Hz span the 0.5 s wanted
    assert v.sim_time - t0 < 1.6 and v.mode == ArduSubMode.POSHOLD


@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_both_transports_report_speed_and_the_vehicles_clock(transport):
    with MockVehicle(speedup=5.0) as v, connect(v.url, transport, heartbeat_hz=5, connect_timeout=10) as link:
        sail_north(v, link)
        st = link.wait_status(lambda s: s.vn is not None and s.vn > 0.9, 5.0)
        assert abs(st.ve) < 0.05 and abs(st.speed_m_s - math.hypot(st.vn, st.ve)) < 1e-9
        # the fix time is the vehicle's clock (simulated seconds), not this machine's
        later = link.wait_status(lambda s: s.fix_time_s >= st.fix_time_s + 1.0, 2.0)
        assert abs(later.fix_time_s - v.sim_time) < 1.0


def _stale_mode(link, mode: int) -> None:
    """Make the link's cached mode ``mode``, as a HEARTBEAT sent before a mode change leaves it."""
    with link._cv:
        link._status = link._status.with_fields({"mode": int(mode)})


def test_brake_commands_poshold_whatever_the_cached_mode_says(real_time):
    # just after a resume to AUTO the 1 Hz HEARTBEAT still said POSHOLD, and a brake decided on
    # that cached mode was skipped: the vehicle sailed through the obstacle (issue 22)
    v, link = real_time
    sail_north(v, link)
    _stale_mode(link, ArduSubMode.POSHOLD)
    lat, lon = handoff.hold(link, timeout=5.0)
    assert v.mode == ArduSubMode.POSHOLD and true_speed(v) < 0.1


def test_an_accepted_mode_command_is_the_vehicles_mode_before_its_next_heartbeat(real_time):
    v, link = real_time
    sail_north(v, link)
    beats = link.status().heartbeats
    link.set_mode(ArduSubMode.POSHOLD)
    st = link.status()
    assert st.mode == ArduSubMode.POSHOLD, "the ACK, sent after the change, is the newest word"
    assert st.heartbeats - beats <= 1  # one may have crossed; the point is not to wait for it
    link.set_mode(ArduSubMode.AUTO)
    assert link.status().mode == ArduSubMode.AUTO


def test_a_refused_mode_command_changes_nothing(real_time):
    v, link = real_time
    before = link.status().mode
    with pytest.raises(TransportError):  # custom mode 99 does not exist: refused, as by ArduSub
        link.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99,
                     call="set_mode(99)", effect={"mode": 99})
    assert link.status().mode == before == v.mode


class _Stream:
    """A link whose vehicle streams a HEARTBEAT of ``mode`` and a fix at rest, turn about, on the
    vehicle's clock (0.25 s a message); set_mode is acknowledged and counted, its mode ignored."""

    def __init__(self, mode: int):
        from gbnn_mission.transport.base import VehicleStatus
        self.mode, self.brakes, self.t = mode, 0, 0.0
        self.st = VehicleStatus(armed=True, mode=mode, lat=47.0, lon=8.0, vn=0.0, ve=0.0, fix_time_s=0.0)

    def status(self):
        return self.st

    def set_mode(self, mode):
        self.brakes += 1

    def wait_status(self, pred, timeout):
        for _ in range(400):
            self.t += 0.25
            if int(self.t * 4) % 2:
                self.st = self.st.with_fields({"heartbeats": self.st.heartbeats + 1, "mode": self.mode})
            else:
                self.st = self.st.with_fields({"fix_time_s": self.t})
            if pred(self.st):
                return self.st
        raise TransportError("no such state", call="wait_status", result="TIMEOUT")


def test_stopped_needs_a_heartbeat_after_the_brake_saying_poshold():
    link = _Stream(ArduSubMode.POSHOLD)
    mark = handoff.brake(link)
    handoff.wait_stopped(link, braked_at=mark)
    assert link.brakes == 1 and link.st.heartbeats > mark


def test_a_vehicle_that_reports_another_mode_after_the_brake_is_braked_again_then_refused():
    # at rest but in AUTO on every HEARTBEAT after the ACK (another ground station, a pilot's
    # joystick): never "stopped"; POSHOLD commanded again, then a clear refusal
    link = _Stream(ArduSubMode.AUTO)
    with pytest.raises(TransportError) as e:
        handoff.hold(link)
    assert e.value.result == "NOT_HELD" and "AUTO" in str(e.value)
    assert link.brakes == 1 + handoff.REBRAKES


def test_where_words_say_holding_only_when_the_vehicle_last_said_poshold():
    from gbnn_mission.transport.base import VehicleStatus
    held = VehicleStatus(armed=True, mode=ArduSubMode.POSHOLD)
    auto = VehicleStatus(armed=False, mode=ArduSubMode.AUTO)
    assert handoff.where_words(held, lost=False) == "the vehicle reports POSHOLD, armed: it is left holding"
    assert handoff.where_words(auto, lost=False) == "the vehicle reports AUTO, disarmed"
    lost = handoff.where_words(held, lost=True)
    assert lost.startswith("the link is lost; the vehicle was last reported POSHOLD, armed") and "only if" in lost
