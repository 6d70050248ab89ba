"""The compiled kernels in C (gbnn_mission/native/*.c), built at install time into the shared
library ``gbnn_mission.native._gbnn`` (setup.py) and called through ctypes.

Why C beside numba: a process that plans pays numba's import and the loading of its cached
kernels, about 1.3 s, before the first move (docs/cli.md, Start-up); this library loads in
about a millisecond and runs the same arithmetic in the same order (no fused multiply-add, no
fast-math: the same bits, tested against the numba kernels on every map). The library carries the
digest of its sources (native/digest.py); one built from other sources than those beside it is
refused (the file times are not used: a wheel's install gives them any order). The build is optional:
without a C compiler the planner runs on numba, and :func:`why_unavailable` says why.

>>> lib = library()
>>> lib is None or lib.gbnn_abi() == ABI
True
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
import warnings
from pathlib import Path

from gbnn_mission.native.digest import sources_digest

#: The signature version the Python side expects (gbnn.h GBNN_ABI).
ABI = 5

_HERE = Path(__file__).resolve().parent
_why: list[str] = []


def _locate() -> Path | None:
    spec = importlib.util.find_spec("gbnn_mission.native._gbnn")
    return Path(spec.origin) if spec is not None and spec.origin else None


@functools.lru_cache(maxsize=1)
def library() -> ctypes.CDLL | None:
    """The loaded library, or None (then :func:`why_unavailable` says why). The environment
    variable GBNN_MISSION_NATIVE=0 turns it off (the planner then runs on numba or numpy)."""
    if os.environ.get("GBNN_MISSION_NATIVE", "").strip() == "0":
        _why.append("the C kernels are turned off by GBNN_MISSION_NATIVE=0")
        return None
    path = _locate()
    if path is None:
        _why.append("the C kernels were not built (no C compiler at install time?): "
                    "install a C compiler and run `make venv` (or `pip install -e .`)")
        return None
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        _why.append(f"the C kernels ({path}) could not be loaded: {exc}")
        return None
    want = sources_digest(_HERE)  # None: no sources beside it (nothing to compare)
    try:
        lib.gbnn_sources.restype = ctypes.c_char_p
        built = lib.gbnn_sources().decode()
    except AttributeError:
        built = "unknown"
    if want is not None and built != want:
        _why.append(f"the built C kernels ({path.name}) were built from other sources than those "
                    f"in {_HERE} (digest {built}, the sources' {want}): rebuild them with "
                    "`make venv` (or `python setup.py build_ext --inplace`)")
        # a source tree edited or pulled since the build: say so once, the planner goes on slower
        warnings.warn(f"gbnn-mission: not using the C kernels: {_why[-1]}", RuntimeWarning, stacklevel=2)
        return None
    lib.gbnn_abi.restype = ctypes.c_longlong
    if lib.gbnn_abi() != ABI:
        _why.append(f"the C kernels ({path.name}) were built from other sources (ABI "
                    f"{lib.gbnn_abi()}, expected {ABI}): rebuild them with `make venv`")
        return None
    return lib


def why_unavailable() -> str | None:
    """Why :func:`library` is None (None when it loads)."""
    if library() is not None:
        return None
    return _why[-1] if _why else "the C kernels are not loaded"
