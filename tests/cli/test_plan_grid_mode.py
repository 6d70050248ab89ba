"""plan-grid --mode fast|faithful and --quiet (docs/fast-mode.md)."""

import json

import pytest

from gbnn_mission.cli import main
from tests.conftest import bundled_grid_maps
from tests.native.conftest import require_native


def _report(tmp_path, capsys, *extra):
    out = tmp_path / "r.json"
    assert main(["plan-grid", str(bundled_grid_maps()[0]), "--report", str(out), "--quiet", *extra]) == 0
    capsys.readouterr()
    return json.loads(out.read_text())


def test_modes_print_the_same_plan(tmp_path, capsys):
    fast = _report(tmp_path, capsys)
    faithful = _report(tmp_path, capsys, "--mode", "faithful")
    assert fast["params"]["mode"] == "fast" and faithful["params"]["mode"] == "faithful"
    assert fast["path"] == faithful["path"] and fast["total_steps"] == faithful["total_steps"] == 831
    for engine in ("numba", "numpy", "c"):
        if engine == "c":
            require_native()
        other = _report(tmp_path, capsys, "--engine", engine)
        assert other["params"]["engine"] == engine
        assert other["path"] == fast["path"] and other["kernel_load_seconds"] >= 0.0


def test_unknown_mode_is_refused(capsys):
    with pytest.raises(SystemExit) as err:
        main(["plan-grid", str(bundled_grid_maps()[0]), "--mode", "quick"])
    assert err.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_bnn_takes_the_engine_and_refuses_numba(tmp_path, capsys):
    pocket = bundled_grid_maps()[0].parent / "pocket-12.map"
    out = tmp_path / "r.json"
    assert main(["plan-grid", str(pocket), "--algorithm", "bnn", "--engine", "numpy", "--quiet",
                 "--report", str(out)]) == 0
    assert json.loads(out.read_text())["coverage_rate"] == 1.0
    capsys.readouterr()
    assert main(["plan-grid", str(pocket), "--algorithm", "bnn", "--engine", "numba", "--quiet"]) == 2
    assert "BNN runs on c or numpy" in capsys.readouterr().err
