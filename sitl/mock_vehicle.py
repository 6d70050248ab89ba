"""A mock ArduSub 4.x vehicle over MAVLink 2, on 127.0.0.1 only (spec: ardusub.md).

>>> from sitl.mock_vehicle import MockVehicle
>>> with MockVehicle(speedup=10) as v:              # a free TCP port on 127.0.0.1
...     v.add_obstacle([(8.5, 47.0), (8.5001, 47.0), (8.5001, 47.0001)])
...     url = v.url                                  # "tcpout://127.0.0.1:PORT"

Runs in a background thread (``start``/``stop``, or ``with``) or on its own
(``python -m sitl.mock_vehicle --listen tcp://127.0.0.1:5760`` / ``gbnn-mission mock-vehicle``).
The clock runs ``speedup`` times wall time; every ArduSub delay (1 s request resend, 8 s upload
timeout, 5 s GCS failsafe, position estimate delay) is in simulated seconds. The vehicle is
simulated in steps of at most ``SIM_STEP_S`` simulated seconds whatever the speed-up (motion,
failsafe and the streams at their simulated rates), and a loop held up for longer than
``MAX_LAG_S`` (a busy machine) slows the clock down, as a SITL under load runs slower than asked,
instead of jumping ahead of the ground station it talks to. The loop wakes every ``tick_s`` (10 ms)
and at once when a message arrives (answered at once); what an iteration sends goes out in one
write. Each wake of a thread costs about 0.1 ms of CPU on these machines, so the loop steps only
on its tick.
"""

from __future__ import annotations

import math
import random
import threading
import time
from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl import commands
from sitl.faults import Faults
from sitl.geo import LocalFrame
from sitl.link import Link
from sitl.mission_store import DEFAULT_CAPACITY, MissionProtocol, home_item
from sitl.navigation import Navigator, TrackPoint
from sitl.params import Params
from sitl.sonar import Sonar

F = mavlink
DEFAULT_HOME = (47.397742, 8.545594, 0.0)
MODES = {F.SUB_MODE_STABILIZE: "STABILIZE", F.SUB_MODE_ACRO: "ACRO", F.SUB_MODE_ALT_HOLD: "ALT_HOLD",
         F.SUB_MODE_AUTO: "AUTO", F.SUB_MODE_GUIDED: "GUIDED", F.SUB_MODE_CIRCLE: "CIRCLE",
         F.SUB_MODE_SURFACE: "SURFACE", F.SUB_MODE_POSHOLD: "POSHOLD", F.SUB_MODE_MANUAL: "MANUAL"}
NEEDS_POSITION = {F.SUB_MODE_AUTO, F.SUB_MODE_GUIDED, F.SUB_MODE_CIRCLE, F.SUB_MODE_POSHOLD}
GCS_FAILSAFE_S = 5.0
#: Stream rates in simulated Hz; GLOBAL_POSITION_INT and MISSION_CURRENT as the SITL with sub.parm
#: sends them (3.0 and 2.0 Hz measured).
RATES_HZ = {"HEARTBEAT": 1.0, "GLOBAL_POSITION_INT": 3.0, "MISSION_CURRENT": 2.0, "HOME_POSITION": 0.2,
            "OBSTACLE_DISTANCE": 5.0}
#: Simulated seconds per simulation step, at most (speed-up 50 with 10 ms ticks: 5 steps a tick):
#: under the fastest stream's period, so each stream goes out at its simulated rate at any speed-up.
SIM_STEP_S = 0.1
#: Wall seconds between two ticks of the loop (the default ``tick_s``; it was 5 ms: twice the
#: wake-ups for the same simulation steps).
TICK_S = 0.01
#: A loop iteration counts for at most this much wall time (see the module docs).
MAX_LAG_S = 0.02


