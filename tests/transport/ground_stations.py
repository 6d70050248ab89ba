"""The other ground stations of the shared-link tests: a QGroundControl-like client and MAVProxy.

:class:`QGCLike` speaks as QGroundControl does on the mission protocol (sysid 255, compid 190):
it downloads the mission whenever MISSION_CURRENT's total changes and every ``poll_s`` (and, when
told to, ``react_to_uploads`` times on seeing an upload request addressed to another: behind a
router, the moment another ground station starts changing the mission); it takes only what is
addressed to it, gives a download up on a DENIED (as QGroundControl does) and counts what it saw. :func:`mavproxy` runs MAVProxy (PyPI, the dev extra) as a router in front
of a vehicle, on 127.0.0.1 only, and stops it; :func:`run_uploads` makes the 20 uploads and counts
failures and mixed missions. All are used by tests/transport/test_shared_link.py
(on the mock) and tests/sitl/test_router.py (on the SITL).
"""

from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as M

from gbnn_mission.mission.items import Mission
from gbnn_mission.transport.verify import differences
from tests.checkers import check_readback
from tests.transport.conftest import survey

QGC_SYSID, QGC_COMPID = 255, M.MAV_COMP_ID_MISSIONPLANNER
MT = M.MAV_MISSION_TYPE_MISSION
#: uploads per transport in the 20-upload tests
UPLOADS = 20


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Seen:
    """What the QGC-like client counted."""
    downloads: int = 0           # complete downloads
    denied: int = 0              # its requests answered MAV_MISSION_DENIED
    gave_up: int = 0             # downloads given up after 3 silent tries of a step
    requests_for_it: int = 0     # MISSION_REQUEST(_INT) addressed to it although it never uploads
    not_for_it: int = 0          # mission messages addressed to another ground station
    counts: list = field(default_factory=list)  # the MISSION_COUNT of each complete download


class QGCLike:
    """A second ground station on ``where``: ``("tcp", port)`` (connects) or ``("udp", port)``
    (listens there, answers whoever sent: a router's ``udpout``). Runs in a thread; ``close()``."""

    def __init__(self, where: tuple[str, int], *, poll_s: float | None = None, sysid: int = QGC_SYSID,
                 compid: int = QGC_COMPID, step_timeout_s: float = 0.5):
        kind, port = where
        self.sysid, self.compid, self.poll_s, self.step_timeout_s = sysid, compid, poll_s, step_timeout_s
        self._peer = None
        if kind == "tcp":
            self._sock = socket.create_connection(("127.0.0.1", port), timeout=5)
            self._write = self._sock.sendall
        else:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.bind(("127.0.0.1", port))
            self._write = lambda b: self._peer and self._sock.sendto(b, self._peer)
        self._sock.settimeout(0.02)
        self._mav = M.MAVLink(self, srcSystem=sysid, srcComponent=compid)
        self._rx = M.MAVLink(None)
        self._rx.robust_parsing = True
        self.seen = Seen()
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._total = None
        self._want = False          # a download is due
        self._dl = None             # (state, count, items, sent_at, tries) of the download in progress
        self._abandon: int | None = None
        #: download this many more times as soon as it sees another's MISSION_REQUEST (behind a router)
        self.react_to_uploads = 0
        self._thread = threading.Thread(target=self._run, name="qgc-like", daemon=True)
        self._thread.start()

    # the encoder's file
    def write(self, buf: bytes) -> None:
        try:
            self._write(buf)
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(3)
        self._sock.close()

    def __enter__(self) -> "QGCLike":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def wait_heard(self, timeout: float = 10.0) -> bool:
        """Wait (bounded) until the vehicle's MISSION_CURRENT has reached it."""
        end = time.monotonic() + timeout
        while self._total is None and time.monotonic() < end:
            time.sleep(0.02)
        return self._total is not None

    def abandon_upload(self, count: int) -> None:
        """Start an upload (MISSION_COUNT) and never answer the vehicle's requests (a QGroundControl
        that crashed or lost its link mid-upload): the vehicle is busy until its 8 s timeout."""
        self._abandon = count

    def snapshot(self) -> Seen:
        with self.lock:
            return Seen(**{k: (list(v) if isinstance(v, list) else v) for k, v in self.seen.__dict__.items()})

    # -- the loop -------------------------------------------------------------------------------
    def _run(self) -> None:
        next_hb = next_poll = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self._mav.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                           M.MAV_STATE_ACTIVE, 3))
                next_hb = now + 0.5
            if self.poll_s is not None and now >= next_poll:
                self._want, next_poll = True, now + self.poll_s
            if self._abandon is not None:
                self._mav.send(M.MAVLink_mission_count_message(1, 1, self._abandon, MT))
                self._abandon = None
            self._step(now)
            try:
                data, addr = self._sock.recvfrom(65536)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                return
            if not data:
                return
            self._peer = self._peer or addr
            for m in self._rx.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA" and m.get_srcSystem() == 1:
                    self._on(m)

    def _step(self, now: float) -> None:
        dl = self._dl
        if dl is None:
            if self._want:
                self._want = False
                self._dl = ["list", None, [], now, 1]
                self._mav.send(M.MAVLink_mission_request_list_message(1, 1, MT))
            return
        state, count, items, sent_at, tries = dl
        if now - sent_at < self.step_timeout_s:
            return
        if tries >= 3:
            with self.lock:
                self.seen.gave_up += 1
            self._dl = None
            return
        dl[3], dl[4] = now, tries + 1
        if state == "list":
            self._mav.send(M.MAVLink_mission_request_list_message(1, 1, MT))
        else:
            self._mav.send(M.MAVLink_mission_request_int_message(1, 1, len(items), MT))

    def _on(self, m) -> None:
        t = m.get_type()
        if t == "MISSION_CURRENT":
            if self._total is not None and m.total != self._total:
                self._want = True
            self._total = m.total
            return
        if not t.startswith("MISSION_") or not hasattr(m, "target_system"):
            return
        if (m.target_system, m.target_component) != (self.sysid, self.compid):
            with self.lock:
                self.seen.not_for_it += 1
            if t in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and self.react_to_uploads > 0:
                self.react_to_uploads -= 1
                self._want = True  # another ground station is changing the mission
            return
        dl = self._dl
        if t in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            with self.lock:
                self.seen.requests_for_it += 1
        elif t == "MISSION_ACK" and m.type == M.MAV_MISSION_DENIED:
            with self.lock:
                self.seen.denied += 1
            self._dl = None  # QGroundControl reports the error and gives the download up
        elif t == "MISSION_COUNT" and dl is not None and dl[0] == "list":
            dl[:] = ["items", m.count, [], time.monotonic(), 1]
            self._mav.send(M.MAVLink_mission_request_int_message(1, 1, 0, MT))
        elif t == "MISSION_ITEM_INT" and dl is not None and dl[0] == "items" and m.seq == len(dl[2]):
            dl[2].append(m)
            dl[3], dl[4] = time.monotonic(), 1
            if len(dl[2]) == dl[1]:
                self._mav.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, MT))
                with self.lock:
                    self.seen.downloads += 1
                    self.seen.counts.append(dl[1])
                self._dl = None
            else:
                self._mav.send(M.MAVLink_mission_request_int_message(1, 1, len(dl[2]), MT))


