"""``gbnn-mission upload FILE --connect URL``: upload a .waypoints/.plan mission, verified.

``--acceptance-radius M`` sets the vehicle's WPNAV_RADIUS (ArduSub's one acceptance radius for
every waypoint: a waypoint's own param2 is not stored) and reads it back, before the upload.
"""

from __future__ import annotations

import argparse
import sys
import time

from gbnn_mission.errors import TransportError
from gbnn_mission.transport import TRANSPORTS, ArduSubMode, connect, handoff
from gbnn_mission.transport.base import GCS_COMPID, GCS_SYSID
from gbnn_mission.transport.params import RADIUS_RANGE_CM, check_acceptance_radius, set_acceptance_radius
from gbnn_mission.transport.rangefinder import check_rangefinder, terrain_altitudes
from gbnn_mission.transport.start import SETTLE_S, confirm_start


def add_link_arguments(p) -> None:
    p.add_argument("--connect", required=True, metavar="URL",
                   help="tcpout://HOST:5760, udpin://0.0.0.0:14550, udpout://HOST:PORT or serial:///dev/ttyACM0:115200")
    p.add_argument("--transport", choices=TRANSPORTS, default="mavsdk", help="default: mavsdk")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the vehicle (default 10)")
    p.add_argument("--heartbeat-hz", type=float, default=2.0,
                   help="GCS heartbeat rate (default 2); on a SITL at speed-up N keep it above N/5")
    p.add_argument("--system-id", type=int, default=GCS_SYSID, metavar="ID",
                   help=f"the MAVLink sysid to speak as (default {GCS_SYSID}: ArduSub's SYSID_MYGCS, the only "
                        f"ground station its GCS failsafe counts)")
    p.add_argument("--component-id", type=int, default=GCS_COMPID, metavar="ID",
                   help=f"the MAVLink compid to speak as (default {GCS_COMPID}; not 190, QGroundControl's, "
                        f"when it shares the vehicle: docs/transport.md)")


def link_options(args: argparse.Namespace) -> dict:
    """The connect() options of the link arguments."""
    return dict(connect_timeout=args.timeout, heartbeat_hz=args.heartbeat_hz, system_id=args.system_id,
                component_id=args.component_id)


def print_events(link) -> None:
    """Print the link's retries and busy waits as they happen (stdout; errors stay one line on stderr)."""
    link.add_event_listener(lambda kind, message, **_: print(f"{kind}: {message}", flush=True))


def register(sub) -> None:
    p = sub.add_parser("upload", help="upload a mission file to the vehicle and verify it by read-back",
                       description="Upload a .waypoints or .plan mission, read it back and compare; "
                                   "with --start also arm, switch to AUTO and start at item 1.")
    p.add_argument("file", help="mission file (.waypoints or .plan)")
    add_link_arguments(p)
    lo, hi = (v / 100 for v in RADIUS_RANGE_CM)
    p.add_argument("--acceptance-radius", type=float, metavar="M",
                   help=f"before the upload, set the vehicle's WPNAV_RADIUS (the distance at which ArduSub "
                        f"counts every waypoint as reached; {lo:g}-{hi:g} m, whole cm) and read it back. "
                        f"ArduSub ignores a waypoint's own radius (param2); without this option the vehicle "
                        f"keeps its WPNAV_RADIUS (200 cm by default). The parameter stays set after the "
                        f"mission")
    p.add_argument("--start", action="store_true",
                   help="arm, switch to AUTO, start the mission and confirm it sails: armed in AUTO and "
                        "closer to its first waypoint, else the vehicle's reason and exit code 2")
    p.add_argument("--start-timeout", type=float, default=30.0, metavar="S",
                   help=f"with --start: wall seconds to wait for that confirmation (default 30; it watches "
                        f"at least {SETTLE_S:g} s of the vehicle's clock)")
    p.add_argument("--follow", action="store_true",
                   help="with --start: stay connected (keeping the GCS heartbeat, which ArduSub's GCS "
                        "failsafe needs) and print progress until the mission completes or Ctrl-C")
    p.add_argument("--hold", action="store_true",
                   help="if the vehicle is sailing a mission in AUTO: hold it in POSHOLD, upload, verify, "
                        "then resume at item 1 (without it such an upload is refused)")
    p.set_defaults(func=run)


