"""The C library's loader (gbnn_mission/native/__init__.py)."""

import pytest

from gbnn_mission import native
from gbnn_mission.native.digest import sources_digest
from tests.native.conftest import require_native


def test_the_library_loads_with_the_expected_abi():
    require_native()
    lib = native.library()
    assert lib.gbnn_abi() == native.ABI and native.why_unavailable() is None


def test_a_library_built_from_other_sources_is_refused_with_how_to_rebuild(tmp_path, monkeypatch):
    require_native()
    for src in native._HERE.glob("*.[ch]"):
        (tmp_path / src.name).write_bytes(src.read_bytes())
    assert sources_digest(tmp_path) == native.library().gbnn_sources().decode()  # the same sources
    kernels = tmp_path / "kernels.c"
    kernels.write_text(kernels.read_text() + "/* edited */\n")
    monkeypatch.setattr(native, "_HERE", tmp_path)
    native.library.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="not using the C kernels"):
            assert native.library() is None
        why = native.why_unavailable()
        assert "built from other sources" in why and "make venv" in why
    finally:
        monkeypatch.undo()
        native.library.cache_clear()
    assert native.library() is not None


def test_an_install_without_sources_is_not_checked_against_them(tmp_path, monkeypatch):
    # an installed wheel may ship no sources; then the digest has nothing to compare with, and file
    # times are never used (pip gives them the order of the wheel's entries)
    require_native()
    assert sources_digest(tmp_path) is None
    monkeypatch.setattr(native, "_HERE", tmp_path)
    native.library.cache_clear()
    try:
        assert native.library() is not None
    finally:
        monkeypatch.undo()
        native.library.cache_clear()


def test_a_missing_build_says_how_to_get_one(monkeypatch):
    monkeypatch.setattr(native, "_locate", lambda: None)
    native.library.cache_clear()
    try:
        assert native.library() is None
        assert "not built" in native.why_unavailable() and "C compiler" in native.why_unavailable()
    finally:
        monkeypatch.undo()
        native.library.cache_clear()
