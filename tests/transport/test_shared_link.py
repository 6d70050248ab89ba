"""Both transports beside a QGroundControl-like ground station (issue 22, part 3), on the mock.

Directly on the mock's multi-client TCP (each client its own link: the vehicle answers on the link
a request came from) and through MAVProxy (every client sees every reply). The project speaks as
255/195, the other client as QGroundControl's 255/190 and downloads whenever the mission changes.
A mixed mission (new head, old tail) is what a refused or confused upload leaves behind: each of
the 20 uploads alternates a shrinking and a growing mission and compares the vehicle's own store
with what was sent.
"""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from gbnn_mission.mission.items import Mission
from gbnn_mission.transport import TRANSPORTS, connect
from gbnn_mission.transport.base import GCS_COMPID, GCS_SYSID
from sitl.mock_vehicle import MockVehicle
from tests.checkers import check_readback
from tests.transport.conftest import FAST, survey
from tests.transport.ground_stations import UPLOADS, QGCLike, mavproxy, mavproxy_path, run_uploads

SPEEDUP = 10.0
needs_mavproxy = pytest.mark.skipif(mavproxy_path() is None,
                                    reason="mavproxy.py not found: pip install MAVProxy (the dev extra)")


@pytest.fixture(scope="module")
def mock():
    v = MockVehicle(speedup=SPEEDUP, gcs_silent_wall_s=0.5).start()
    yield v
    v.stop()


@pytest.fixture(scope="module")
def router(mock, tmp_path_factory):
    if mavproxy_path() is None:
        pytest.skip("mavproxy.py not found: pip install MAVProxy (the dev extra)")
    with mavproxy(mock.url, tmp_path_factory.mktemp("mavproxy")) as r:
        yield r


def open_link(transport: str, url: str, **options):
    return connect(url, transport, **{**FAST[transport], "connect_timeout": 10.0, **options})


# -- the ids ---------------------------------------------------------------------------------------

def test_we_speak_as_255_195_not_as_qgroundcontrol():
    assert (GCS_SYSID, GCS_COMPID) == (255, M.MAV_COMP_ID_PATHPLANNER) == (255, 195)
    from gbnn_mission.service.config import VehicleSection
    v = VehicleSection(connect="tcpout://127.0.0.1:5760")
    assert (v.system_id, v.component_id) == (GCS_SYSID, GCS_COMPID)  # the service's defaults are the same


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_the_vehicle_sees_our_ids(vehicle, transport, monkeypatch):
    from sitl import commands
    seen = []
    orig = commands.handle

    def spy(v, key, msg):
        if msg.get_type() in ("HEARTBEAT", "MISSION_COUNT"):
            seen.append((msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent(), getattr(msg, "type", None)))
        return orig(v, key, msg)
    monkeypatch.setattr(commands, "handle", spy)
    with open_link(transport, vehicle.url, system_id=255, component_id=196) as link:
        link.upload(survey(5))
        time.sleep(0.3)  # MAVSDK's own heartbeat is 1 Hz
    assert ("MISSION_COUNT", 255, 196, None) in seen
    hb = {(s, c, t) for name, s, c, t in seen if name == "HEARTBEAT"}
    # MAVSDK's own heartbeats too are a ground station's (MAV_TYPE_GCS), with our ids
    assert hb == {(255, 196, M.MAV_TYPE_GCS)}, hb


def test_an_id_out_of_range_is_refused_before_connecting():
    from gbnn_mission.errors import TransportError
    with pytest.raises(TransportError, match="component_id 0"):
        connect("tcpout://127.0.0.1:1", "pymavlink", component_id=0)


# -- 20 uploads beside QGroundControl --------------------------------------------------------------

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_twenty_uploads_beside_qgc_on_the_multi_client_port(mock, transport):
    with QGCLike(("tcp", mock.link.address[1]), poll_s=0.3) as qgc, \
            open_link(transport, mock.url, attempts=1) as link:
        assert qgc.wait_heard()
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        failures, mixed, took = run_uploads(link, mock)
    seen = qgc.snapshot()
    assert not failures and not mixed, (failures, mixed, events)
    # each client its own link: nothing of ours reached it, and it worked beside us
    assert seen.requests_for_it == 0 and seen.not_for_it == 0, seen
    assert seen.downloads >= 3, seen
    print(f"{transport} direct: {UPLOADS} uploads, max {max(took):.2f} s, mean {sum(took) / len(took):.3f} s; "
          f"QGC-like {seen}; events {len(events)}")


