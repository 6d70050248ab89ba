"""The service killed (SIGKILL) mid-mission and started again resumes with its coverage intact."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.geo.survey import Survey
from gbnn_mission.geo.gridding import grid_survey
from tests.service.conftest import heartbeat_hz

#: The mission's speed here (m/s): nothing is in the vehicle's way, and each metre sailed costs
#: wall time at speed-up 20 (the whole survey of 590 m: 15 s at 2 m/s, 3.7 s at 8 m/s); a fix
#: every 2.7 m still lies within the 4 m the service's "last waypoint reached" allows
SPEED_M_S = 8.0

pytestmark = pytest.mark.slow


def write_config(tmp_path, survey_file, mock) -> str:
    cfg = tmp_path / "svc.toml"
    cfg.write_text(f"""
[survey]
file = "{survey_file}"
cell_size_m = 10.0
lane_angle = 0.0
[mission]
depth_m = 2.0
speed_m_s = {SPEED_M_S}
[vehicle]
connect = "{mock.url}"
transport = "pymavlink"
heartbeat_hz = {heartbeat_hz(mock)}
[service]
state_dir = "{tmp_path / 'state'}"
port = 0
retry_delay_s = 0.2
""")
    return str(cfg)


def serve(cfg: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gbnn_mission.cli", "serve", "--config", cfg, "--exit-when-done"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def covered(state) -> np.ndarray:
    f = state / "covered.npy"
    return np.load(f) if f.exists() else np.zeros((1, 1), bool)


#: The service runs in its own process here, so the mock cannot slow down with it when the machine
#: is busy: the speed-up stays at 20, where the GCS failsafe's 5 s are 250 ms of wall time.
@pytest.mark.parametrize("mock", [20.0], indirect=True)
def test_killed_and_restarted_mid_mission(tmp_path, survey_file, mock):
    cfg = write_config(tmp_path, survey_file, mock)
    state = tmp_path / "state"
    procs = []
    try:
        p1 = serve(cfg)
        procs.append(p1)
        # under way in AUTO on the service's mission, with 20 cells covered
        assert mock.wait_until(lambda v: (v.armed and v.mode == mavlink.SUB_MODE_AUTO
                                          and v.mission_state == mavlink.MISSION_STATE_ACTIVE
                                          and covered(state).sum() >= 20) or p1.poll() is not None, 60)
        assert p1.poll() is None, p1.stdout.read()
        assert covered(state).sum() >= 20, "the first run covered too little in time"
        p1.send_signal(signal.SIGKILL)
        p1.wait(10)
        before = covered(state).copy()
        assert 20 <= before.sum() < 60
        # nobody is connected: the vehicle's GCS failsafe (5 s simulated) disarms it
        assert mock.wait_until(lambda v: not v.armed, 10), "the GCS failsafe did not trip"
        assert "GCS Failsafe: disarming" in mock.statustexts
        p2 = serve(cfg)
        procs.append(p2)
        out, _ = p2.communicate(timeout=120)
        assert p2.returncode == 0, out
        after = covered(state)
        assert (after | before).sum() == after.sum(), "coverage from before the kill was lost"
        # the saved map keeps every cell a track crossed, a partly-water edge cell off the
        # navigable ones included (the way in from the dock may cross one): count the navigable
        navigable = grid_survey(Survey.from_file(survey_file), cell_size=10.0, lane_angle=0.0).navigable
        assert navigable.sum() == 60 and (after & navigable).sum() == 60, out
        events = [json.loads(line) for line in (state / "events.jsonl").read_text().splitlines()]
        starts = [e for e in events if e["kind"] == "start"]
        assert starts[-1]["message"] == "resumed from the state folder" and starts[-1]["covered"] >= before.sum()
        assert "coverage 100.0%" in out
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
