"""``gbnn-mission mission-status --connect URL``: what the vehicle is doing."""

from __future__ import annotations

import argparse

from gbnn_mission.cli.upload import add_link_arguments, link_options
from gbnn_mission.errors import TransportError
from gbnn_mission.transport import connect

STATES = {0: "unknown", 1: "no mission", 2: "not started", 3: "active", 4: "paused", 5: "complete"}


def register(sub) -> None:
    p = sub.add_parser("mission-status", help="print the vehicle's mode, position and mission progress",
                       description="Print the vehicle's mode, arming, position and mission progress.")
    add_link_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with connect(args.connect, args.transport, **link_options(args)) as link:
        try:
            st = link.wait_status(lambda s: s.mission_state is not None and s.lat is not None and s.mode is not None,
                                  args.timeout)
        except TransportError:
            st = link.status()
    pos = f"{st.lat:.7f}, {st.lon:.7f}, z {st.z:.2f} m" if st.lat is not None else "position unknown"
    print(f"{'armed' if st.armed else 'disarmed'}, mode {st.mode_name}, {pos}; mission "
          f"{STATES.get(st.mission_state, st.mission_state)}, item {st.mission_seq} of {st.mission_total}")
    return 0