@needs_mavproxy
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_twenty_uploads_beside_qgc_through_mavproxy(mock, router, transport):
    with QGCLike(("udp", router.udp_port), poll_s=0.3) as qgc, \
            open_link(transport, router.tcp_url, attempts=1) as link:
        assert qgc.wait_heard()
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        failures, mixed, took = run_uploads(link, mock)
        not_ours = getattr(link, "not_ours", None)
    seen = qgc.snapshot()
    assert not failures and not mixed, (failures, mixed, events)
    # the router showed it our whole traffic, yet no request was addressed to it (it was, 821
    # times, while we spoke as 255/190)
    assert seen.not_for_it > 0 and seen.requests_for_it == 0, seen
    assert seen.downloads >= 3, seen
    if transport == "pymavlink":
        assert not_ours > 0  # and we saw its replies, and dropped them
    print(f"{transport} via MAVProxy: {UPLOADS} uploads, max {max(took):.2f} s, mean {sum(took) / len(took):.3f} s; "
          f"QGC-like {seen}; events {[(k, f.get('result'), f.get('addressed_to')) for k, _, f in events]}")


@needs_mavproxy
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_denied_sent_to_qgc_mid_upload_is_not_ours(mock, router, transport):
    """QGroundControl asks for the mission as soon as it sees our upload start (behind the router
    it sees our requests): the vehicle denies *it*, and everyone sees that DENIED. pymavlink drops
    it (not addressed to us); MAVSDK's MissionRaw does not check the target and ends the upload on
    it, which the transport restarts at once, saying so in a "retry" event. On the code before
    (both 255/190), the DENIED was taken as a refusal of our upload."""
    sent = survey(150, name="long")
    with QGCLike(("udp", router.udp_port)) as qgc, open_link(transport, router.tcp_url, attempts=1) as link:
        assert qgc.wait_heard()
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        link.upload(survey(20, name="before"))
        qgc.react_to_uploads = 1
        got = link.upload(sent)
        time.sleep(0.2)
    seen = qgc.snapshot()
    check_readback(sent, got)
    assert Mission.from_items(mock.mission()).items == got.items
    assert seen.denied >= 1, seen  # it was refused during our upload...
    assert seen.requests_for_it == 0, seen
    assert not [e for e in events if e[0] == "busy"], events  # ... and that was not our refusal
    if transport == "mavsdk":
        foreign = [f for kind, _, f in events if kind == "retry" and f.get("addressed_to") == "255/190"]
        assert foreign, f"MAVSDK's MissionRaw now filters by target? events: {events}"
        assert all(f["call"] == "upload" and f["attempt"] == 1 and f["result"] == "MAV_MISSION_DENIED"
                   for f in foreign)


# -- a vehicle busy with another ground station's upload ---------------------------------------

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_upload_waits_while_another_upload_holds_the_vehicle(vehicle_factory, transport):
    """QGroundControl started an upload and went silent: ArduPilot denies our MISSION_COUNT until
    its 8 s timeout (0.8 s here). We wait (busy events, bounded), without using up the single
    whole-transfer attempt, and then upload."""
    v = vehicle_factory(speedup=SPEEDUP)
    with QGCLike(("tcp", v.link.address[1])) as qgc, open_link(transport, v.url, attempts=1) as link:
        assert qgc.wait_heard()
        link.upload(survey(30, name="old"))
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        qgc.abandon_upload(5)
        assert v.wait_until(lambda v: v.protocol.receiving, 2.0)
        t0 = time.monotonic()
        sent = survey(25, name="new")
        got = link.upload(sent)
        took = time.monotonic() - t0
    check_readback(sent, got)
    assert Mission.from_items(v.mission()).items == got.items
    assert "Mission upload timeout" in v.statustexts
    busy = [f for kind, _, f in events if kind == "busy"]
    assert busy and all(f["call"] == "upload" and f["attempt"] == 1 and f["result"] == "MAV_MISSION_DENIED"
                        for f in busy), events
    assert [f["busy_wait"] for f in busy] == list(range(1, len(busy) + 1))
    assert not [e for e in events if e[0] == "retry" and e[2]["call"] == "upload" and "addressed_to" not in e[2]]
    assert took < 8.0 / SPEEDUP + 3.0, f"{took:.2f} s for a vehicle busy for 0.8 s"


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_download_waits_while_another_upload_holds_the_vehicle(vehicle_factory, transport):
    v = vehicle_factory(speedup=SPEEDUP)
    with QGCLike(("tcp", v.link.address[1])) as qgc, open_link(transport, v.url) as link:
        assert qgc.wait_heard()
        held = link.upload(survey(12))
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        qgc.abandon_upload(40)  # growing: the 12 stay (a MISSION_COUNT truncates only)
        assert v.wait_until(lambda v: v.protocol.receiving, 2.0)
        got = link.download()
    assert got.items == held.items
    busy = [f for kind, _, f in events if kind == "busy"]
    assert busy and all(f["call"] == "download" for f in busy), events


