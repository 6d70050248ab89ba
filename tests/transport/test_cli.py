"""The upload / download / mission-status / mock-vehicle commands against the mock."""

from __future__ import annotations

import subprocess
import sys

from gbnn_mission.cli import main
from gbnn_mission.export.waypoints import read_waypoints, render_waypoints
from gbnn_mission.mission.items import Mission
from tests.checkers import check_readback
from tests.transport.conftest import survey


def test_upload_start_download_status(vehicle_factory, transport, tmp_path, capsys):
    v = vehicle_factory(speedup=2.0)  # MAVSDK's own 1 Hz heartbeat plus ours keep it armed
    sent = survey(30, mixed=False)
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(sent))
    assert main(["upload", str(f), "--connect", v.url, "--transport", transport, "--start"]) == 0
    out = capsys.readouterr().out
    assert "30 items (home + 29) uploaded" in out and "verified" in out and "mode AUTO" in out
    check_readback(read_waypoints(f), Mission.from_items(v.mission()))
    assert v.wait_until(lambda v: v.armed and v.mode == 3, 2.0)
    g = tmp_path / "back.waypoints"
    assert main(["download", "--connect", v.url, "--transport", transport, "--out", str(g)]) == 0
    check_readback(read_waypoints(f), read_waypoints(g))
    assert main(["mission-status", "--connect", v.url, "--transport", transport]) == 0
    assert "mission active" in capsys.readouterr().out


def test_upload_error_is_one_line(vehicle_factory, transport, tmp_path, capsys):
    v = vehicle_factory(capacity=10)
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(survey(20, mixed=False)))
    assert main(["upload", str(f), "--connect", v.url, "--transport", transport]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "NO_SPACE" in err and "holds 1 items" in err


def test_mock_vehicle_command_runs_and_stops(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "gbnn_mission.cli", "mock-vehicle", "--listen",
                          "tcp://127.0.0.1:0", "--duration", "1.5"], stdout=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert "connect with tcpout://127.0.0.1:" in line
        assert p.wait(10) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(5)


def test_mock_vehicle_refuses_other_hosts(capsys):
    assert main(["mock-vehicle", "--listen", "tcp://0.0.0.0:5760", "--duration", "0"]) == 2
    assert "only binds or sends to 127.0.0.1" in capsys.readouterr().err


def test_upload_follow_stays_connected_to_the_end(vehicle_factory, tmp_path, capsys):
    v = vehicle_factory(speedup=50.0)
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(survey(6, mixed=False)))
    assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--start", "--follow",
                 "--heartbeat-hz", "25"]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith("mission complete"), out
    assert v.armed and v.mission_state == 5  # the heartbeat kept the GCS failsafe quiet to the end
    assert sorted(set(v.reached)) == list(range(1, 6))


def test_upload_start_without_follow_warns_about_the_failsafe(vehicle_factory, tmp_path, capsys):
    v = vehicle_factory()
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(survey(5, mixed=False)))
    assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--start"]) == 0
    assert "FS_GCS_ENABLE" in capsys.readouterr().out


def _sailing_vehicle(vehicle_factory):
    """A mock sailing a mission in AUTO, kept armed by a ground station's link (returned)."""
    from gbnn_mission.transport import connect
    v = vehicle_factory(speedup=5.0)
    gcs = connect(v.url, "pymavlink", heartbeat_hz=5.0)
    gcs.upload(survey(10, mixed=False, spacing_deg=2e-4))
    gcs.start()
    assert v.wait_until(lambda v: v.current_seq >= 1 and v.armed, 5.0)
    return v, gcs


def test_upload_to_a_sailing_vehicle_is_refused_and_changes_nothing(vehicle_factory, tmp_path, capsys):
    v, gcs = _sailing_vehicle(vehicle_factory)
    try:
        before = v.mission()
        f = tmp_path / "new.waypoints"
        f.write_text(render_waypoints(survey(4, mixed=False, spacing_deg=1e-4)))
        assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink"]) == 2
        err = capsys.readouterr().err
        assert "sailing a mission in AUTO" in err and "--hold" in err
        assert v.mission() == before and v.mode == 3
    finally:
        gcs.close()


def test_upload_hold_switches_a_sailing_vehicle_safely(vehicle_factory, tmp_path, capsys):
    v, gcs = _sailing_vehicle(vehicle_factory)
    try:
        new = survey(4, mixed=False, spacing_deg=1e-4)
        f = tmp_path / "new.waypoints"
        f.write_text(render_waypoints(new))
        assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--hold"]) == 0
        out = capsys.readouterr().out
        assert "held the vehicle in POSHOLD" in out and "resumed in AUTO at item 1" in out
        check_readback(new, Mission.from_items(v.mission()))
        assert v.mode == 3 and v.armed and v.current_seq in (1, 2)
    finally:
        gcs.close()
