"""Benchmark: the one service (issue 24) against the code before it, in the same run.

    python bench/against.py [--base REV] [--rounds N] [--repeat K] [--quick] [--by-cells]

Runs ``bench/replan_latency.py`` (obstacle posted -> new mission resumed, one vehicle) and
``bench/fleet_serve.py`` (a fleet's re-division after a dropout) of the base revision (default:
the parent of the commit that removed gbnn_mission/service/fleet.py, the two services before they
were one; checked out in a git worktree, each tree's own scripts) and of this tree, in alternate
child processes, ``--rounds`` times each (``--repeat`` runs inside each, their median), both
warmed the same way by the scripts themselves (each plans and starts its survey before it times
anything). Prints each figure's median over the rounds on both sides and their ratio (now /
before; the issue's target: no worse, <= 1 within the noise the rounds show). ``--quick``: the
harbour and the box only (no 2 km square, no bundled harbour fleet). ``--by-cells``: this tree's
replans by the cells not yet covered, as the code before replanned (``replan_latency.py
--by-cells``), instead of by the water not yet swept (a longer mission after an obstacle).
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import build_kernels  # noqa: E402
#: (script, its arguments, the figures of a table row in order, the first column's width)
SCRIPTS = {
    "replan_latency.py": (["cells", "start", "POSHOLD", "planning", "stopped", "upload+verify", "resumed",
                           "planner", "items"], 34),
    "fleet_serve.py": (["cells", "start", "detect", "held", "planned", "verified"], 30),
}
#: the figures compared (lower is better)
COMPARED = {"replan_latency.py": ("POSHOLD", "planning", "stopped", "upload+verify", "resumed"),
            "fleet_serve.py": ("detect", "held", "planned", "verified")}
NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def base_revision() -> str:
    out = subprocess.run(["git", "-C", str(REPO), "log", "--diff-filter=D", "--format=%H", "-1", "--",
                          "gbnn_mission/service/fleet.py"], capture_output=True, text=True, check=True)
    return out.stdout.strip() + "^"


def parse(script: str, text: str) -> dict[str, dict[str, float]]:
    """{case: {figure: value}} from a script's table rows."""
    names, width = SCRIPTS[script]
    rows = {}
    for line in text.splitlines():
        case, rest = line[:width].strip(), line[width:]
        nums = NUMBER.findall(rest)
        if case and not case.startswith(("survey", "re-division", "replan", "fleet")) and len(nums) >= len(names):
            rows[case] = dict(zip(names, (float(n) for n in nums)))
    return rows


def run(root: Path, script: str, args: list[str]) -> dict:
    out = subprocess.run([sys.executable, str(root / "bench" / script), *args], cwd=root, capture_output=True,
                         text=True, timeout=3600, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    got = parse(script, out.stdout)
    if not got:
        raise RuntimeError(f"{root.name}: {script} printed no table (exit {out.returncode}): "
                           f"{(out.stderr or out.stdout)[-1500:]}")
    return got


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None, help="the revision to compare with (default: before the merge)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--by-cells", action="store_true", help="this tree's replans by cells, as before")
    args = ap.parse_args(argv)
    base = args.base or base_revision()
    extra = ["--repeat", str(args.repeat)] + (["--quick"] if args.quick else [])
    with tempfile.TemporaryDirectory() as d:
        wt = Path(d) / "base"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(wt), base],
                       check=True, capture_output=True)
        try:
            build_kernels(wt)   # its own compiled kernels, from its own sources
            sides = {"before": wt, "now": REPO}
            got = {(s, k): [] for s in SCRIPTS for k in sides}
            for k in range(args.rounds):
                for script in SCRIPTS:
                    for side, root in sides.items():
                        by_cells = args.by_cells and side == "now" and script == "replan_latency.py"
                        mine = ["--by-cells"] if by_cells else []
                        got[script, side].append(run(root, script, extra + mine))
                report(got, base, k + 1, args.repeat, args.by_cells)  # after every round: a long run keeps what it got
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(wt)], capture_output=True)
    return 0


def report(got: dict, base: str, rounds: int, repeat: int, by_cells: bool = False) -> None:
    print(f"the one service{' (replans by cells)' if by_cells else ''} against {base} (before), {rounds} "
          f"round(s) alternating, each the median of "
          f"{repeat} runs; seconds, median over the rounds; ratio now / before (target <= 1)")
    print(f"{'script':18} {'case':34} {'figure':14} {'before':>8} {'now':>8} {'ratio':>6}")
    for script in SCRIPTS:
        for case in got[script, "now"][0]:
            for fig in COMPARED[script]:
                b = statistics.median(r[case][fig] for r in got[script, "before"] if case in r)
                n = statistics.median(r[case][fig] for r in got[script, "now"] if case in r)
                print(f"{script:18} {case:34} {fig:14} {b:8.3f} {n:8.3f} {n / b if b else float('nan'):6.2f}",
                      flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
