"""Fixtures for the real ArduSub SITL tier (tests/sitl/test_ardusub_*.py, marked ``sitl``).

One SITL per test module (``sitl``), booted once until its EKF uses GPS: a boot costs about 5 s
of wall time at speed-up 10 and every module then starts from a fresh vehicle at home. Between the
tests of a module ``vehicle`` resets it (disarmed, MANUAL, mission cleared), which is what a
test's outcome depends on; the vehicle stays where the last test left it (tests plan from where
it is, or from home when it is near). Everything listens on 127.0.0.1; the SITL runs in its own
network namespace. Times that matter are taken from the vehicle's own clock (``time_boot_ms``),
so a busy machine slows a test down without changing what it measures.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import TransportError
from gbnn_mission.transport import ArduSubMode, connect
from sitl.ardusub_sitl import ENV, FAITHFUL_SPEEDUP, ArduSubSITL

SPEEDUP = FAITHFUL_SPEEDUP
#: GCS heartbeats per wall second: the failsafe fires after 5 s simulated = 0.5 s wall at 10x
HEARTBEAT_HZ = 10.0
HOME = (47.397742, 8.545594)
M_LAT = 111_320.0
#: short protocol timeouts (the SITL answers in milliseconds), bounded retries
LINK = {"mavsdk": dict(heartbeat_hz=HEARTBEAT_HZ, connect_timeout=30.0, mavsdk_timeout=1.0, command_timeout=1.0),
        "pymavlink": dict(heartbeat_hz=HEARTBEAT_HZ, connect_timeout=30.0, item_timeout=1.0, command_timeout=1.0)}


def sitl_reason() -> str | None:
    """Why the tier cannot run here (None: it can)."""
    binary = os.environ.get(ENV)
    if not binary:
        return f"{ENV} is not set: no ArduSub SITL binary to run (make test sets it to ../shared/sitl/ardusub)"
    if not Path(binary).is_file():
        return f"{ENV}={binary}: no such file"
    return None


needs_sitl = pytest.mark.skipif(sitl_reason() is not None, reason=sitl_reason() or "")
sitl_tier = [pytest.mark.sitl, needs_sitl]


def ll(north_m: float, east_m: float) -> tuple[float, float]:
    """(lat, lon) of a point north_m / east_m from HOME."""
    return (HOME[0] + north_m / M_LAT, HOME[1] + east_m / (M_LAT * math.cos(math.radians(HOME[0]))))


def ne(lat: float, lon: float) -> tuple[float, float]:
    """(north, east) metres of (lat, lon) from HOME."""
    return ((lat - HOME[0]) * M_LAT, (lon - HOME[1]) * M_LAT * math.cos(math.radians(HOME[0])))


def sim_wait(seconds_simulated: float) -> float:
    """Wall-time bound for something that takes ``seconds_simulated`` on the vehicle (generous:
    the SITL runs slower than SPEEDUP when the machine is busy)."""
    return 10.0 + 3.0 * seconds_simulated / SPEEDUP


@dataclass
class Fix:
    t: float        # vehicle clock (s since boot)
    lat: float
    lon: float
    z: float        # m relative to home (negative below the surface)
    speed: float    # horizontal, m/s
    armed: bool
    mode: int
    wall: float = 0.0  # time.time() when it arrived here


@dataclass
class Recorder:
    """The vehicle's own reports, with its clock: GLOBAL_POSITION_INT fixes, MISSION_ITEM_REACHED
    (seq, time of the last fix), modes. Attach with ``link.add_listener(rec)``."""
    fixes: list[Fix] = field(default_factory=list)
    reached: list[tuple[int, float]] = field(default_factory=list)
    texts: list[tuple[float, str]] = field(default_factory=list)
    armed: bool = False
    mode: int = -1
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __call__(self, name: str, f: dict) -> None:
        with self._lock:
            if name == "HEARTBEAT":
                self.armed = bool(f["base_mode"] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                self.mode = f["custom_mode"]
            elif name == "GLOBAL_POSITION_INT":
                self.fixes.append(Fix(f["time_boot_ms"] / 1000, f["lat"] / 1e7, f["lon"] / 1e7,
                                      f["relative_alt"] / 1000, math.hypot(f["vx"], f["vy"]) / 100,
                                      self.armed, self.mode, time.time()))
            elif name == "MISSION_ITEM_REACHED":
                self.reached.append((f["seq"], self.now))
            elif name == "STATUSTEXT":
                t = f["text"]
                self.texts.append((self.now, t.decode(errors="replace") if isinstance(t, bytes) else str(t)))

    @property
    def now(self) -> float:
        """The vehicle's clock at its last fix (s)."""
        return self.fixes[-1].t if self.fixes else 0.0

    def reached_at(self, seq: int, since: float = 0.0) -> float | None:
        with self._lock:
            return next((t for s, t in self.reached if s == seq and t >= since), None)

    def track(self, since: float = 0.0) -> list[Fix]:
        with self._lock:
            return [f for f in self.fixes if f.t >= since]


