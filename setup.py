"""Build of the compiled kernels (gbnn_mission/native/*.c -> gbnn_mission.native._gbnn); the rest
of the project is configured in pyproject.toml.

The extension is optional: without a C compiler the install goes on and the planner runs on numba
(gbnn_mission/native/__init__.py says why the library is missing). The library carries the digest
of the sources it was built from (gbnn_mission/native/digest.py). The flags keep IEEE arithmetic
as written (no fused multiply-add, no fast-math), so the kernels give the same bits as numba's.
"""

import importlib.util
from glob import glob

from setuptools import Extension, setup

# the sources' digest goes into the library, so that the loader can tell a stale build
_spec = importlib.util.spec_from_file_location("gbnn_digest", "gbnn_mission/native/digest.py")
_digest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_digest)
DIGEST = _digest.sources_digest("gbnn_mission/native") or "none"

setup(ext_modules=[Extension(
    "gbnn_mission.native._gbnn",
    sources=sorted(glob("gbnn_mission/native/*.c")),
    depends=sorted(glob("gbnn_mission/native/*.h")),
    libraries=["m", "pthread"],
    define_macros=[("GBNN_SOURCES", f'"{DIGEST}"')],
    extra_compile_args=["-O3", "-std=c11", "-ffp-contract=off", "-fno-fast-math", "-Wall"],
    optional=True,
)])
