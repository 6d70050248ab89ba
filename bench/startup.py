"""Benchmark: whole-process start-up of the commands a user runs (docs/cli.md, Start-up figures).

    python bench/startup.py [--repeat N] [--json] [--baseline REV]

Each figure is the median wall time of N (default 5) fresh processes (one of each command in
turn, N times) of the installed
``gbnn-mission`` script, interpreter start and every import included, output to /dev/null, the
files it writes into a temporary directory. Beside them: ``python -c "import numpy"``, the floor
every planning command stands on (the issue's "python + numpy import is about 0.19 s"), and the
CPU time (user + sys) of each median, which a busy machine inflates less than the wall time.
``--help`` and ``plan-grid`` are timed in the same run on the package as it was at ``--baseline``
(default: bench/scale.py's BASELINE, before issue 13; ``none`` skips it), run as
``python -m gbnn_mission.cli`` from a ``git archive`` of it (one untimed run first: numba
compiles its kernels into the temporary directory). Rows are (figure, value, target), as
bench/run_all.py prints them.

The package (and the baseline's) is byte-compiled first, as ``pip install`` leaves an install:
with ``PYTHONDONTWRITEBYTECODE=1`` set (as on the shared machines) a module edited since its last
``.pyc`` is compiled from source in every process, 0.1 s more for ``plan-grid`` (measured: the
figure ``--no-compile`` gives).
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scale import BASELINE, baseline_source  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "gbnn_mission" / "examples"
CLI = str(Path(sys.executable).parent / "gbnn-mission")


def timed(cmd: list[str], repeat: int, cwd: Path, env: dict | None = None) -> tuple[float, float]:
    """Median (wall, cpu) seconds of ``repeat`` runs of ``cmd``; raises if one fails."""
    walls, cpus = [], []
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       timeout=600, env=env)
        walls.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def timed_together(cmds: list[list[str]], repeat: int, cwd: Path, envs: list) -> list[tuple[float, float]]:
    """:func:`timed` of each of ``cmds``, their runs taken in turn (one of each, ``repeat`` times),
    so that a change in the machine's load falls on all of them alike."""
    runs: list[list[tuple[float, float]]] = [[] for _ in cmds]
    for _ in range(repeat):
        for i, cmd in enumerate(cmds):
            runs[i].append(timed(cmd, 1, cwd, envs[i]))
    return [(statistics.median(w for w, _ in r), statistics.median(c for _, c in r)) for r in runs]


def byte_compile(package: Path) -> None:
    """Write the ``.pyc`` of every module of ``package`` that lacks a current one (what ``pip
    install`` does; the interpreter of a timed run then only reads them)."""
    compileall.compile_dir(str(package), quiet=1)


def figures(repeat: int, baseline: str | None = BASELINE, *, compile_first: bool = True) -> list[tuple[str, str, str]]:
    """(figure, value, target) rows."""
    if compile_first:
        byte_compile(REPO / "gbnn_mission")
    one_blas = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    cases = [
        ("python -c 'import numpy' (the floor)", [sys.executable, "-c", "import numpy"], "about 0.19 s"),
        ("  the same, one BLAS thread (as the CLI sets)", [sys.executable, "-c", "import numpy"], ""),
        ("gbnn-mission --help", [CLI, "--help"], "<= 0.25 s"),
        ("gbnn-mission plan-grid paper-like-30.map", [CLI, "plan-grid", str(EXAMPLES / "paper-like-30.map")],
         "<= 0.40 s"),
        ("gbnn-mission plan harbour, 5 m cells", [
            CLI, "plan", str(EXAMPLES / "harbour.survey.geojson"), "--obstacles",
            str(EXAMPLES / "harbour.obstacles.geojson"), "--cell-size", "5", "--depth", "3",
            "--out", "harbour.waypoints", "harbour.plan"], "no target (issue 13 sets none)"),
    ]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        envs = [one_blas if "one BLAS" in name else None for name, _, _ in cases]
        for (name, _, target), (wall, cpu) in zip(cases, timed_together([c[1] for c in cases], repeat,
                                                                        Path(d), envs)):
            rows.append((f"start-up: {name}", f"{wall:.3f} s (cpu {cpu:.3f} s)", target))
        if baseline:
            src = baseline_source(baseline, Path(d) / "baseline")
            if compile_first:
                byte_compile(src / "gbnn_mission")
            env = {**os.environ, "PYTHONPATH": str(src)}
            cli = [sys.executable, "-m", "gbnn_mission.cli"]
            grid = [*cli, "plan-grid", str(EXAMPLES / "paper-like-30.map")]
            subprocess.run(grid, check=True, cwd=src, env=env, capture_output=True, timeout=1200)
            for name, cmd in (("--help", [*cli, "--help"]), ("plan-grid paper-like-30.map", grid)):
                wall, cpu = timed(cmd, repeat, src, env)
                rows.append((f"  {name} at {baseline} (before), same run", f"{wall:.3f} s (cpu {cpu:.3f} s)", ""))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per figure (median; default 5)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--baseline", default=BASELINE, metavar="REV",
                    help=f"revision to time --help and plan-grid beside (default {BASELINE}; none: skip)")
    ap.add_argument("--no-compile", action="store_true",
                    help="do not byte-compile the package first (time it as the .pyc files are)")
    args = ap.parse_args(argv)
    rows = figures(args.repeat, None if args.baseline == "none" else args.baseline,
                   compile_first=not args.no_compile)
    if args.json:
        print(json.dumps(rows))
    else:
        for name, value, target in rows:
            print(f"{name:52} {value:34} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
