"""Sharing the vehicle with another ground station (issue 22, part 3), on the mock and the SITL.

The facts the transports rely on, measured with two raw clients on two links of the vehicle (the
mock's multi-client TCP port; the SITL's SERIAL0 and SERIAL1): the mock tests check the mock
against what the SITL did (ArduSub 4.7.0-dev, speed-up 5 and 10), the ``sitl`` tests that the two
agree. Then the project's uploads through MAVProxy beside a QGroundControl-like client on the
real SITL: 20 per transport, no failure, no mixed mission.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from gbnn_mission.transport import TRANSPORTS, connect
from gbnn_mission.transport.verify import differences
from sitl.mock_vehicle import DEFAULT_HOME, MockVehicle
from tests.checkers import check_readback
from tests.sitl.conftest import LINK
from tests.transport.ground_stations import QGCLike, mavproxy, mavproxy_path, run_uploads

MT = M.MAV_MISSION_TYPE_MISSION
DENIED, CANCELLED = M.MAV_MISSION_DENIED, M.MAV_MISSION_OPERATION_CANCELLED
US, QGC = (255, 195), (255, 190)


class Peer:
    """A raw MAVLink 2 client on one link of the vehicle (``tcpout://127.0.0.1:PORT``), speaking
    as ``ids``; keeps every mission message and COMMAND_ACK from the vehicle with the vehicle's
    clock (its last GLOBAL_POSITION_INT) at arrival."""

    KEPT = ("MISSION_ACK", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_COUNT", "MISSION_ITEM_INT",
            "COMMAND_ACK", "STATUSTEXT")

    def __init__(self, url: str, ids: tuple[int, int]):
        host, port = url.removeprefix("tcpout://").split(":")
        self.s = socket.create_connection((host, int(port)), timeout=5)
        self.s.settimeout(0.05)
        self.mav = M.MAVLink(self, srcSystem=ids[0], srcComponent=ids[1])
        self.rx = M.MAVLink(None)
        self.rx.robust_parsing = True
        self.got: list[tuple[float, str, dict]] = []
        self.clock = None
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def write(self, buf: bytes) -> None:
        self.s.sendall(buf)

    def send(self, msg) -> None:
        self.mav.send(msg)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.s.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            for m in self.rx.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA" or m.get_srcSystem() != 1:
                    continue
                if m.get_type() == "GLOBAL_POSITION_INT":
                    self.clock = m.time_boot_ms / 1000
                elif m.get_type() in self.KEPT:
                    with self.lock:
                        self.got.append((self.clock, m.get_type(), m.to_dict()))

    def mark(self) -> int:
        with self.lock:
            return len(self.got)

    def since(self, k: int, *names: str) -> list[tuple[float, str, dict]]:
        with self.lock:
            return [g for g in self.got[k:] if not names or g[1] in names]

    def wait(self, k: int, pred, timeout: float = 5.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for g in self.since(k):
                if pred(g[1], g[2]):
                    return g
            time.sleep(0.01)
        return None

    def wait_clock(self, timeout: float = 60.0) -> float:
        end = time.monotonic() + timeout
        while self.clock is None and time.monotonic() < end:
            time.sleep(0.02)
        assert self.clock is not None, "no GLOBAL_POSITION_INT from the vehicle"
        return self.clock

    def close(self) -> None:
        self._stop.set()
        self._t.join(2)
        self.s.close()


def _item(seq: int, z: float = -2.0):
    lat, lon, _ = DEFAULT_HOME
    return M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                              0, 1, 0, 0, 0, 0, int(lat * 1e7) + 100 * seq, int(lon * 1e7), z, MT)


def _upload(peer: Peer, n: int, timeout: float = 10.0) -> int | None:
    """A whole upload of ``n`` items from ``peer``; the vehicle's final MISSION_ACK type."""
    k = peer.mark()
    peer.send(M.MAVLink_mission_count_message(1, 1, n, MT))
    sent = set()
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for _, name, d in peer.since(k):
            if name in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and d["seq"] not in sent:
                sent.add(d["seq"])
                peer.send(_item(d["seq"]))
            elif name == "MISSION_ACK":
                return d["type"]
        time.sleep(0.005)
    return None


def _to(d: dict) -> tuple[int, int]:
    return d["target_system"], d["target_component"]


def sharing_facts(url_a: str, url_b: str) -> dict:
    """What two ground stations on two links see: A (255/195, the project) and B (255/190, QGC)."""
    a, b = Peer(url_a, US), Peer(url_b, QGC)
    out: dict = {}
    try:
        a.wait_clock()
        b.wait_clock()
        # a SITL just booted answers NO_SPACE until its storage is up: retry the first upload
        end = time.monotonic() + 30
        while (r := _upload(a, 6)) != M.MAV_MISSION_ACCEPTED and time.monotonic() < end:
            time.sleep(0.5)
        out["upload"] = r
        # replies go to the requester's link, addressed to it
        ka, kb = a.mark(), b.mark()
        b.send(M.MAVLink_mission_request_list_message(1, 1, MT))
        got = b.wait(kb, lambda n, d: n == "MISSION_COUNT")
        out["count_to"] = (_to(got[2]), got[2]["count"]) if got else None
        b.send(M.MAVLink_mission_request_int_message(1, 1, 2, MT))
        got = b.wait(kb, lambda n, d: n == "MISSION_ITEM_INT")
        out["item_to"] = _to(got[2]) if got else None
        b.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, MT))
        time.sleep(0.3)
        out["a_saw_b_replies"] = len(a.since(ka, "MISSION_COUNT", "MISSION_ITEM_INT"))
        # A starts a shrinking upload and goes silent
        ka, kb = a.mark(), b.mark()
        a.send(M.MAVLink_mission_count_message(1, 1, 3, MT))
        got = a.wait(ka, lambda n, d: n == "MISSION_REQUEST")
        t_start = got[0] if got else None
        out["request_to"] = (got[1], _to(got[2]), got[2]["seq"]) if got else None
        # B reads while A uploads: DENIED, to B, on B's link
        kb2 = b.mark()
        b.send(M.MAVLink_mission_request_list_message(1, 1, MT))
        got = b.wait(kb2, lambda n, d: n in ("MISSION_ACK", "MISSION_COUNT"))
        out["read_during_upload"] = (got[1], _to(got[2]), got[2].get("type")) if got else None
        b.send(M.MAVLink_mission_request_int_message(1, 1, 0, MT))
        got = b.wait(kb2 + 1, lambda n, d: n in ("MISSION_ACK", "MISSION_ITEM_INT"))
        out["item_read_during_upload"] = (got[1], _to(got[2]), got[2].get("type")) if got else None
        # B starts an upload of its own: DENIED, to B ("busy"); A's transfer goes on
        kb3, ka3 = b.mark(), a.mark()
        b.send(M.MAVLink_mission_count_message(1, 1, 5, MT))
        got = b.wait(kb3, lambda n, d: n in ("MISSION_ACK", "MISSION_REQUEST"))
        out["count_during_upload"] = (got[1], _to(got[2]), got[2].get("type")) if got else None
        # B sends the item A's transfer waits for: DENIED, to B, but on A's link
        kb4 = b.mark()
        b.send(_item(0))
        time.sleep(0.4)
        out["item_from_b"] = {"b": [(_to(d), d["type"]) for _, _, d in b.since(kb4, "MISSION_ACK")],
                              "a": [(_to(d), d["type"]) for _, _, d in a.since(ka3, "MISSION_ACK")]}
        out["b_saw_a_requests"] = len(b.since(kb, "MISSION_REQUEST", "MISSION_REQUEST_INT"))
        # a command's ACK: to the sender, on its link
        kb5, ka5 = b.mark(), a.mark()
        b.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                              M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        got = b.wait(kb5, lambda n, d: n == "COMMAND_ACK")
        out["command_ack_to"] = (got[2]["target_system"], got[2]["target_component"]) if got else None
        time.sleep(0.2)
        out["a_saw_b_command_ack"] = len(a.since(ka5, "COMMAND_ACK"))
        # the abandoned upload times out 8 s (of the vehicle's clock) after A's last message
        got = a.wait(ka, lambda n, d: n == "MISSION_ACK" and d["type"] == CANCELLED, timeout=60)
        out["cancelled_to"] = _to(got[2]) if got else None
        out["cancelled_after_s"] = round(got[0] - t_start, 1) if got and t_start is not None else None
        out["timeout_text"] = any("Mission upload timeout" in str(d["text"]) for _, _, d in a.since(ka, "STATUSTEXT"))
        # same ids from another link restart the uploader's transfer there
        ka6 = a.mark()
        a.send(M.MAVLink_mission_count_message(1, 1, 4, MT))
        a.wait(ka6, lambda n, d: n == "MISSION_REQUEST")
        b.close()  # a SITL serial port takes one client at a time
        c = Peer(url_b, US)  # the project's ids on B's link
        c.wait_clock()
        try:
            kc = c.mark()
            c.send(M.MAVLink_mission_count_message(1, 1, 4, MT))
            got = c.wait(kc, lambda n, d: n in ("MISSION_ACK", "MISSION_REQUEST"))
            out["same_ids_other_link"] = (got[1], _to(got[2])) if got else None
            out["same_ids_result"] = _upload(c, 4)
        finally:
            c.close()
    finally:
        a.close()
        b.close()
    return out