def sizes(n: int = UPLOADS) -> list[int]:
    """Alternately shrinking and growing: 45, 12, 50, 10, 55, 14, ... items incl. home."""
    return [(45 + 5 * (k // 2) % 20) if k % 2 == 0 else (12 - 2 * (k // 2) % 6) for k in range(n)]


def mission_k(k: int, n: int) -> Mission:
    # a depth per upload: a tail left from the one before differs from what was sent
    return survey(n, z=-1.0 - 0.25 * (k % 8), name=f"upload-{k}")


def run_uploads(link, vehicle, *, n_uploads: int = UPLOADS, truth=None, gap_s: float = 0.1):
    """Upload ``n_uploads`` missions, ``gap_s`` apart (the other client's downloads get through
    between them, as between a service's hand-overs); returns (failures, mixed, seconds per
    upload). ``truth()`` is what the vehicle holds (the mock's store; on the SITL a second read-back)."""
    failures, mixed, took = [], [], []
    truth = truth or (lambda: Mission.from_items(vehicle.mission()))
    for k, n in enumerate(sizes(n_uploads)):
        time.sleep(gap_s)
        sent = mission_k(k, n)
        t0 = time.monotonic()
        try:
            got = link.upload(sent)
        except Exception as err:  # counted, and the next upload goes on, as the run did
            failures.append(f"upload {k} ({n} items): {err}")
            continue
        finally:
            took.append(time.monotonic() - t0)
        check_readback(sent, got)
        held = truth()
        if held.items != got.items or differences(sent, held):
            mixed.append(f"upload {k}: the vehicle holds {len(held)} items, sent {n}: "
                         f"{differences(sent, held)[:3]}")
    return failures, mixed, took


def mavproxy_path() -> str | None:
    """MAVProxy's script beside this interpreter (the venv's dev extra), or on PATH."""
    beside = Path(sys.executable).with_name("mavproxy.py")
    return str(beside) if beside.is_file() else shutil.which("mavproxy.py")


@dataclass
class Router:
    tcp_url: str       # where the project connects (MAVProxy's tcpin output), MAVSDK style
    udp_port: int      # where MAVProxy sends (its udpout output): a QGCLike(("udp", port)) listens
    process: subprocess.Popen


@contextlib.contextmanager
def mavproxy(master_url: str, workdir: Path, *, udp_port: int | None = None, timeout: float = 30.0):
    """MAVProxy between the vehicle at ``master_url`` (``tcpout://127.0.0.1:PORT``) and two outputs
    on 127.0.0.1: ``--out tcpin`` (the project) and ``--out udpout`` (a QGC-like client), as BlueOS
    and MAVProxy users connect. Its default modules, ``--streamrate -1`` (it leaves the vehicle's
    stream rates alone), no state files, in ``workdir``. Stopped after (SIGTERM, then SIGKILL)."""
    exe = mavproxy_path()
    if exe is None:
        raise FileNotFoundError("mavproxy.py not found: pip install MAVProxy (the dev extra, pyproject.toml)")
    tcp_port, udp_port = free_port(), udp_port or free_port(socket.SOCK_DGRAM)
    master = master_url.replace("tcpout://", "tcp:")
    log = open(workdir / "mavproxy.log", "wb")
    proc = subprocess.Popen([exe, f"--master={master}", f"--out=tcpin:127.0.0.1:{tcp_port}",
                             f"--out=udpout:127.0.0.1:{udp_port}", "--daemon", "--non-interactive", "--no-state",
                             "--streamrate=-1"], cwd=workdir, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        end = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"MAVProxy exited ({proc.returncode}): {(workdir / 'mavproxy.log').read_text()[-1500:]}")
            try:
                socket.create_connection(("127.0.0.1", tcp_port), timeout=0.2).close()
                break
            except OSError:
                if time.monotonic() > end:
                    raise RuntimeError(f"MAVProxy did not listen within {timeout} s") from None
                time.sleep(0.05)
        yield Router(f"tcpout://127.0.0.1:{tcp_port}", udp_port, proc)
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()
