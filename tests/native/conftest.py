"""The C library (gbnn_mission/native) in tests: where a C compiler exists it must have been built."""

import shutil

import pytest


def require_native():
    """Skip when the C library is missing and there is no C compiler (a user's machine without
    one: the planner runs on numba there); fail when a compiler exists but the library did not
    load (a stale or broken build would otherwise skip every C test silently)."""
    from gbnn_mission.native import library, why_unavailable
    if library() is not None:
        return
    if shutil.which("cc") or shutil.which("gcc"):
        pytest.fail(f"a C compiler is installed but the C kernels did not load: {why_unavailable()}")
    pytest.skip(f"no C compiler and no C kernels: {why_unavailable()}")