class MockVehicle:
    """The mock vehicle. All public reads are consistent snapshots (taken under one lock).

    Args:
        listen: ``tcp://127.0.0.1:PORT`` (0 = free port), ``udp://...`` or ``udpout://...``.
        speedup: simulated seconds per wall second.
        home: (lat, lon, alt_m) of home; the vehicle starts there at the surface.
        capacity: mission items including home (655 on ArduSub).
        faults: :class:`Faults` to start with (``vehicle.faults = ...`` changes them).
        ekf_delay_s: simulated seconds before a position estimate (SITL: about 37); AUTO, GUIDED,
            CIRCLE and POSHOLD are refused before.
        arming_refusal: if set, arming is refused with "PreArm: <this>".
        sonar_range_m: range of the simulated sonar (OBSTACLE_DISTANCE is sent once obstacles exist).
        seed: seed of the fault random generator (runs are reproducible).
        gcs_silent_wall_s: the GCS failsafe also waits this much wall time since the last
            ground-station heartbeat (0: its 5 s of simulated time alone, as ArduSub). For tests at
            high speed-ups on a busy machine, where 5 s of the mock's clock are 100 ms of wall
            time and a starved heartbeat thread would disarm it.
    """

    def __init__(self, listen: str = "tcp://127.0.0.1:0", *, speedup: float = 1.0,
                 home: tuple[float, float, float] = DEFAULT_HOME, capacity: int = DEFAULT_CAPACITY,
                 faults: Faults = Faults(), ekf_delay_s: float = 0.0, arming_refusal: str | None = None,
                 sonar_range_m: float = 30.0, seed: int = 0, tick_s: float = TICK_S,
                 gcs_silent_wall_s: float = 0.0):
        if speedup <= 0:
            raise ValueError(f"speedup {speedup!r} must be > 0")
        self.speedup, self.ekf_delay_s, self.arming_refusal = speedup, ekf_delay_s, arming_refusal
        self._lock = threading.RLock()
        self._faults = faults
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._tick = tick_s
        self.home = home
        self._frame = LocalFrame(home[0], home[1])
        self.sim_time = 0.0
        self.message_time = 0.0  # the clock at the arrival of the messages being handled (_run)
        self.armed = False
        self.mode = F.SUB_MODE_MANUAL
        self._last_gcs_hb: float | None = None
        self._last_gcs_hb_wall = 0.0  # time.monotonic() of that heartbeat
        self.gcs_silent_wall_s = gcs_silent_wall_s
        self._reached: list[int] = []
        self._texts: list[str] = []
        self._track: list[TrackPoint] = []
        self._next_stream = {k: 0.0 for k in RATES_HZ}
        self.link = Link(listen, faults=lambda: self._faults, rng=random.Random(seed))
        self.protocol = MissionProtocol(home_item(*home), send=self.link.send, text=self._text,
                                        now=lambda: self.sim_time, clear_allowed=self._clear_allowed,
                                        faults=lambda: self._faults, consume_fault=self._consume_fault,
                                        capacity=capacity)
        self.params = Params()
        self.nav = Navigator(self._frame, reached=self._on_reached, text=self._text, disarm=self._disarm,
                             params=self.params)
        self.nav.z = 0.0
        self.sonar = Sonar(self._frame, max_range_m=sonar_range_m)

    # -- lifecycle -----------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """Where a ground station connects (MAVSDK URL style, e.g. ``tcpout://127.0.0.1:PORT``)."""
        return self.link.client_url

    def start(self) -> "MockVehicle":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mock-ardusub", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop and close the sockets (idempotent, bounded)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError(f"mock vehicle loop did not stop within {timeout} s")
        self._thread = None
        self.link.close()

    def __enter__(self) -> "MockVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- public state --------------------------------------------------------------------------
    @property
    def faults(self) -> Faults:
        return self._faults

    @faults.setter
    def faults(self, value: Faults) -> None:
        with self._lock:
            self._faults = value

    def mission(self) -> list:
        """The stored mission as :class:`MissionItem` (item 0 home), as a download would return it."""
        with self._lock:
            return list(self.protocol.items)

    @property
    def reached(self) -> list[int]:
        """Every MISSION_ITEM_REACHED seq sent, in order."""
        with self._lock:
            return list(self._reached)

    @property
    def statustexts(self) -> list[str]:
        with self._lock:
            return list(self._texts)

    def track(self) -> list[TrackPoint]:
        """The true track (one point per simulation step in which the vehicle moved)."""
        with self._lock:
            return list(self._track)

    @property
    def position(self) -> tuple[float, float, float]:
        """(lat, lon, z) now; z in metres, negative below the surface."""
        with self._lock:
            return (*self.nav.latlon(), self.nav.z)

    @property
    def mission_state(self) -> int:
        with self._lock:
            return self.nav.mission_state(len(self.protocol.items))

    @property
    def current_seq(self) -> int:
        with self._lock:
            return self.nav.seq

    def add_obstacle(self, polygon_lonlat) -> int:
        """Add an obstacle (shapely Polygon or [(lon, lat), ...]) that the sonar sees; its index."""
        with self._lock:
            return self.sonar.add(polygon_lonlat)

    def clear_obstacles(self) -> None:
        with self._lock:
            self.sonar.clear()

    def entered_obstacle(self) -> bool:
        """True if any point of the true track lies in an obstacle."""
        with self._lock:
            return any(self.sonar.inside(*self._frame.to_en(p.lat, p.lon)) for p in self._track)

    def wait_until(self, predicate, timeout: float, poll: float = 0.01) -> bool:
        """Wait (wall seconds, bounded) until ``predicate(self)``; returns whether it held."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate(self):
                return True
            time.sleep(poll)
        return bool(predicate(self))

    # -- callbacks -----------------------------------------------------------------------------
    def _text(self, s: str, severity: int = F.MAV_SEVERITY_WARNING) -> None:
        self._texts.append(s)
        self.link.send(F.MAVLink_statustext_message(severity, s.encode()[:50], 0, 0))

    def _on_reached(self, seq: int) -> None:
        self._reached.append(seq)
        self.link.send(F.MAVLink_mission_item_reached_message(seq))

    def _disarm(self, reason: str) -> None:
        if self.armed:
            self.armed = False
            self._text(f"{reason}: disarming", F.MAV_SEVERITY_CRITICAL)

    def _consume_fault(self) -> None:
        if self._faults.once:
            self._faults = replace(self._faults, error_ack_at=None, silent_after=None)

    def _clear_allowed(self) -> bool:
        return not (self.armed and self.nav.state == F.MISSION_STATE_ACTIVE)

    def has_position(self) -> bool:
        return self.sim_time >= self.ekf_delay_s

    # -- loop ----------------------------------------------------------------------------------
    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            # a message wakes the loop at once (it is answered at once); the simulation steps on
            # the tick, and after any message but a heartbeat (the vehicle's loop runs between two
            # commands: a disarm in AUTO completes the mission before a mode change that follows
            # it). Ground stations' heartbeats alone (4 per simulated second) make no step.
            msgs = self.link.poll(max(0.0, last + self._tick - time.monotonic()))
            now = time.monotonic()
            with self._lock:
                # the vehicle's clock when they came, though not stepped to yet: a heartbeat
                # between two ticks counts from then, not from the last step
                self.message_time = self.sim_time + min(now - last, max(MAX_LAG_S, self._tick)) * self.speedup
                for key, msg in msgs:
                    commands.handle(self, key, msg)
                if now - last >= self._tick or any(m.get_type() != "HEARTBEAT" for _, m in msgs):
                    dt = min(now - last, max(MAX_LAG_S, self._tick)) * self.speedup
                    last = now
                    n = max(1, math.ceil(dt / SIM_STEP_S - 1e-9))
                    for _ in range(n):
                        self._step(dt / n)
                self.link.flush()

    def _step(self, dt: float) -> None:
        """One simulation step of ``dt`` simulated seconds (under the lock)."""
        self.sim_time += dt
        self.protocol.update()
        if (self.armed and self._last_gcs_hb is not None
                and self.sim_time - self._last_gcs_hb > GCS_FAILSAFE_S
                and time.monotonic() - self._last_gcs_hb_wall >= self.gcs_silent_wall_s):
            self._disarm("GCS Failsafe")
        moved_from = (self.nav.east, self.nav.north, self.nav.z)
        self.nav.step(dt, self.sim_time, self.protocol.items, armed=self.armed, mode=self.mode)
        if (self.nav.east, self.nav.north, self.nav.z) != moved_from or not self._track:
            lat, lon = self.nav.latlon()
            self._track.append(TrackPoint(self.sim_time, lat, lon, self.nav.z))
        self._streams(self.sim_time)

    def _streams(self, now: float) -> None:
        """Send each stream at its rate in simulated time, as SITL does: at speed-up N a ground
        station gets N times as many messages per wall second, the same number per metre sailed."""
        for name, hz in RATES_HZ.items():
            if now < self._next_stream[name]:
                continue
            # from when it was due, not when it went out (steps of 0.1 s keep 3 Hz at 3 Hz, not 2.5)
            self._next_stream[name] = max(self._next_stream[name] + 1.0 / hz, now)
            if name == "OBSTACLE_DISTANCE" and not self.sonar.polygons_lonlat:
                continue
            self.link.send(commands.stream_message(self, name))


def main(argv: list[str] | None = None) -> int:
    """Run the mock in the foreground until interrupted (prints its client URL first)."""
    import argparse

    ap = argparse.ArgumentParser(prog="mock-vehicle", description="a mock ArduSub vehicle on 127.0.0.1")
    add_arguments(ap)
    import sys

    from gbnn_mission.cli.common import protect_negative_coordinates  # --home -42.9,147.3
    return run_from_args(ap.parse_args(protect_negative_coordinates(sys.argv[1:] if argv is None else argv)))


def add_arguments(ap) -> None:
    ap.add_argument("--listen", default="tcp://127.0.0.1:5760",
                    help="tcp://127.0.0.1:PORT, udp://127.0.0.1:PORT or udpout://127.0.0.1:PORT")
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--loss", type=float, default=0.0, help="packet loss probability, both ways")
    ap.add_argument("--latency", type=float, default=0.0, help="seconds added to each packet sent")
    ap.add_argument("--duplicate", type=float, default=0.0, help="probability a sent packet is doubled")
    ap.add_argument("--capacity", type=int, default=DEFAULT_CAPACITY, help="mission items including home")
    ap.add_argument("--ekf-delay", type=float, default=0.0, help="simulated s before a position estimate")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many wall seconds")
    ap.add_argument("--home", type=_latlon, default=DEFAULT_HOME[:2], metavar="LAT,LON",
                    help=f"home position (default {DEFAULT_HOME[0]},{DEFAULT_HOME[1]}), e.g. --home -42.9,147.3")


def _latlon(text: str) -> tuple[float, float]:
    import argparse
    text = text.strip()
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON in degrees (e.g. 47.3977,8.5456)") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude must be within +-90 and longitude within +-180")
    return (lat, lon)


def run_from_args(args) -> int:
    faults = Faults(loss=args.loss, latency_s=args.latency, duplicate=args.duplicate)
    with MockVehicle(args.listen, speedup=args.speedup, faults=faults, capacity=args.capacity,
                     ekf_delay_s=args.ekf_delay, home=(*args.home, 0.0)) as v:
        print(f"mock ArduSub listening; connect with {v.url}", flush=True)
        try:
            v._stop.wait(args.duration)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
