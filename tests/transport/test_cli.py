"""The upload / download / mission-status / mock-vehicle commands against the mock."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from gbnn_mission.cli import main
from gbnn_mission.export.waypoints import read_waypoints, render_waypoints
from gbnn_mission.mission.items import Mission
from tests.checkers import check_readback
from tests.transport.conftest import survey


def test_upload_start_download_status(vehicle_factory, transport, tmp_path, capsys):
    from gbnn_mission.transport import connect
    v = vehicle_factory(speedup=10.0)
    # a ground station stays connected, as QGroundControl would: the vehicle stays armed between
    # the commands (each connects anew; at 2 heartbeats a second each alone would let it disarm)
    gcs = connect(v.url, "pymavlink", heartbeat_hz=10.0)
    try:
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
    finally:
        gcs.close()


def test_upload_error_is_one_line(vehicle_factory, transport, tmp_path, capsys):
    v = vehicle_factory(capacity=10)
    f = tmp_path / "m.waypoints"
    f.write_text(render_waypoints(survey(20, mixed=False)))
    assert main(["upload", str(f), "--connect", v.url, "--transport", transport]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "NO_SPACE" in err and "holds 1 items" in err


def test_mock_vehicle_command_runs_and_stops(capsys):
    """The command prints where to connect, listens there until --duration is over, then stops
    (in this process: the command's code, not the interpreter, is what is tested)."""
    done = []
    t = threading.Thread(target=lambda: done.append(main(["mock-vehicle", "--listen", "tcp://127.0.0.1:0",
                                                          "--duration", "1.0"])), daemon=True)
    t.start()
    try:
        end, out = time.monotonic() + 10, ""
        while "\n" not in out and time.monotonic() < end:
            out += capsys.readouterr().out
            time.sleep(0.01)
        assert "connect with tcpout://127.0.0.1:" in out, out
        port = int(out.split("tcpout://127.0.0.1:")[1].split()[0])
        socket.create_connection(("127.0.0.1", port), timeout=2).close()  # listening while it runs
    finally:
        t.join(10)
    assert not t.is_alive() and done == [0]
    with pytest.raises(OSError):  # and stopped listening
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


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
    """A mock sailing a mission in AUTO (past its item 2), kept armed by a ground station's link."""
    from gbnn_mission.transport import connect
    v = vehicle_factory(speedup=20.0)
    gcs = connect(v.url, "pymavlink", heartbeat_hz=20.0)  # one heartbeat per simulated second
    gcs.upload(survey(10, mixed=False, spacing_deg=1e-4))
    gcs.start()
    # beyond item 1, so that resuming without a set-current (at the stored seq) would show
    assert v.wait_until(lambda v: v.current_seq >= 2 and v.armed, 10.0)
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
    from gbnn_mission.transport import ArduSubMode

    v, gcs = _sailing_vehicle(vehicle_factory)
    samples = []  # (mode, current seq, stored items, true speed) of the mock, all along the CLI's run
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            with v._lock:
                samples.append((v.mode, v.nav.seq, v.mission(), abs(v.nav.vel[0]) + abs(v.nav.vel[1])))
            time.sleep(0.002)

    sampler = threading.Thread(target=sample, daemon=True)
    try:
        old = v.mission()
        new = survey(4, mixed=False, spacing_deg=3e-4)  # new item 1 beyond where it holds (11-22 m north)
        f = tmp_path / "new.waypoints"
        f.write_text(render_waypoints(new))
        sampler.start()
        assert main(["upload", str(f), "--connect", v.url, "--transport", "pymavlink", "--hold"]) == 0
        time.sleep(0.1)
    finally:
        stop.set()
        sampler.join(5)
        gcs.close()
    out = capsys.readouterr().out
    assert "held the vehicle in POSHOLD" in out and "resumed in AUTO at item 1" in out
    final = v.mission()
    check_readback(new, Mission.from_items(final))
    # every moment the stored mission was neither the old nor the new one, the vehicle held in POSHOLD
    changing = [i for i, (_, _, m, _) in enumerate(samples) if m != old]
    assert changing, "the upload was seen"
    first_change, done = changing[0], next(i for i, s in enumerate(samples) if s[2] == final)
    assert all(mode == ArduSubMode.POSHOLD for mode, _, _, _ in samples[first_change:done + 1]), \
        "the upload ran in POSHOLD only"
    # and it had stopped before the first item was written (reported speed under 0.1 m/s)
    assert samples[first_change][3] < 0.1
    # resumed at item 1 of the new mission: the first AUTO sample after the hold is at seq 1
    resumed = next(i for i in range(done, len(samples)) if samples[i][0] == ArduSubMode.AUTO)
    assert samples[resumed][1] == 1 and samples[resumed][2] == final, samples[resumed][:2]
    assert all(seq >= 1 for _, seq, _, _ in samples[resumed:])
    assert v.mode == ArduSubMode.AUTO and v.armed and v.current_seq in (1, 2)
