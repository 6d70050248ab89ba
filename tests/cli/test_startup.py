"""Start-up: a command imports what it needs when it needs it (docs/cli.md, Start-up).

Each case runs the command in a fresh interpreter and looks at what it imported (sys.modules):
a behaviour test, not a timing one (bench/startup.py times them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gbnn_mission.cli import COMMANDS, build_parser
from gbnn_mission.planner import NUMPY_CELLS
from tests.conftest import EXAMPLES
from tests.native.conftest import require_native

HEAVY = ("numba", "scipy", "shapely", "pyproj", "pymavlink", "mavsdk", "fastapi", "uvicorn", "pydantic",
         "matplotlib", "tqdm")

_RUN = """
import json, sys
from gbnn_mission.cli import main
try:
    rc = main(sys.argv[1:])
except SystemExit as err:
    rc = err.code
print(json.dumps({"rc": rc, "modules": sorted({m.split(".")[0] for m in sys.modules})}))
"""


def imported_by(*argv: str, native: bool = True) -> tuple[int, set[str]]:
    """(exit code, top-level packages imported) of ``gbnn-mission ARGV`` in a fresh interpreter;
    ``native=False``: with the C kernels turned off (GBNN_MISSION_NATIVE=0)."""
    env = {**os.environ, "GBNN_MISSION_NATIVE": "1" if native else "0"}
    out = subprocess.run([sys.executable, "-c", _RUN, *argv], capture_output=True, text=True,
                         timeout=300, check=True, env=env)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return res["rc"], set(res["modules"])


def test_help_imports_no_sub_command_and_no_library():
    rc, mods = imported_by("--help")
    assert rc == 0
    assert not mods & {*HEAVY, "numpy"}, mods & {*HEAVY, "numpy"}


def _bigger_map(tmp_path):
    n = int(NUMPY_CELLS ** 0.5) + 2  # just above the numpy engine's limit
    free = np.ones((n, n), dtype=bool)
    free[n // 3:2 * n // 3, n // 3] = False
    rows = ["".join("." if v else "#" for v in row) for row in free[::-1]]
    rows[-1] = "S" + rows[-1][1:]
    m = tmp_path / "big.map"
    m.write_text("\n".join(rows) + "\n")
    return m


@pytest.mark.parametrize("bigger", [False, True], ids=["30x30", "above-1600-cells"])
def test_plan_grid_on_the_c_kernels_needs_numpy_only(tmp_path, bigger):
    require_native()
    rep = tmp_path / "r.json"
    m = _bigger_map(tmp_path) if bigger else EXAMPLES / "paper-like-30.map"
    rc, mods = imported_by("plan-grid", str(m), "--report", str(rep))
    assert rc == 0 and "numpy" in mods
    assert not mods & set(HEAVY), mods & set(HEAVY)
    r = json.loads(rep.read_text())
    assert r["params"]["engine"] == "c" and r["coverage_rate"] == 1.0
    assert r["kernel_load_seconds"] < 0.5 and r["planning_seconds"] > 0.0


def test_plan_grid_on_a_small_map_without_the_c_kernels_needs_numpy_only(tmp_path):
    rep = tmp_path / "r.json"
    rc, mods = imported_by("plan-grid", str(EXAMPLES / "paper-like-30.map"), "--report", str(rep),
                           native=False)
    assert rc == 0 and "numpy" in mods
    assert not mods & set(HEAVY), mods & set(HEAVY)
    r = json.loads(rep.read_text())
    assert r["params"]["engine"] == "numpy" and r["kernel_load_seconds"] == 0.0


def test_plan_grid_on_a_bigger_map_without_the_c_kernels_loads_numba_apart_from_planning(tmp_path):
    rep = tmp_path / "r.json"
    rc, mods = imported_by("plan-grid", str(_bigger_map(tmp_path)), "--report", str(rep), native=False)
    assert rc == 0 and "numba" in mods
    r = json.loads(rep.read_text())
    assert r["params"]["engine"] == "numba" and r["coverage_rate"] == 1.0
    assert r["kernel_load_seconds"] > 0.0 and r["planning_seconds"] > 0.0


@pytest.mark.parametrize("user", [None, "3"])
def test_numpy_s_blas_gets_one_thread_unless_the_user_set_their_own(user):
    code = ("import json, os, sys\nfrom gbnn_mission.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\nprint(json.dumps(os.environ.get('OPENBLAS_NUM_THREADS')))")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if user is not None:
        env["OPENBLAS_NUM_THREADS"] = user
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True, env=env)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == (user or "1")


def test_a_command_imports_its_own_module_only():
    rc, mods = imported_by("show", "--help")
    assert rc == 0 and not mods & {"numba", "scipy", "mavsdk", "fastapi", "matplotlib"}


def _commands(parser):
    return next(a for a in parser._actions if a.dest == "command")


@pytest.mark.parametrize("name, module, help_", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_listed_help_is_the_command_s_own(name, module, help_):
    own = next(a.help for a in _commands(build_parser([name]))._choices_actions if a.dest == name)
    assert own == help_
    # --help (no command named) and an unknown name list every command, with these lines
    for argv in (["--help"], ["no-such-command"]):
        sub = _commands(build_parser(argv))
        assert set(sub.choices) == {c[0] for c in COMMANDS}
        assert next(a.help for a in sub._choices_actions if a.dest == name) == help_


def test_a_command_s_parser_holds_that_command_only():
    assert set(_commands(build_parser(["plan-grid", "x.map"])).choices) == {"plan-grid"}


def test_plan_needs_the_geo_stack_but_not_pymavlink(tmp_path):
    require_native()
    out = tmp_path / "h.waypoints"
    rc, mods = imported_by("plan", str(EXAMPLES / "harbour.survey.geojson"), "--cell-size", "8",
                           "--out", str(out), str(tmp_path / "h.plan"), str(tmp_path / "h.geojson"),
                           str(tmp_path / "h.kml"), "--report", str(tmp_path / "r.json"), "--quiet")
    assert rc == 0 and out.exists()
    assert {"numpy", "shapely", "pyproj"} <= mods
    # pymavlink's dialect: mission/mavcodes.py holds the numbers a plan writes
    assert not mods & {"pymavlink", "numba", "scipy", "mavsdk", "fastapi", "matplotlib", "tqdm"}
