"""Every benchmark figure in one table: bench/scale.py, then the other bench scripts present.

    python bench/run_all.py [--quick]

bench/scale.py's rows (the README, section Scale) are printed as one table; bench/plan_grid.py (fast mode),
bench/grid_paths.py, bench/survey_paths.py, bench/compare_bnn.py, bench/upload.py and bench/replan_latency.py are
run when present and their output is appended under their names; a missing or failing script is reported and
skipped. ``--quick`` is passed to bench/survey_paths.py too (it skips the 2 km survey).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OTHERS = (("plan_grid.py", ["--mode", "fast", "--repeat", "3"]), ("grid_paths.py", []), ("survey_paths.py", []),
          ("compare_bnn.py", []), ("upload.py", []), ("replan_latency.py", []))
#: extra arguments under --quick
QUICK = {"survey_paths.py": ["--quick"]}


def run(script: str, args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(HERE / script), *args], capture_output=True, text=True,
                          cwd=HERE.parent, timeout=1800)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small maps (bench/scale.py --quick)")
    args = ap.parse_args(argv)
    out = run("scale.py", ["--json"] + (["--quick"] if args.quick else []))
    if out.returncode:
        print(f"bench/scale.py failed:\n{out.stderr}", file=sys.stderr)
        return 1
    print(f"{'figure':52} {'value':34} target")
    for name, value, target in json.loads(out.stdout.strip().splitlines()[-1]):
        print(f"{name:52} {value:34} {target}")
    for script, extra in OTHERS:
        if not (HERE / script).exists():
            print(f"\n[{script}: not present, skipped]")
            continue
        res = run(script, extra + (QUICK.get(script, []) if args.quick else []))
        status = "" if res.returncode == 0 else f" (exit {res.returncode})"
        print(f"\n[{script}{status}]\n{res.stdout.rstrip() or res.stderr.strip()[-800:]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
