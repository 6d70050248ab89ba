"""Shared fixtures; prints the versions of the native libraries at the top of the run."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared" / "scenarios"
EXAMPLES = REPO / "gbnn_mission" / "examples"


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
