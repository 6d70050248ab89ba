"""``make demo``: run the bundled example and print where the files are.

For now: plan the bundled grid map with GBNN, write its report and pictures. The survey ->
mission -> upload chain is added here as it lands.
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

from gbnn_mission.cli import main as cli_main


def example_path(name: str) -> Path:
    """Path of a bundled example file (gbnn_mission/examples/NAME)."""
    return Path(str(resources.files("gbnn_mission") / "examples" / name))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="run the bundled gbnn-mission example")
    ap.add_argument("--out", default="demo-output", help="folder for the demo's files")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grid_map = example_path("paper-like-30.map")
    rc = cli_main(["plan-grid", str(grid_map), "--report", str(out / "grid-report.json"),
                   "--png", str(out / "grid-path.png"), "--activity-png", str(out / "grid-activity.png")])
    if rc:
        return rc
    print("\nDemo files:")
    for f in sorted(out.iterdir()):
        print(f"  {f.resolve()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
