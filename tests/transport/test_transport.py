"""Round trips and failures through both transports against the mock ArduSub."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.mission.items import Mission
from gbnn_mission.transport import ArduSubMode
from gbnn_mission.transport.verify import stored_z
from sitl.faults import Faults
from tests.checkers import check_mission_seq, check_readback
from tests.transport.conftest import survey


@pytest.mark.parametrize("n", [1, 100, 654])
def test_round_trip(vehicle, link_factory, n):
    link = link_factory(vehicle)
    sent = survey(n)
    got = link.upload(sent)
    check_readback(sent, got)
    assert list(got.items) == [it for it in Mission.from_items(vehicle.mission()).items]
    down = link.download()
    check_mission_seq(down)
    assert down == got
    assert (down.items[0].x, down.items[0].frame) == (vehicle.mission()[0].x, mavlink.MAV_FRAME_GLOBAL)


@pytest.mark.slow
def test_upload_verified_under_20_percent_loss(vehicle_factory, link_factory, transport):
    # a lost message costs one protocol timeout of each side: ArduSub's 1 s (simulated: 20 ms at
    # speed-up 50) re-request and the client's resend, here after 50 ms (100 ms for MAVSDK, which
    # logs "Timeout: retries exceeded" as it gives a step up); both are waited out, not the work
    v = vehicle_factory(faults=Faults(loss=0.2), seed=4, speedup=50.0)
    opts = (dict(mavsdk_timeout=0.1, transfer_timeout=30.0) if transport == "mavsdk" else dict(item_timeout=0.05))
    link = link_factory(v, attempts=8, connect_timeout=10.0, readback_timeout=30.0, heartbeat_hz=50, **opts)
    sent = survey(30)
    got = link.upload(sent)
    check_readback(sent, got)
    v.faults = Faults()
    check_readback(sent, Mission.from_items(v.mission()))


def test_duplicates_and_latency(vehicle_factory, link_factory, transport):
    # speed-up 50: after MAVSDK's abort the vehicle waits out its 8 s upload timeout (simulated)
    # before it answers the read-back
    v = vehicle_factory(faults=Faults(duplicate=0.3, latency_s=0.01), seed=1, speedup=50.0)
    link = link_factory(v, attempts=3, heartbeat_hz=50)
    sent = survey(60)
    if transport == "pymavlink":  # ignores the INVALID_SEQUENCE ArduPilot sends for a doubled item
        check_readback(sent, link.upload(sent))
        return
    with pytest.raises(TransportError) as e:  # MAVSDK aborts on it: reported, with what is on board
        link.upload(sent)
    assert e.value.result == "MAV_MISSION_INVALID_SEQUENCE"
    assert e.value.on_vehicle.items == Mission.from_items(v.mission()).items


def test_no_space_leaves_old_mission_and_reports_it(vehicle_factory, link_factory):
    v = vehicle_factory(capacity=30)
    link = link_factory(v)
    old = link.upload(survey(20, name="old"))
    with pytest.raises(TransportError) as e:
        link.upload(survey(31, name="too-big"))
    err = e.value
    assert err.result == "MAV_MISSION_NO_SPACE" and err.call == "upload"
    assert err.on_vehicle.items == old.items and "holds 20 items" in str(err)
    assert Mission.from_items(v.mission()).items == old.items
    assert "Only 30 items are supported" in v.statustexts
    assert any("Only 30 items" in t for t in link.statustexts()) or link.wait_status(
        lambda s: any("Only 30" in t for t in s.texts), 2.0)


def test_error_ack_part_way_reports_the_mix(vehicle, link_factory, transport):
    link = link_factory(vehicle)
    old = link.upload(survey(20, z=-1.0, name="old"))
    vehicle.faults = Faults(error_ack_at=8)
    new = survey(30, z=-3.0, name="new")
    with pytest.raises(TransportError) as e:
        link.upload(new)
    err = e.value
    assert err.result == ("MAV_MISSION_ERROR" if transport == "pymavlink" else "PROTOCOL_ERROR")
    on = err.on_vehicle
    assert on.items == Mission.from_items(vehicle.mission()).items
    assert len(on) == 20 and "holds 20 items" in str(err)  # MISSION_COUNT 30 truncates nothing
    assert [it.z for it in on.items[1:8]] == [stored_z(it.z) for it in new.items[1:8]]
    assert on.items[8:] == old.items[8:]  # the old tail is still there


#: The speed-up of the tests that wait for ArduSub's 8 s upload timeout (simulated: 160 ms here)
#: or sail; their links send a heartbeat per simulated second (the GCS failsafe counts 5)
QUICK = 50.0


def test_silence_part_way_reports_the_mix(vehicle_factory, link_factory):
    vehicle = vehicle_factory(speedup=QUICK)
    link = link_factory(vehicle, attempts=1, heartbeat_hz=QUICK)
    old = link.upload(survey(20, z=-1.0, name="old"))
    vehicle.faults = Faults(silent_after=5, once=False)
    with pytest.raises(TransportError) as e:
        link.upload(survey(12, z=-3.0, name="new"))
    err = e.value
    assert err.result in ("TIMEOUT", "MAV_MISSION_OPERATION_CANCELLED")
    on = err.on_vehicle
    assert on is not None and on.items == Mission.from_items(vehicle.mission()).items
    assert len(on) == 12  # MISSION_COUNT 12 truncated the old 20 at once
    assert [it.z for it in on.items[1:6]] == [stored_z(it.z) for it in survey(12, z=-3.0).items[1:6]]
    assert on.items[6:] == old.items[6:12]
    assert "Mission upload timeout" in vehicle.statustexts


#: A slower speed-up for a whole upload to succeed: at 50x the vehicle re-requests an item every
#: 20 ms of wall time (ArduPilot's 1 s), so a link that answers late on a loaded machine sends an
#: item twice; ArduPilot acks the duplicate MAV_MISSION_INVALID_SEQUENCE and MAVSDK gives the
#: transfer up (all 4 attempts failed so once with six test workers on two cores)
STEADY = 10.0


def test_silence_once_is_retried(vehicle_factory, link_factory):
    vehicle = vehicle_factory(speedup=STEADY)
    link = link_factory(vehicle, heartbeat_hz=STEADY)
    vehicle.faults = Faults(silent_after=5)
    sent = survey(30)
    check_readback(sent, link.upload(sent))


def test_sail_to_the_end(vehicle_factory, link_factory):
    v = vehicle_factory(speedup=QUICK)
    link = link_factory(v, heartbeat_hz=QUICK)
    sent = survey(7, spacing_deg=4e-5)  # legs of about 4.5 m
    link.upload(sent)
    link.start()
    st = link.wait_status(lambda s: s.mission_state == mavlink.MISSION_STATE_COMPLETE, 30.0)
    assert st.armed and st.mode == ArduSubMode.AUTO  # ArduSub holds in AUTO at the end
    # item 3 is a DO_CHANGE_SPEED: as on ArduSub, its REACHED replaces that of waypoint 2 before it
    assert v.reached == [1, 3, 4, 5, 6]
    deadline = time.monotonic() + 2
    while link.reached() != v.reached and time.monotonic() < deadline:
        time.sleep(0.02)
    assert link.reached() == [1, 3, 4, 5, 6]
    assert v.armed
    lat, lon, z = v.position
    last = sent.items[-1]
    assert abs(lat - last.lat) < 3e-5 and abs(lon - last.lon) < 3e-5


def test_refusals_are_clear(vehicle_factory, link_factory):
    v = vehicle_factory(arming_refusal="Hardware safety switch", ekf_delay_s=1e6)
    link = link_factory(v)
    with pytest.raises(TransportError) as e:
        link.arm()
    assert e.value.result == "MAV_RESULT_FAILED" and "PreArm: Hardware safety switch" in str(e.value)
    link.upload(survey(5))
    with pytest.raises(TransportError) as e:
        link.set_mode(ArduSubMode.AUTO)
    assert e.value.result == "MAV_RESULT_FAILED" and "requires position" in str(e.value)
    link.set_mode(ArduSubMode.MANUAL)


def test_set_current_and_modes(vehicle, link_factory):
    link = link_factory(vehicle)
    link.upload(survey(10))
    with pytest.raises(TransportError) as e:
        link.set_current(10)
    assert e.value.result == "MAV_RESULT_DENIED"
    link.arm()
    link.set_mode(ArduSubMode.AUTO)
    link.set_current(4)
    st = link.wait_status(lambda s: s.mission_seq == 4 and s.mode == ArduSubMode.AUTO, 3.0)
    assert st.mission_state == mavlink.MISSION_STATE_ACTIVE
    link.set_mode(ArduSubMode.POSHOLD)
    link.wait_status(lambda s: s.mode == ArduSubMode.POSHOLD, 3.0)


def test_clear_refused_mid_mission_then_accepted(vehicle, link_factory):
    link = link_factory(vehicle)
    sent = link.upload(survey(10))
    link.start()
    with pytest.raises(TransportError) as e:
        link.clear()
    assert e.value.result in ("MAV_MISSION_ERROR", "PROTOCOL_ERROR") and e.value.on_vehicle.items == sent.items
    link.disarm()
    link.set_mode(ArduSubMode.MANUAL)
    vehicle.wait_until(lambda v: v.mission_state == mavlink.MISSION_STATE_COMPLETE, 3.0)
    link.clear()
    assert len(vehicle.mission()) == 1


def test_heartbeat_keeps_the_vehicle_armed(vehicle_factory, link_factory):
    v = vehicle_factory(speedup=QUICK)
    link = link_factory(v, heartbeat_hz=QUICK)
    link.arm()
    t0 = v.sim_time  # 12 simulated s, over the 5 s failsafe:
    v.wait_until(lambda v: not v.armed or v.sim_time >= t0 + 12.0, 10.0)
    assert v.armed and v.sim_time >= t0 + 12.0
    link.close()
    assert v.wait_until(lambda v: not v.armed, 2.0)
    assert any("GCS Failsafe" in t for t in v.statustexts)


def test_write_partial(vehicle, link_factory, transport):
    link = link_factory(vehicle)
    link.upload(survey(10))
    repl = [it for it in survey(10, z=-4.0).items[5:8]]
    if transport == "mavsdk":
        with pytest.raises(TransportError) as e:
            link.write_partial(5, repl)
        assert e.value.result == "UNSUPPORTED"
        return
    got = link.write_partial(5, repl)
    assert [it.z for it in got.items[5:8]] == [stored_z(it.z) for it in repl]
    got = link.write_partial(10, [repl[0]])  # start == count appends one
    assert len(got) == 11
    with pytest.raises(TransportError) as e:
        link.write_partial(11, repl)  # end beyond the count
    assert e.value.result == "MAV_MISSION_ERROR" and len(e.value.on_vehicle) == 11


def test_pymavlink_reader_stops_when_the_vehicle_closes_the_link(capfd):
    """A mock stopped under a pymavlink link: the reader stops at the EOF (one "EOF on TCP
    socket" line, not one per poll in a tight loop) and the link then looks silent."""
    import time

    from gbnn_mission.transport import connect
    from sitl.mock_vehicle import MockVehicle
    v = MockVehicle(speedup=10.0).start()
    link = connect(v.url, "pymavlink", heartbeat_hz=10)
    try:
        v.stop()
        end = time.monotonic() + 5
        while not link.peer_closed and time.monotonic() < end:
            time.sleep(0.05)
        assert link.peer_closed
        time.sleep(0.5)
        assert capfd.readouterr().out.count("EOF on TCP socket") <= 1
    finally:
        link.close()
        v.stop()


def test_paused_heartbeats_are_not_sent_and_the_link_is_still_read(vehicle, link_factory):
    # a fleet vehicle out for its silence gets none of our HEARTBEATs (its GCS failsafe then stops
    # it even when only its downlink is lost); we still hear it
    link = link_factory(vehicle)
    if not link.pauses_heartbeats:  # MAVSDK's own ground-station HEARTBEATs go on
        assert link.name == "mavsdk"
        return
    end = time.monotonic() + 5
    while vehicle._last_gcs_hb_wall == 0.0 and time.monotonic() < end:
        time.sleep(0.02)
    assert vehicle._last_gcs_hb_wall > 0.0, "no HEARTBEAT of ours arrived"
    link.heartbeats_paused = True
    time.sleep(0.3)  # one in flight may still land
    paused_at, beats = vehicle._last_gcs_hb_wall, link.status().heartbeats
    time.sleep(1.5)
    assert vehicle._last_gcs_hb_wall == paused_at, "a HEARTBEAT was sent while paused"
    assert link.status().heartbeats > beats, "the vehicle's HEARTBEATs are still read"
    link.heartbeats_paused = False
    end = time.monotonic() + 5
    while vehicle._last_gcs_hb_wall == paused_at and time.monotonic() < end:
        time.sleep(0.02)
    assert vehicle._last_gcs_hb_wall > paused_at, "sent again once resumed"
