"""The faithful plan of a map file, made once per test run and shared by the test modules that
check it (test_gbnn checks its invariants, test_fast that the fast mode makes the same moves).

pytest-xdist runs those modules on different workers (``--dist loadscope``), so a cache inside
one process would still plan blobs-100 (4-5 s of numpy) twice: the plan is pickled to a folder of
this run's temporary base, which every worker of the run shares, under a file lock (the second
worker waits for the first's plan instead of making it again). A plan is used only if it was made
in this run by the same code from the same input: the file's name is the digest of the map's bytes,
the planner's arguments, every source file of the package and the numpy and Python versions, and
the folder is new with each run. The tests' assertions always run on the plan, whichever worker
made it.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import plan

PACKAGE = Path(__file__).resolve().parents[2] / "gbnn_mission"


def _code_digest() -> str:
    h = hashlib.sha256(f"{sys.version}\0numpy {np.__version__}\0".encode())
    for f in sorted(PACKAGE.rglob("*")):
        if f.suffix in (".py", ".c", ".h") and "__pycache__" not in f.parts:
            h.update(str(f.relative_to(PACKAGE)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _run_folder(tmp_path_factory) -> Path:
    """A folder of this run shared by its xdist workers: the parent of a worker's base (each
    worker's base is a child of the run's), or the base itself without xdist."""
    base = tmp_path_factory.getbasetemp()
    run = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    folder = run / "faithful-plans"
    folder.mkdir(exist_ok=True)
    return folder


class FaithfulPlans:
    """``get(path, sweep=...)``: ``plan(GridMap.from_file(path), mode="faithful", sweep=...)``,
    made once per run (see the module doc)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.code = _code_digest()

    def get(self, path: Path, *, sweep: str = "paper"):
        data = Path(path).read_bytes()
        key = hashlib.sha256(f"{self.code}\0{sweep}\0".encode() + data).hexdigest()[:32]
        out = self.folder / f"{key}.pickle"
        with open(self.folder / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)   # released when the file closes
            if out.exists():
                with open(out, "rb") as f:
                    return pickle.load(f)
            r = plan(GridMap.from_file(path), mode="faithful", sweep=sweep)
            tmp = out.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(r, protocol=pickle.HIGHEST_PROTOCOL))
            os.replace(tmp, out)
            return r


@pytest.fixture(scope="session")
def faithful_plans(tmp_path_factory) -> FaithfulPlans:
    return FaithfulPlans(_run_folder(tmp_path_factory))
