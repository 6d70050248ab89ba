"""A real ArduSub SITL in the loop (marked ``sitl``; skipped unless ARDUSUB_SITL names a binary),
and the launcher's namespace plumbing checked with the mock standing in for the binary."""

from __future__ import annotations

import os
import stat
import sys

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.transport import ArduSubMode, connect
from sitl.ardusub_sitl import ENV, ArduSubSITL, netns_available
from tests.checkers import check_readback
from tests.transport.conftest import survey

needs_sitl = pytest.mark.skipif(not os.environ.get(ENV), reason=f"{ENV} is not set: no ArduSub SITL binary to run")


@pytest.mark.skipif(not netns_available(), reason="unshare -rn (private network namespace) is not available here")
def test_launcher_forwards_out_of_a_private_namespace(tmp_path):
    fake = tmp_path / "fake-ardusub"  # the mock on 127.0.0.1:5760 inside the namespace
    fake.write_text(f"#!/bin/sh\nexec {sys.executable} -m sitl.mock_vehicle --listen tcp://127.0.0.1:5760\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    with ArduSubSITL(str(fake), isolate=True) as sitl:
        assert sitl.url.startswith("tcpout://127.0.0.1:") and not sitl.url.endswith(":5760")
        with connect(sitl.url, "pymavlink", connect_timeout=15) as link:
            sent = survey(10)
            check_readback(sent, link.upload(sent))


def test_launcher_command_line(tmp_path, monkeypatch):
    """--defaults from the constructor, else ARDUSUB_SITL_DEFAULTS, else sub.parm beside the
    binary; -I N shifts the three ports by 10 N; -w wipes the EEPROM."""
    binary = tmp_path / "ardusub"
    binary.write_text("")
    monkeypatch.delenv("ARDUSUB_SITL_DEFAULTS", raising=False)
    assert ArduSubSITL(str(binary)).defaults is None
    (tmp_path / "sub.parm").write_text("")
    s = ArduSubSITL(str(binary), speedup=10, instance=2)
    cmd = s.command()
    assert cmd[cmd.index("--defaults") + 1] == str(tmp_path / "sub.parm")
    assert cmd[cmd.index("-I") + 1] == "2" and "-w" in cmd and cmd[cmd.index("--speedup") + 1] == "10"
    assert s.ports == (5780, 5782, 5783)
    monkeypatch.setenv("ARDUSUB_SITL_DEFAULTS", "/elsewhere/my.parm")
    assert ArduSubSITL(str(binary)).defaults == "/elsewhere/my.parm"
    assert ArduSubSITL(str(binary), defaults="/given.parm").defaults == "/given.parm"


@pytest.mark.sitl
@needs_sitl
@pytest.mark.parametrize("transport", ["pymavlink", "mavsdk"])
def test_sitl_upload_readback_and_sail(vehicle, transport):
    """Upload, verify and sail three waypoints; the link's own HEARTBEAT keeps the GCS failsafe
    quiet (the fixture's earlier ground station of sysid 255 has gone)."""
    with connect(vehicle.url, transport, connect_timeout=60, heartbeat_hz=10) as link:
        vehicle.wait_ready(link)
        sent = survey(4, spacing_deg=5e-5, mixed=False)
        check_readback(sent, link.upload(sent))
        link.start()
        st = link.wait_status(lambda s: s.mission_state == mavlink.MISSION_STATE_COMPLETE or not s.armed, 60)
        assert st.armed, f"disarmed during the mission: {link.statustexts()[-5:]}"
        assert link.reached() == [1, 2, 3]
        link.set_mode(ArduSubMode.MANUAL)
        link.disarm()
