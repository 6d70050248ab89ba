"""The planner's cell paths, pinned: on every grid map and survey the tests and benches plan, the
fast mode (the C engine where it is built, else numba: the same moves) gives the path, move kinds,
overlaps and deadlock records whose digests tests/planner/data/path_digests.json holds. A speed-up
of the planner must leave every one of them as it is (docs/fast-mode.md); a change that means to
move a path rewrites the file (``python -m tests.planner.test_path_digests --write``) and says why.

The cases: the shared and bundled grid maps in both sweeps; bench/scale.py's generated maps
(300 x 300, and 1000 x 1000 with 300 obstacles); a replan's start (a covered half and a heading);
the surveys of bench/swath.py at their cell sizes and the 2 km square at 2 m of bench/swath.py's
planning time (the pipeline's planner call, from the pipeline's start cell).
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner import plan
from tests.conftest import SHARED, bundled_grid_maps, shared_grid_maps

GOLDEN = Path(__file__).resolve().parent / "data" / "path_digests.json"
BENCH = Path(__file__).resolve().parents[2] / "bench"


def plan_digest(r) -> str:
    """16 hex digits of sha256 over the path, move kinds, overlaps and deadlock records."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(r.path, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(r.move_kind_codes, dtype=np.uint8).tobytes())
    h.update(np.ascontiguousarray(r.move_overlaps, dtype=np.uint8).tobytes())
    for d in r.deadlocks:
        h.update(repr((tuple(d.cell), d.step, d.kind, d.steps, d.overlap_steps, d.turns)).encode())
    return h.hexdigest()[:16]


def random_grid(n: int, obstacles: int, seed: int = 1) -> GridMap:
    """bench/scale.py's map: n x n with ``obstacles`` random rectangles of 2..24 cells a side."""
    return _bench_modules()[2].random_grid(n, obstacles, seed)


def _survey_grid(survey_file, obstacles, clearance, cell):
    from gbnn_mission.geo.gridding import grid_survey
    from gbnn_mission.geo.survey import Survey
    survey = Survey.from_file(survey_file, obstacles=obstacles, clearance=clearance)
    return grid_survey(survey, cell_size=cell)


def _survey_plan(grid):
    """The pipeline's planner call from plan_survey's default start (the first cell in lane order)."""
    from gbnn_mission.pipeline import run_planner
    xs, ys = np.nonzero(grid.navigable.T)
    return run_planner(GridMap(grid.navigable, name=grid.survey.name), (int(xs[0]), int(ys[0])))


def _bench_modules():
    sys.path.insert(0, str(BENCH))
    try:
        import _common
        import scale
        import swath
    finally:
        sys.path.remove(str(BENCH))
    return _common, swath, scale


def survey_cases(tmp: Path) -> dict:
    """name -> a function planning it: bench/swath.py's surveys (those present; their files
    written under ``tmp``) and the 2 km square of its planning time."""
    common, swath, _ = _bench_modules()
    out = {}
    for name, sfile, ofiles, clear, cell in swath.cases(tmp):
        out[f"survey {name}"] = lambda s=sfile, o=ofiles, c=clear, z=cell: _survey_plan(_survey_grid(s, o, c, z))

    def square():
        s, o = common.survey_files(tmp, 2000.0, 40)
        return _survey_plan(_survey_grid(s, [o], 0.0, 2.0))
    out["survey 2 km square at 2 m"] = square
    return out


def grid_cases() -> dict:
    out = {}
    for path in shared_grid_maps() + bundled_grid_maps():
        where = "shared" if path.is_relative_to(SHARED) else "examples"
        for sweep in ("paper", "lanes"):
            out[f"{where}/{path.name} {sweep}"] = lambda p=path, s=sweep: plan(GridMap.from_file(p), sweep=s)
    for sweep in ("paper", "lanes"):
        out[f"random-300 {sweep}"] = lambda s=sweep: plan(random_grid(300, 60, seed=3), sweep=s)

    def replan():
        g = random_grid(300, 60, seed=3)
        covered = np.zeros((300, 300), dtype=bool)
        covered[:, :140] = True
        return plan(g, start=(150, 150), covered=covered & g.free, heading=(0, -1), sweep="lanes")
    out["random-300 replan lanes"] = replan
    out["random-1000 paper"] = lambda: plan(random_grid(1000, 300))
    return out


def all_cases(tmp: Path) -> dict:
    return {**grid_cases(), **survey_cases(tmp)}


def case_names() -> list[str]:
    with tempfile.TemporaryDirectory() as d:
        return list(all_cases(Path(d)))


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())


def pinned(r) -> dict:
    return {"digest": plan_digest(r), "steps": int(r.total_steps), "deadlocks": len(r.deadlocks)}


@pytest.mark.parametrize("name", case_names())
def test_the_plan_is_the_pinned_one(name, tmp_path):
    golden = _golden()
    assert name in golden, f"no pinned digest for {name!r}: write them (module doc)"
    got = pinned(all_cases(tmp_path)[name]())
    assert got == golden[name], f"{name}: the planner's path moved ({got} != {golden[name]})"


def test_every_pinned_case_is_planned():
    # a case dropped from the lists above would no longer be checked (those of ../shared only
    # where it is present)
    missing = set(_golden()) - set(case_names())
    if not SHARED.is_dir():
        missing = {m for m in missing if not m.startswith("shared/") and "lake-bay" not in m}
    assert not missing, missing


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python -m tests.planner.test_path_digests --write")
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for name, fn in all_cases(Path(d)).items():
            r = fn()
            out[name] = pinned(r)
            print(name, out[name], r.params.get("engine"), file=sys.stderr)
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(out, indent=1) + "\n")