#: the facts measured on the SITL (sharing_facts on SERIAL0/SERIAL1, speed-up 5 and 10)
SITL_FACTS = {
    "upload": M.MAV_MISSION_ACCEPTED,
    "count_to": (QGC, 6),
    "item_to": QGC,
    "a_saw_b_replies": 0,
    "request_to": ("MISSION_REQUEST", US, 0),
    "read_during_upload": ("MISSION_ACK", QGC, DENIED),
    "item_read_during_upload": ("MISSION_ACK", QGC, DENIED),
    "count_during_upload": ("MISSION_ACK", QGC, DENIED),
    "item_from_b": {"b": [], "a": [(QGC, DENIED)]},
    "b_saw_a_requests": 0,
    "command_ack_to": QGC,
    "a_saw_b_command_ack": 0,
    "cancelled_to": US,
    "timeout_text": True,
    "same_ids_other_link": ("MISSION_REQUEST", US),
    "same_ids_result": M.MAV_MISSION_ACCEPTED,
}


def check_facts(got: dict) -> None:
    for k, want in SITL_FACTS.items():
        assert got[k] == want, f"{k}: {got[k]!r}, the SITL: {want!r} (all: {got})"
    # ArduPilot's 8 s of silence, read from the vehicle's 3 Hz fixes (a third of a second either way)
    assert 7.3 <= got["cancelled_after_s"] <= 9.0, got


