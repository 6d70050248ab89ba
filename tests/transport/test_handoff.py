"""handoff.hold() against the mock (speed-up 5, times on its clock): it returns only once the
vehicle's reported speed has stayed low, never on a short slow-looking gap between fixes."""

from __future__ import annotations

import math
import threading
import time

import pytest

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
