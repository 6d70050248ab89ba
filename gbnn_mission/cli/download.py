"""``gbnn-mission download --connect URL --out FILE``: save the vehicle's mission."""

from __future__ import annotations

import argparse
from pathlib import Path

from gbnn_mission.cli.upload import add_link_arguments, link_options, print_events
from gbnn_mission.errors import ExportError
from gbnn_mission.transport import connect


def register(sub) -> None:
    p = sub.add_parser("download", help="download the vehicle's mission to a .waypoints or .plan file",
                       description="Download the mission stored on the vehicle (item 0 is its home).")
    add_link_arguments(p)
    p.add_argument("--out", required=True, metavar="FILE", help="output file (.waypoints or .plan)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gbnn_mission.export import files, qgc_plan, waypoints

    out = Path(args.out)
    render = {".waypoints": waypoints.render_waypoints, ".plan": qgc_plan.render_plan}.get(out.suffix.lower())
    if render is None:
        raise ExportError(f"--out {out}: use a .waypoints or .plan file name")
    with connect(args.connect, args.transport, **link_options(args)) as link:
        print_events(link)
        mission = link.download()
    files.write_all({out: render(mission)})
    print(f"{out}: {len(mission)} items (home + {len(mission) - 1}) from the vehicle")
    return 0