@pytest.fixture(scope="module")
def mock_facts():
    with MockVehicle(speedup=10.0) as v:
        yield sharing_facts(v.url, v.url)  # two connections to the mock's one port: two links


def test_mock_shares_the_vehicle_as_the_sitl_does(mock_facts):
    check_facts(mock_facts)


@pytest.mark.sitl
def test_sitl_shares_the_vehicle_as_measured(vehicle):
    got = sharing_facts(vehicle.urls[0], vehicle.urls[1])
    check_facts(got)


# -- through MAVProxy, on the SITL ---------------------------------------------------------------

needs_mavproxy = pytest.mark.skipif(mavproxy_path() is None,
                                    reason="mavproxy.py not found: pip install MAVProxy (the dev extra)")


@pytest.fixture(scope="module")
def sitl_router(sitl, tmp_path_factory):
    if mavproxy_path() is None:
        pytest.skip("mavproxy.py not found: pip install MAVProxy (the dev extra)")
    # SERIAL2: SERIAL0 is the fixtures' (reset_vehicle connects there before each test), SERIAL0
    # and SERIAL1 are test_sitl_shares_the_vehicle_as_measured's
    with mavproxy(sitl.urls[2], tmp_path_factory.mktemp("mavproxy")) as r:
        yield r


@pytest.mark.sitl
@needs_mavproxy
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_twenty_uploads_through_mavproxy_beside_qgc_on_the_sitl(vehicle, sitl_router, transport):
    with QGCLike(("udp", sitl_router.udp_port), poll_s=0.5) as qgc, \
            connect(sitl_router.tcp_url, transport, **{**LINK[transport], "attempts": 1}) as link:
        assert qgc.wait_heard(30)
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        t0 = time.monotonic()

        def truth():
            return link.download()  # the vehicle's store, read again
        failures, mixed, took = run_uploads(link, vehicle, truth=truth)
        wall = time.monotonic() - t0
    seen = qgc.snapshot()
    assert not failures and not mixed, (failures, mixed, events)
    assert seen.not_for_it > 0 and seen.requests_for_it == 0, seen
    assert seen.downloads >= 3, seen
    print(f"SITL via MAVProxy, {transport}: 20 uploads in {wall:.1f} s, max {max(took):.2f} s, mean "
          f"{sum(took) / len(took):.2f} s; QGC-like {seen}; events: "
          f"{sorted({(k, f.get('call'), f.get('result'), f.get('addressed_to')) for k, _, f in events})} "
          f"({len(events)})")


