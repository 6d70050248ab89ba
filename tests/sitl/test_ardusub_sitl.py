"""A real ArduSub SITL in the loop (marked ``sitl``; skipped unless ARDUSUB_SITL names a binary),
and the launcher's namespace plumbing checked with the mock standing in for the binary."""

from __future__ import annotations

import os
import stat
import sys
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.transport import connect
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


@pytest.mark.sitl
@pytest.mark.slow
@needs_sitl
def test_sitl_upload_readback_and_sail():
    with ArduSubSITL.from_env(speedup=1) as sitl, connect(sitl.url, "mavsdk", connect_timeout=60) as link:
        st = link.wait_status(lambda s: s.lat is not None and s.home is not None, 90)
        sent = survey(4, spacing_deg=5e-5, mixed=False)
        check_readback(sent, link.upload(sent))
        deadline = time.monotonic() + 120  # the EKF needs about 37 s before AUTO is accepted
        while True:
            try:
                link.start()
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(2)
        st = link.wait_status(lambda s: s.mission_state == mavlink.MISSION_STATE_COMPLETE or not s.armed, 300)
        assert st.armed, f"disarmed during the mission: {link.statustexts()[-5:]}"
        assert link.reached() == [1, 2, 3]
