"""bench/replan_swath.py runs and prints what it says: the service's way (water) sweeps the water
a new obstacle leaves, the way before it (cells) did not."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def test_the_replan_by_water_sweeps_the_water_the_replan_by_cells_left(capsys):
    spec = importlib.util.spec_from_file_location(
        "replan_swath", Path(__file__).resolve().parents[2] / "bench" / "replan_swath.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--repeat", "1", "--cell", "4"]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[2:]}
    assert float(rows["water"][-1]) >= 0.995  # issue 23's target
    assert float(rows["water"][-1]) > float(rows["cells"][-1])
