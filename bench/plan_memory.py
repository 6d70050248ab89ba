"""Benchmark: a process's resident memory plan after plan, this tree beside the one before a fix.

    python bench/plan_memory.py [--plans N] [--base REV]

A long-lived process (``serve``, a notebook, a test session) plans again and again. Each side
plans the 2 km square at 2 m with 40 obstacles (bench/_common.py ``survey_files``) ``--plans``
times in one child process and prints its resident set (``/proc/self/statm``) after each plan,
once the plan is dropped, ``gc.collect()`` has run and ``malloc_trim(0)`` has handed free heap
back (so what is left is memory something still holds, not the allocator's reserve). The base
(default: the revision before the C kernels' pointer cache held its arrays weakly,
planner/ckernels.py ``_ptr``) runs in a git worktree with its own C kernels, built from its
sources. Each side's plans are one process's, the two processes one after the other: memory,
unlike time, does not move with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

CHILD = r"""
import ctypes, gc, json, sys, tempfile
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import _common as C
from gbnn_mission.geo.survey import Survey
from gbnn_mission.pipeline import plan_survey
trim = ctypes.CDLL("libc.so.6").malloc_trim
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 2 ** 20
out = []
with tempfile.TemporaryDirectory() as d:
    s, o = C.survey_files(Path(d), 2000.0, 40)
    survey = Survey.from_file(s, obstacles=[o])
    for _ in range(int(sys.argv[3])):
        plan = plan_survey(survey, cell_size=2.0)
        del plan
        gc.collect()
        trim(0)
        out.append(rss())
print(json.dumps(out))
"""


def base_revision() -> str:
    """The parent of the commit that made the pointer cache weak."""
    out = subprocess.run(["git", "-C", str(C.REPO), "log", "--format=%H", "--grep",
                          "pointer cache holds its arrays weakly"], capture_output=True, text=True, check=True)
    first = out.stdout.split()[-1]
    return subprocess.run(["git", "-C", str(C.REPO), "rev-parse", "--short", f"{first}~1"],
                          capture_output=True, text=True, check=True).stdout.strip()


def side(root: Path, plans: int) -> list[float]:
    out = subprocess.run([C.PY, "-c", CHILD, str(root), str(C.REPO / "bench"), str(plans)], cwd=root,
                         capture_output=True, text=True, timeout=1800,
                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    if out.returncode:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=6)
    ap.add_argument("--base", default=None, help="the revision to compare with (default: before the weak cache)")
    args = ap.parse_args(argv)
    base = args.base or base_revision()
    with tempfile.TemporaryDirectory() as d:
        wt = Path(d) / "base"
        subprocess.run(["git", "-C", str(C.REPO), "worktree", "add", "--detach", str(wt), base],
                       check=True, capture_output=True)
        try:
            C.build_kernels(wt)
            got = {f"before ({base})": side(wt, args.plans), "now": side(C.REPO, args.plans)}
        finally:
            subprocess.run(["git", "-C", str(C.REPO), "worktree", "remove", "--force", str(wt)], capture_output=True)
    print("Resident MB after each plan of the 2 km square at 2 m, one process a side (gc.collect, malloc_trim):")
    for k, v in got.items():
        print(f"  {k:20} " + " ".join(f"{x:6.0f}" for x in v) + f"   grew {v[-1] - v[0]:+.0f} MB over {len(v) - 1} plans")
    return 0


if __name__ == "__main__":
    sys.exit(main())
