import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import MapError
from gbnn_mission.grid.gridmap import GridMap
from tests.conftest import bundled_grid_maps, shared_grid_maps


def test_rows_top_first_and_y_up():
    g = GridMap.from_text("; comment\n#..\n.S.\n..#\n")
    assert (g.width, g.height) == (3, 3)
    assert g.start == (1, 1)
    assert not g.free[2, 0]  # first row is the top: (0, 2) is the obstacle
    assert not g.free[0, 2]  # last row is the bottom: (2, 0)
    assert g.free.sum() == 7


def test_round_trip_text():
    text = "S..#\n.##.\n....\n"
    assert GridMap.from_text(text).to_text() == text


@pytest.mark.parametrize("text, words", [
    ("", "no map rows"),
    ("S..\n..", "same width"),
    ("S.x\n...", "unexpected character 'x'"),
    ("S.S\n...", "2 start cells"),
    ("; only\n; comments\n", "no map rows"),
])
def test_bad_maps_say_what_is_wrong(text, words):
    with pytest.raises(MapError, match=words):
        GridMap.from_text(text, name="m.map")


def test_start_checks():
    g = GridMap.from_text("..#\n...")
    with pytest.raises(MapError, match="on an obstacle"):
        g.with_start((2, 1))
    with pytest.raises(MapError, match="outside"):
        g.with_start((5, 0))
    assert g.with_start((0, 0)).start == (0, 0)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(MapError, match="no such map file"):
        GridMap.from_file(tmp_path / "nope.map")
    f = tmp_path / "bin.map"
    f.write_bytes(b"S.\xff\n..")
    with pytest.raises(MapError, match="not a text map"):
        GridMap.from_file(f)


def test_grid_is_immutable():
    g = GridMap.from_text("S.\n..")
    with pytest.raises(ValueError):
        g.free[0, 0] = False


@pytest.mark.parametrize("path", shared_grid_maps() + bundled_grid_maps(), ids=lambda p: p.name)
def test_scenario_maps_load(path):
    g = GridMap.from_file(path)
    assert g.start is not None and g.free[g.start[1], g.start[0]]


@settings(max_examples=60, deadline=None)
@given(st.text(alphabet=".#S;\nx \t", max_size=80))
def test_reader_fuzz_never_crashes_otherwise(text):
    try:
        g = GridMap.from_text(text)
    except MapError:
        return
    assert g.free.ndim == 2 and g.free.dtype == np.bool_
