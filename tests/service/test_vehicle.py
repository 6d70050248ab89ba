"""One vehicle of the service (gbnn_mission/service/vehicle.py) on a link set by hand: when a
vehicle that dropped out may rejoin."""

from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace

import pytest

from gbnn_mission.service.runner import Service
from tests.service.test_fleet_separation import status_at
from tests.service.test_fleet_serve import fleet_config


class Heard:
    """A link that reports a status whose last HEARTBEAT came ``ago`` wall seconds ago, and
    says it is lost only when told (the transport does after vehicle.link_timeout_s)."""

    def __init__(self, ago: float, *, lost: bool = False):
        self.st = dataclasses.replace(status_at(0, 0, sailing=True), heartbeat_at=time.monotonic() - ago)
        self.lost = lost
        self.heartbeats_paused = False
        self.pauses_heartbeats = True
        self.name = "pymavlink"

    def status(self):
        return self.st

    def link_lost(self):
        return self.lost


@pytest.fixture
def fleet(tmp_path, survey_file):
    fake = {n: SimpleNamespace(url=f"tcp://127.0.0.1:{k}", speedup=1.0) for k, n in enumerate(("a", "b"), 1)}
    service = Service(fleet_config(tmp_path, survey_file, fake, silent_s=1.0, rejoin_s=0.0))
    try:
        yield service
    finally:
        service._pool.shutdown()


def test_a_vehicle_dropped_out_silent_does_not_rejoin_before_it_is_heard_again(fleet):
    v = fleet.vehicles[1]
    v.link = Heard(ago=1.5)  # silent for fleet.silent_s, not yet lost to the transport (3 s)
    v.drop("link silent: no HEARTBEAT for 1.5 s")
    assert v.unheard() and not v.may_rejoin()  # before, it rejoined here and could not be held
    v.link.lost = True
    assert not v.may_rejoin()
    v.link = Heard(ago=0.1)  # heard again, armed
    assert not v.unheard() and v.may_rejoin()