def wait_for(pred, timeout: float, what: str, *, sitl: ArduSubSITL | None = None):
    """Poll ``pred`` (bounded); returns its first truthy value, else fails naming ``what``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        if sitl is not None and not sitl.running():
            raise AssertionError(f"the SITL exited while waiting for {what}: {sitl.log_text()[-1000:]}")
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def reset_vehicle(sitl: ArduSubSITL) -> None:
    """Disarmed, MANUAL, no mission: what every test starts from (bounded)."""
    with connect(sitl.url, "pymavlink", **LINK["pymavlink"]) as link:
        sitl.wait_ready(link)
        st = link.wait_status(lambda s: s.armed is not None and s.mode is not None, 10)
        if st.mode != ArduSubMode.MANUAL:
            link.set_mode(ArduSubMode.MANUAL)
        if st.armed:
            link.disarm()
        link.wait_status(lambda s: not s.armed, 10)
        try:
            link.clear()
        except TransportError:
            time.sleep(0.5)
            link.clear()


@pytest.fixture(scope="session")
def compiled_kernels(tmp_path_factory):
    """Plan one tiny survey first: loading (or, after an edit, compiling) the planner's numba
    kernels holds the interpreter for seconds to minutes, and must not happen while a service
    in this process sails a sped-up SITL (its link would miss ACKs and heartbeats)."""
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.mission.build import MissionOptions
    from gbnn_mission.pipeline import plan_survey

    f = box_geojson(tmp_path_factory.mktemp("warm") / "warm.geojson", 0, 0, 20, 20)
    survey = Survey.from_file(f, obstacles=[box_geojson(f.parent / "rock.geojson", 8, 8, 12, 12)])
    plan = plan_survey(survey, cell_size=4.0, options=MissionOptions(depth=2.0))
    from gbnn_mission.path.route import route_clear  # the service's obstacle check
    route_clear(np.array([[0, 0], [1, 1]]), np.ones((2, 2), bool))
    return plan


@pytest.fixture(scope="module")
def sitl(compiled_kernels):
    """A booted ArduSub SITL (EKF on GPS) for the tests of one module; stopped after them."""
    reason = sitl_reason()
    if reason:
        pytest.skip(reason)
    s = ArduSubSITL.from_env(speedup=SPEEDUP)
    s.start()
    try:
        with connect(s.url, "pymavlink", **LINK["pymavlink"]) as link:
            s.wait_ready(link, timeout=90)
        yield s
    finally:
        s.stop()


@pytest.fixture
def vehicle(sitl):
    """The module's SITL, reset (disarmed, MANUAL, mission cleared) before the test."""
    reset_vehicle(sitl)
    yield sitl
    if not sitl.running():
        pytest.fail(f"the SITL exited during the test: {sitl.log_text()[-1000:]}")


@pytest.fixture
def open_link(vehicle):
    """``open_link(transport)`` connects to the vehicle with a :class:`Recorder` attached;
    returns (link, recorder). Every link is closed after the test."""
    links = []

    def open_(transport: str = "pymavlink", url: str | None = None, **options):
        rec = Recorder()
        link = connect(url or vehicle.url, transport, **{**LINK[transport], **options})
        links.append(link)
        link.add_listener(rec)
        vehicle.wait_ready(link)
        wait_for(lambda: rec.fixes, 10, "a position fix")
        return link, rec

    yield open_
    for link in links:
        link.close()


def box_geojson(path, n0: float, e0: float, n1: float, e1: float, **props) -> Path:
    """Write a GeoJSON Feature: the box north n0..n1, east e0..e1 (metres from HOME)."""
    import json

    ring = [ll(n0, e0), ll(n0, e1), ll(n1, e1), ll(n1, e0), ll(n0, e0)]
    path = Path(path)
    path.write_text(json.dumps({"type": "Feature", "properties": {"name": path.stem, **props},
                                "geometry": {"type": "Polygon",
                                             "coordinates": [[[lon, lat] for lat, lon in ring]]}}))
    return path


def service_config(tmp_path, survey: Path, url: str, *, transport: str = "pymavlink", end: str = "loiter",
                   cell: float = 4.0, depth: float = 2.0, max_items: int = 655, **service):
    """A ServiceConfig for ``survey`` on the SITL at ``url`` (lanes north, API on a free port)."""
    from gbnn_mission.service.config import ServiceConfig

    return ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": cell, "lane_angle": 0.0},
        "mission": {"depth_m": depth, "end": end, "max_items": max_items},
        "vehicle": {"connect": url, "transport": transport, "timeout_s": 30.0, "heartbeat_hz": HEARTBEAT_HZ},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.5, **service},
    })
