"""Shared fixtures; prints the versions of the native libraries at the top of the run."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# The run keeps its bytecode caches even where PYTHONDONTWRITEBYTECODE is set (these machines set
# it): without them each pytest-xdist worker rewrote the asserts of every test module again at
# every run (4.5 of its 7 s of collection) and every command a test starts compiled the package
# again. The caches are __pycache__ folders beside the sources (git ignores them); the tests and
# the code they run are the same either way.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared" / "scenarios"
EXAMPLES = REPO / "gbnn_mission" / "examples"


#: The longest test modules (wall seconds per module in a two-worker run, 00:10 UTC), longest
#: first: they run first, whole (their module fixtures stay shared), so that pytest-xdist hands
#: each free worker the longest module left and fills the end of the run with the short ones
#: (longest-first scheduling), instead of ending on a long module while the other worker idles.
#: The order only.
LONG_FIRST = (
    "service/test_handover_race.py", "service/test_obstacle_flood.py", "service/test_link_loss.py",
    "service/test_fleet_serve.py", "service/test_runner.py", "planner/test_fast.py",
    "transport/test_transport.py", "service/test_fleet_separation.py", "planner/test_bnn.py",
    "service/test_live_page.py", "geo/test_gridding_blocks.py", "service/test_restart.py",
    "report/test_webmap.py", "service/test_replan_fast.py", "sitl/test_mock_vehicle.py",
    "planner/test_bounds.py", "report/test_tiles.py", "report/test_fleet_html.py",
    "service/test_done.py", "export/test_jsontext.py", "transport/test_cli.py",
    "export/test_files.py", "sitl/test_mock_vs_sitl.py", "planner/test_ckernels.py",
    "cli/test_startup.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {f"tests/{m}": k for k, m in enumerate(LONG_FIRST)}
    items.sort(key=lambda it: rank.get(it.nodeid.split("::", 1)[0], len(rank)))  # stable


def pytest_report_header(config):
    import numpy
    import pyproj
    import shapely
    lines = [f"numpy {numpy.__version__}, shapely {shapely.__version__} (GEOS {shapely.geos_version_string}), "
             f"pyproj {pyproj.__version__} (PROJ {pyproj.proj_version_str})"]
    try:
        from importlib.metadata import version
        lines.append(f"pymavlink {version('pymavlink')}, mavsdk {version('mavsdk')}")
    except Exception as err:  # a missing package is reported, not fatal to the header
        lines.append(f"mavlink packages: {err}")
    return lines


@pytest.fixture(scope="session")
def shared_scenarios() -> Path:
    """../shared/scenarios, or skip when this checkout has none beside it."""
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is missing (the shared scenarios sit beside the repo in CI)")
    return SHARED


def shared_grid_maps() -> list[Path]:
    """The shared grid maps, or [] when ../shared is missing (parametrised tests then skip)."""
    d = SHARED / "grid"
    return sorted(d.glob("*.map")) if d.is_dir() else []


def bundled_grid_maps() -> list[Path]:
    return sorted(EXAMPLES.glob("*.map"))
