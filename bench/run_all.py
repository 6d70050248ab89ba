"""Every benchmark figure in one table: the row scripts, then the other bench scripts present.

    python bench/run_all.py [--quick]

A row script prints, with ``--json``, a JSON list of ``[figure, value, target]`` rows as its last
line; :data:`ROWS` lists them (bench/scale.py: docs/fast-mode.md; bench/startup.py: docs/cli.md;
bench/plan_survey.py --bathymetry: docs/charts.md; bench/link_loss.py: docs/service.md), and
their rows are printed as one table, each figure beside its target, so that a regression shows.
bench/plan_grid.py (fast mode), bench/grid_paths.py, bench/survey_paths.py,
bench/compare_bnn.py, bench/upload.py, bench/replan_latency.py, bench/swath.py (docs/swath.md) and
bench/plan_memory.py are run when present and their
output is appended under their names; a missing or failing script is reported and skipped.
``--quick`` is passed to bench/scale.py, bench/survey_paths.py and bench/swath.py (smaller maps, no 2 km survey).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: Scripts that print ``[figure, value, target]`` rows (``--json``), with their arguments.
ROWS = (("scale.py", ["--json"]), ("startup.py", ["--json"]), ("plan_survey.py", ["--json"]),
        ("plan_survey.py", ["--json", "--bathymetry", "--sides", "2000"]), ("link_loss.py", ["--json"]))
OTHERS = (("plan_grid.py", ["--mode", "fast", "--repeat", "3"]), ("grid_paths.py", []), ("survey_paths.py", []),
          ("compare_bnn.py", []), ("upload.py", []), ("replan_latency.py", []), ("swath.py", []),
          ("plan_memory.py", []))
#: extra arguments under --quick
QUICK = {"survey_paths.py": ["--quick"], "swath.py": ["--quick"], "scale.py": ["--quick"], "plan_survey.py": ["--quick"],
         "link_loss.py": ["--repeat", "1", "--races", "5"]}


def run(script: str, args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(HERE / script), *args], capture_output=True, text=True,
                          cwd=HERE.parent, timeout=1800)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small maps (bench/scale.py --quick)")
    args = ap.parse_args(argv)
    failed = 0
    print(f"{'figure':52} {'value':34} target")
    for script, extra in ROWS:
        if not (HERE / script).exists():
            print(f"[{script}: not present, skipped]")
            continue
        out = run(script, extra + (QUICK.get(script, []) if args.quick else []))
        if out.returncode:
            print(f"[{script} failed (exit {out.returncode}): {out.stderr.strip()[-800:]}]")
            failed += 1
            continue
        for name, value, target in json.loads(out.stdout.strip().splitlines()[-1]):
            print(f"{name:52} {value:34} {target}")
    for script, extra in OTHERS:
        if not (HERE / script).exists():
            print(f"\n[{script}: not present, skipped]")
            continue
        res = run(script, extra + (QUICK.get(script, []) if args.quick else []))
        status = "" if res.returncode == 0 else f" (exit {res.returncode})"
        print(f"\n[{script}{status}]\n{res.stdout.rstrip() or res.stderr.strip()[-800:]}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