def test_a_vehicle_busy_past_the_budget_fails_with_what_it_holds(vehicle_factory):
    """busy_timeout bounds the wait: a vehicle that stays busy longer fails the upload with
    MAV_MISSION_DENIED (not retried: another attempt would wait as long again)."""
    v = vehicle_factory(speedup=1.0)  # the abandoned upload holds it 8 s
    with QGCLike(("tcp", v.link.address[1])) as qgc, \
            open_link("pymavlink", v.url, busy_timeout=0.5, readback_timeout=1.0) as link:
        assert qgc.wait_heard()
        link.upload(survey(8))
        qgc.abandon_upload(5)
        assert v.wait_until(lambda v: v.protocol.receiving, 2.0)
        t0 = time.monotonic()
        from gbnn_mission.errors import TransportError
        with pytest.raises(TransportError) as e:
            link.upload(survey(20))
    err = e.value
    assert err.result == "MAV_MISSION_DENIED" and "after 1 attempt(s)" in str(err), err
    assert "stayed busy" in str(err) and "could not be read back" in str(err)
    assert time.monotonic() - t0 < 4.0


# -- stale acks --------------------------------------------------------------------------------

def test_stale_denied_acks_cost_no_sleep(vehicle):
    """DENIEDs queued before our request (answers to earlier ones) are not taken for answers: the
    old code slept a whole 1.5 s window for each."""
    with open_link("pymavlink", vehicle.url, item_timeout=1.5) as link:
        link.upload(survey(10))
        stale = M.MAVLink_mission_ack_message(GCS_SYSID, GCS_COMPID, M.MAV_MISSION_DENIED, 0)
        for _ in range(5):
            link._mission_q.put((time.monotonic() - 1.0, stale))
        t0 = time.monotonic()
        got = link.download()
        took = time.monotonic() - t0
    assert len(got) == 10 and took < 0.5, f"{took:.2f} s"


# -- retries are events ------------------------------------------------------------------------

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_every_retry_is_an_event(vehicle_factory, transport):
    from sitl.faults import Faults
    v = vehicle_factory(speedup=SPEEDUP)
    with open_link(transport, v.url, heartbeat_hz=SPEEDUP) as link:
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        v.faults = Faults(silent_after=5)  # the vehicle goes silent once, mid-upload
        sent = survey(30)
        check_readback(sent, link.upload(sent))
    retries = [f for kind, _, f in events if kind == "retry" and f["call"] == "upload"]
    assert retries and retries[0]["attempt"] == 2, events
    assert retries[0]["result"] in ("TIMEOUT", "MAV_MISSION_OPERATION_CANCELLED", "MISMATCH"), events


def test_the_upload_command_prints_the_busy_waits(vehicle_factory, tmp_path, capsys):
    from gbnn_mission.cli import main
    from gbnn_mission.export.waypoints import render_waypoints
    v = vehicle_factory(speedup=SPEEDUP)
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(survey(20, mixed=False)))
    with QGCLike(("tcp", v.link.address[1])) as qgc:
        assert qgc.wait_heard()
        qgc.abandon_upload(5)
        assert v.wait_until(lambda v: v.protocol.receiving, 2.0)
        assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--heartbeat-hz", "10",
                     "--component-id", "197"]) == 0
    out = capsys.readouterr().out
    assert "busy: upload: the vehicle is busy" in out and "20 items (home + 19) uploaded" in out, out

