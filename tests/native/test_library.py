"""The C library's loader (gbnn_mission/native/__init__.py)."""

import os

import pytest

from gbnn_mission import native
from tests.native.conftest import require_native


def test_the_library_loads_with_the_expected_abi():
    require_native()
    lib = native.library()
    assert lib.gbnn_abi() == native.ABI and native.why_unavailable() is None


def test_a_source_newer_than_the_build_is_refused_with_how_to_rebuild(tmp_path, monkeypatch):
    require_native()
    built = native._locate()
    fake = tmp_path / built.name
    fake.write_bytes(built.read_bytes())
    src = tmp_path / "kernels.c"
    src.write_text("/* edited */\n")
    os.utime(fake, (1_000_000, 1_000_000))  # built long before the edit
    monkeypatch.setattr(native, "_HERE", tmp_path)
    monkeypatch.setattr(native, "_locate", lambda: fake)
    native.library.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="not using the C kernels"):
            assert native.library() is None
        why = native.why_unavailable()
        assert "older than kernels.c" in why and "make venv" in why
    finally:
        monkeypatch.undo()
        native.library.cache_clear()
    assert native.library() is not None


def test_a_missing_build_says_how_to_get_one(monkeypatch):
    monkeypatch.setattr(native, "_locate", lambda: None)
    native.library.cache_clear()
    try:
        assert native.library() is None
        assert "not built" in native.why_unavailable() and "C compiler" in native.why_unavailable()
    finally:
        monkeypatch.undo()
        native.library.cache_clear()
