"""A lost link on the real ArduSub SITL (issue 22, part 2; marked ``sitl``): the service's link
runs through a relay that the test cuts, as a radio, a router or a tether drops.

- Cut for longer than the vehicle's GCS failsafe (5 s of its clock): the loss is reported within
  5 s, the service reconnects within 10 s of the link's return, finds the vehicle disarmed by its
  failsafe, reads back its mode, position and mission, arms it again and flies the survey to done.
- The vehicle's process killed and started again behind the same address: the same, from a
  vehicle that came back with nothing of ours (a new boot: no mission, at home).
"""

from __future__ import annotations

import time

import pytest

from gbnn_mission.service.runner import Service
from gbnn_mission.service.vehicle import GCS_FAILSAFE
from gbnn_mission.transport import ArduSubMode
from tests.relay import Relay
from tests.sitl.conftest import ne, service_config, sim_wait, sitl_tier, box_geojson, wait_for

pytestmark = [*sitl_tier, pytest.mark.timeout(300)]


def _kinds(service) -> list[str]:
    return [e["kind"] for e in service.store.events(2000)]


def _target(url: str) -> tuple[str, int]:
    host, port = url.removeprefix("tcpout://").rsplit(":", 1)
    return host, int(port)


def _survey_here(tmp_path, open_link, vehicle):
    # the watch link speaks as sysid 254: ArduSub's GCS failsafe counts only SYSID_MYGCS's (255)
    # heartbeats, so the service's link alone keeps the vehicle armed
    watch, rec = open_link("pymavlink", url=vehicle.urls[1], system_id=254)
    n, e = ne(rec.fixes[-1].lat, rec.fixes[-1].lon)
    return box_geojson(tmp_path / "box.geojson", n - 2, e - 6, n + 22, e + 6), watch, rec


@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_a_cut_link_is_reported_and_the_survey_goes_on_to_done(tmp_path, vehicle, open_link, transport):
    survey, watch, rec = _survey_here(tmp_path, open_link, vehicle)
    with Relay(_target(vehicle.url)) as relay:
        cfg = service_config(tmp_path, survey, relay.url, transport=transport)
        cfg = cfg.model_copy(update={"vehicle": cfg.vehicle.model_copy(update={"link_timeout_s": 2.0})})
        service = Service(cfg)
        try:
            service.start()
            wait_for(lambda: service.status()["covered_cells"] >= 4, sim_wait(120), "a few cells covered")
            relay.cut()
            t_cut = time.monotonic()
            wait_for(lambda: service.status()["state"] == "link-lost", 5.0, "the loss reported")
            lost_after = time.monotonic() - t_cut
            wait_for(lambda: not watch.status().armed, 10.0, "the vehicle's GCS failsafe (seen on the watch link)")
            relay.mend()
            t_back = time.monotonic()
            wait_for(lambda: service.status()["state"] != "link-lost", 10.0, "the reconnect")
            back_after = time.monotonic() - t_back
            kinds = _kinds(service)
            assert kinds.index("link-lost") < kinds.index("link-restored") < kinds.index("link-resync"), kinds
            resync = [e for e in service.store.events(2000) if e["kind"] == "link-resync"][-1]
            assert resync["armed"] is False, resync  # disarmed by its GCS failsafe meanwhile
            # the words the service reads a GCS failsafe from ("MYGCS: 255, heartbeat lost")
            assert any(GCS_FAILSAFE.search(t) for t in watch.statustexts()), watch.statustexts()[-5:]
            assert service.wait_done(sim_wait(300)), service.status()
            st = service.status()
            assert st["state"] == "done" and st["coverage_rate"] == 1.0, st
            print(f"{transport}: loss reported {lost_after:.2f} s after the cut, reconnected "
                  f"{back_after:.2f} s after the link came back")
        finally:
            service.stop()


def test_a_mode_command_is_acknowledged_after_the_change_and_the_same_mode_again(open_link):
    """What the hand-over relies on (docs/service.md): ArduSub acknowledges a mode switch after
    making it, so the first HEARTBEAT after the ACK already says the new mode; and a switch to the
    mode it is in is ACCEPTED (a brake commanded whatever the cached mode says)."""
    link, rec = open_link("pymavlink")
    for mode in (ArduSubMode.POSHOLD, ArduSubMode.POSHOLD, ArduSubMode.MANUAL, ArduSubMode.POSHOLD):
        link.set_mode(mode)  # raises unless ACCEPTED
        beats = link.status().heartbeats
        with link._cv:
            link._status = link._status.with_fields({"mode": -1})  # forget the ACK's word
        st = link.wait_status(lambda s: s.heartbeats > beats, 5.0)
        assert st.mode == mode, f"the first HEARTBEAT after the ACK of {mode.name} says {st.mode_name}"


# last in the module: it restarts the module's SITL (a new boot, whose boot texts only the
# service's link sees)
def test_a_vehicle_restarted_behind_the_same_address_is_found_again(tmp_path, vehicle, open_link):
    survey, watch, rec = _survey_here(tmp_path, open_link, vehicle)
    with Relay(_target(vehicle.url)) as relay:
        cfg = service_config(tmp_path, survey, relay.url)
        cfg = cfg.model_copy(update={"vehicle": cfg.vehicle.model_copy(update={"link_timeout_s": 2.0})})
        service = Service(cfg)
        try:
            service.start()
            wait_for(lambda: service.status()["covered_cells"] >= 4, sim_wait(120), "a few cells covered")
            covered = service.status()["covered_cells"]
            watch.close()
            relay.cut()
            vehicle.stop()  # the vehicle's process killed
            wait_for(lambda: service.status()["state"] == "link-lost", 5.0, "the loss reported")
            vehicle.start()
            relay.mend(_target(vehicle.url))
            t_back = time.monotonic()
            wait_for(lambda: service.status()["state"] != "link-lost", 10.0, "the reconnect")
            back_after = time.monotonic() - t_back
            resync = [e for e in service.store.events(2000) if e["kind"] == "link-resync"][-1]
            assert resync["mission_ours"] is False, resync  # a new boot (-w): no mission of ours
            # a new boot needs its EKF on GPS before AUTO: the hand-over is retried until then
            assert service.wait_done(sim_wait(400)), service.status()
            st = service.status()
            assert st["coverage_rate"] == 1.0 and st["covered_cells"] >= covered, st
            print(f"reconnected {back_after:.2f} s after the restarted vehicle's return")
        finally:
            service.stop()
