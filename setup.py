"""Build of the compiled kernels (gbnn_mission/native/*.c -> gbnn_mission.native._gbnn); the rest
of the project is configured in pyproject.toml.

The extension is optional: without a C compiler the install goes on and the planner runs on numba
(gbnn_mission/native/__init__.py says why the library is missing). The flags keep IEEE arithmetic
as written (no fused multiply-add, no fast-math), so the kernels give the same bits as numba's.
"""

from glob import glob

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "gbnn_mission.native._gbnn",
    sources=sorted(glob("gbnn_mission/native/*.c")),
    depends=sorted(glob("gbnn_mission/native/*.h")),
    libraries=["m", "pthread"],
    extra_compile_args=["-O3", "-std=c11", "-ffp-contract=off", "-fno-fast-math", "-Wall"],
    optional=True,
)])