@pytest.mark.sitl
@needs_mavproxy
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_upload_waits_out_an_abandoned_upload_on_the_sitl(vehicle, sitl_router, transport):
    """QGroundControl (behind the router) starts an upload and goes silent: the SITL denies ours
    until its 8 s timeout (0.8 s at speed-up 10); the upload waits (busy events) and goes through
    with a single whole-transfer attempt."""
    from tests.transport.conftest import survey
    # MAVSDK's MissionRaw takes the DENIED addressed to the other client as its own end, and the
    # transport finishes the transfer through MavlinkDirect (docs/transport.md); on a clean
    # clone's run that went silent once after item 0: one whole-transfer retry, recorded as an
    # event, is allowed there. pymavlink filters by target itself: one attempt.
    attempts = 1 if transport == "pymavlink" else 2
    with QGCLike(("udp", sitl_router.udp_port)) as qgc, \
            connect(sitl_router.tcp_url, transport, **{**LINK[transport], "attempts": attempts}) as link:
        assert qgc.wait_heard(30)
        link.upload(survey(10, name="old"))
        events = []
        link.add_event_listener(lambda kind, msg, **f: events.append((kind, msg, f)))
        qgc.abandon_upload(5)
        time.sleep(0.1)
        sent = survey(30, name="new")
        got = link.upload(sent)
    check_readback(sent, got)
    busy = [f for kind, _, f in events if kind == "busy"]
    assert busy and {f["call"] for f in busy} == {"upload"} and {f["attempt"] for f in busy} <= {1, attempts}, events
    # any whole-transfer retry is an event; MAVSDK's transfer finished through MavlinkDirect within
    # an attempt is one too (``addressed_to``: whose DENIED MissionRaw took), not a whole transfer
    retries = [f for kind, _, f in events if kind == "retry" and f.get("call") == "upload" and f.get("attempt", 1) > 1
               and "addressed_to" not in f]
    assert len(retries) <= attempts - 1, events
    assert not differences(sent, got)



@pytest.mark.sitl
@pytest.mark.timeout(300)
@needs_mavproxy
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_serve_hands_over_through_mavproxy_beside_qgc(tmp_path, vehicle, open_link, sitl_router, transport):
    """``serve`` through MAVProxy beside the QGroundControl-like client: an obstacle posted ahead
    of the vehicle on its lane is handed over (hold, upload, verify, AUTO) within 3 s of wall time
    (issue 22 measured 36 s, held safely in POSHOLD, before these changes)."""
    import json

    import httpx
    from shapely.geometry import Polygon

    from gbnn_mission.service.runner import Service
    from gbnn_mission.transport import ArduSubMode
    from tests.sitl.conftest import ll, ne, service_config, sim_wait, wait_for
    from tests.sitl.test_ardusub_service import _lane_motion, events, near_vehicle

    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    survey = near_vehicle(tmp_path, rec, -2, -6, 42, 6)
    south = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)[0] - 2
    with QGCLike(("udp", sitl_router.udp_port), poll_s=0.5) as qgc:
        assert qgc.wait_heard(30)
        service = Service(service_config(tmp_path, survey, sitl_router.tcp_url, transport=transport, end="loiter",
                                         obstacle_clearance_m=3.0))
        try:
            service.start()
            lo, hi = south + 2, south + 42
            n, e, d = wait_for(lambda: (m := _lane_motion(rec)) and lo < m[0] + 24 * m[2] < hi and m,
                               sim_wait(200), "the vehicle sailing a lane with room ahead", sitl=vehicle)
            cn = n + 18 * d
            box = Polygon([(e - 1, cn - 1), (e + 1, cn - 1), (e + 1, cn + 1), (e - 1, cn + 1)])  # (east, north)
            ring = [list(reversed(ll(y, x))) for x, y in box.exterior.coords]
            t_post, wall_post = rec.now, time.time()
            r = httpx.post(f"http://127.0.0.1:{service.api_port}/api/obstacles", timeout=10,
                           headers={"Content-Type": "application/geo+json"}, content=json.dumps(
                {"type": "Feature", "properties": {"id": "rock", "buffer_m": 3.0},
                 "geometry": {"type": "Polygon", "coordinates": [ring]}}))
            assert r.status_code == 202, r.text
            wait_for(lambda: any(e["version"] == 2 for e in events(service, "mission")), sim_wait(60),
                     "mission v2 handed over")
            held = wait_for(lambda: next((f for f in rec.track(t_post) if f.mode == ArduSubMode.POSHOLD), None),
                            10, "POSHOLD on the vehicle")
            resumed = wait_for(lambda: next((f for f in rec.track(held.t) if f.mode == ArduSubMode.AUTO), None),
                               10, "AUTO again")
            v2 = service.store.load_mission(2)
            log = [(e["kind"], e["message"][:160]) for e in service.store.events(1000)]
        finally:
            service.stop()
    seen = qgc.snapshot()
    took = resumed.wall - wall_post
    print(f"serve via MAVProxy, {transport}: post to AUTO {took:.2f} s wall ({resumed.t - t_post:.1f} s of the "
          f"vehicle's), POSHOLD after {held.wall - wall_post:.2f} s; planning {v2['planning_seconds']:.2f} s, "
          f"hand-over {v2['handoff_seconds']:.2f} s; QGC-like {seen}; transport events "
          f"{[k for k, _ in log if k in ('retry', 'busy')]}")
    assert not [x for x in log if x[0] in ("handoff-failed", "error")], log
    assert took <= 3.0, f"post to AUTO took {took:.2f} s: {log}"
    assert seen.requests_for_it == 0 and seen.not_for_it > 0, seen
