import json

import pytest

from gbnn_mission.cli import main
from tests.conftest import EXAMPLES

MAP = EXAMPLES / "pocket-12.map"


def test_report_and_pictures(tmp_path, capsys):
    rep, png, act = tmp_path / "r.json", tmp_path / "p.png", tmp_path / "a.png"
    rc = main(["plan-grid", str(MAP), "--report", str(rep), "--png", str(png),
               "--activity-png", str(act), "--activity-step", "5"])
    assert rc == 0
    r = json.loads(rep.read_text())
    for key in ["coverage_rate", "reachable_cells", "covered_cells", "unreachable_cells", "total_steps",
                "overlap_steps", "overlap_rate", "turns", "deadlocks", "escapes", "planning_seconds", "path"]:
        assert key in r, key
    assert r["coverage_rate"] == 1.0 and set(r["escapes"]) == {"landscape", "geodesic"}
    assert len(r["path"]) == r["total_steps"] + 1 and r["path"][0] == [0, 9]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert act.read_bytes()[:4] == b"\x89PNG"
    assert "cells covered (100.00%)" in capsys.readouterr().out


def test_start_and_params(tmp_path, capsys):
    assert main(["plan-grid", str(MAP), "--start", "11,0", "--beta", "0.5", "--c", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["start"] == [11, 0] and out["params"]["beta"] == 0.5 and "path" not in out


@pytest.mark.parametrize("args, words", [
    (["nope.map"], "no such map file"),
    ([str(MAP), "--start", "3,7"], "on an obstacle"),
    ([str(MAP), "--start", "99,0"], "outside"),
    ([str(MAP), "--beta", "2"], "parameter beta=2.0 is invalid"),
    ([str(MAP), "--E", "0"], "parameter E="),
])
def test_errors_are_one_line_and_exit_2(args, words, capsys):
    assert main(["plan-grid", *args]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_map_without_start(tmp_path, capsys):
    f = tmp_path / "m.map"
    f.write_text("...\n...\n")
    assert main(["plan-grid", str(f)]) == 2
    assert "no start cell" in capsys.readouterr().err
    assert main(["plan-grid", str(f), "--start", "0,0"]) == 0


def test_unwritable_report(tmp_path, capsys):
    assert main(["plan-grid", str(MAP), "--report", str(tmp_path / "no" / "r.json")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_console_script_runs():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "gbnn_mission.cli", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and "plan-grid" in out.stdout
