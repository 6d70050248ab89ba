"""``plan-grid --algorithm bnn``: the BNN baseline from the command line."""

import json

from gbnn_mission.cli import main
from tests.conftest import EXAMPLES


def test_algorithm_bnn_report_has_stays_per_deadlock(tmp_path, capsys):
    rep = tmp_path / "r.json"
    assert main(["plan-grid", str(EXAMPLES / "pocket-12.map"), "--algorithm", "bnn",
                 "--report", str(rep)]) == 0
    r = json.loads(rep.read_text())
    assert r["algorithm"] == "bnn" and r["coverage_rate"] == 1.0
    assert r["stays"] > 0 and r["stays"] == sum(d["stays"] for d in r["deadlock_table"])
    assert r["params"]["A"] == 20.0 and r["params"]["mu"] == 0.7
    assert "stays" in capsys.readouterr().out


def test_algorithm_defaults_to_gbnn(tmp_path):
    rep = tmp_path / "r.json"
    assert main(["plan-grid", str(EXAMPLES / "pocket-12.map"), "--report", str(rep)]) == 0
    r = json.loads(rep.read_text())
    assert r["algorithm"] == "gbnn" and r["stays"] == 0
    assert all(d["stays"] == 0 for d in r["deadlock_table"])
