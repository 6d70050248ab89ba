"""``plan`` and the swept water (issue 23): the line and the report say the swept share beside
the cell figures; ``--edge-margin`` keeps the track off the edge and says what it costs."""

import json

import pytest

from gbnn_mission.cli import main
from tests.conftest import EXAMPLES

HARBOUR = [str(EXAMPLES / "harbour.survey.geojson"), "--obstacles", str(EXAMPLES / "harbour.obstacles.geojson"),
           "--clearance", "1", "--cell-size", "10", "--quiet"]


def test_plan_prints_and_reports_the_swept_share(tmp_path, capsys):
    rep = tmp_path / "r.json"
    assert main(["plan", *HARBOUR, "--out", str(tmp_path / "h.waypoints"), "--report", str(rep)]) == 0
    out = capsys.readouterr().out
    r = json.loads(rep.read_text())
    assert f"{100 * r['swept_share']:.2f}% of the navigable water swept" in out
    assert f"{100 * r['coverage_rate']:.1f}% of the survey area" in out   # kept beside it
    assert r["swept_share"] >= 0.995 and r["edge_margin_m"] == 0.0


def test_edge_margin_costs_swept_water_and_is_checked(tmp_path, capsys):
    rep = tmp_path / "m.json"
    assert main(["plan", *HARBOUR, "--edge-margin", "4", "--out", str(tmp_path / "m.waypoints"),
                 "--report", str(rep)]) == 0
    r = json.loads(rep.read_text())
    assert r["edge_margin_m"] == 4.0 and r["swept_share"] < 1.0
    capsys.readouterr()
    assert main(["plan", *HARBOUR, "--edge-margin", "-1", "--out", str(tmp_path / "x.waypoints")]) != 0
    assert "--edge-margin -1" in capsys.readouterr().err
    assert not (tmp_path / "x.waypoints").exists()


def test_edge_margin_is_refused_for_a_fleet(tmp_path, capsys):
    assert main(["plan", *HARBOUR, "--edge-margin", "2", "--vehicles", "2",
                 "--out", str(tmp_path / "f.waypoints")]) != 0
    assert "--edge-margin plans one vehicle" in capsys.readouterr().err