def _sailing(link) -> bool:
    """True if the vehicle is armed in AUTO with a mission active (bounded wait for its state)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    try:
        st = link.wait_status(lambda s: s.mode is not None and s.mission_state is not None, 3.0)
    except TransportError:
        st = link.status()
    return bool(st.armed) and st.mode == ArduSubMode.AUTO and st.mission_state == mavlink.MISSION_STATE_ACTIVE


def _follow(link) -> None:
    """Print the vehicle's progress until the mission completes, it disarms, or Ctrl-C."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    last = None
    try:
        while True:
            st = link.status()
            now = (st.mission_seq, st.mission_state, st.armed)
            if now != last:
                print(f"item {st.mission_seq} of {st.mission_total}, {'armed' if st.armed else 'DISARMED'}, "
                      f"mode {st.mode_name}", flush=True)
                last = now
            if st.mission_state == mavlink.MISSION_STATE_COMPLETE or not st.armed:
                print("mission complete" if st.armed else "the vehicle disarmed: stopped following")
                return
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("stopped following (the mission goes on while a ground station stays connected)")


def _progress_bar(total: int):
    """A tqdm bar for long uploads on a terminal, else None."""
    if total < 50 or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="item", desc="upload", file=sys.stderr, leave=False)

    def update(done: int, n: int) -> None:
        bar.update(max(0, done - bar.n))
    return bar, update


def run(args: argparse.Namespace) -> int:
    from gbnn_mission.export import read_mission

    mission = read_mission(args.file)
    if args.acceptance_radius is not None:
        check_acceptance_radius(args.acceptance_radius)  # before connecting: nothing is sent
    bar, update = _progress_bar(len(mission))
    t0 = time.monotonic()
    try:
        with connect(args.connect, args.transport, **link_options(args)) as link:
            print_events(link)
            sailing = _sailing(link)
            if sailing and not args.hold:
                raise TransportError(
                    "the vehicle is sailing a mission in AUTO: an upload now would make it fly old and "
                    "new items mixed (ArduPilot writes items in place as they arrive); switch it to "
                    "POSHOLD first, or add --hold to hold it, upload, verify and resume at item 1",
                    call="upload", result="VEHICLE_SAILING")
            if sailing:
                handoff.hold(link)
                print("held the vehicle in POSHOLD for the upload")
            altitudes = terrain_altitudes(mission)
            if altitudes:  # an altitude mission: a downward rangefinder, reporting, with the range for it
                print(check_rangefinder(link, altitudes_m=altitudes).describe())
            radius = None
            if args.acceptance_radius is not None:
                try:
                    radius = set_acceptance_radius(link, args.acceptance_radius)
                except TransportError as err:
                    raise TransportError(f"{err}; the mission was not uploaded" + (
                        " (the vehicle is held in POSHOLD)" if sailing else ""),
                        call=err.call, result=err.result) from err
                print(radius.describe())
            try:
                on_vehicle = link.upload(mission, progress=update)
            except TransportError as err:
                if radius is None:
                    raise
                raise TransportError(f"{err}; {radius.param} is now {radius.read_back:g} {radius.unit} (set "
                                     f"before the upload)", call=err.call, result=err.result,
                                     on_vehicle=err.on_vehicle) from err
            dt = time.monotonic() - t0
            print(f"{args.file}: {len(on_vehicle)} items (home + {len(on_vehicle) - 1}) uploaded with "
                  f"{args.transport} and verified by read-back in {dt:.2f} s")
            if sailing:
                handoff.resume(link, seq=1)
                print("resumed in AUTO at item 1 of the new mission")
            elif args.start:
                mark = len(link.statustexts())
                link.start()
                print(f"started: {confirm_start(link, on_vehicle, texts_since=mark, timeout=args.start_timeout).describe()}")
            if args.start or sailing:
                if args.follow:
                    _follow(link)
                else:
                    print("note: this tool now disconnects; ArduSub disarms after about 5 s without a "
                          "ground station's HEARTBEAT (FS_GCS_ENABLE): keep QGroundControl connected, "
                          "or use --follow")
    finally:
        if bar is not None:
            bar.close()
    return 0
