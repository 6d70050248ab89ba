"""Start a real ArduSub SITL binary (named by the environment variable ARDUSUB_SITL) for tests.

SITL binds every interface, so when ``unshare -rn`` works it runs in a private network namespace
(only its own loopback) and its TCP ports 5760, 5762 and 5763 (SERIAL0-2, shifted by 10·N with
``instance=N``, SITL's ``-I N``) are forwarded to free 127.0.0.1 ports here through Unix sockets;
otherwise it runs on this machine's loopback. SITL waits for the first connection on 5760 before
it runs (its clock starts then). Each SITL works in its own temporary folder (``eeprom.bin``,
``logs/``), wiped at start (``-w``) and removed at stop. No ArduPilot code or binary is part of
this project.

Parameters come from ``defaults``: the constructor's, else ARDUSUB_SITL_DEFAULTS, else a
``sub.parm`` beside the binary (``../shared/sitl/sub.parm`` is ArduSub's own default SITL set).

>>> with ArduSubSITL.from_env(speedup=10) as sitl:     # doctest: +SKIP
...     link = connect(sitl.url, heartbeat_hz=10)      # tcpout://127.0.0.1:PORT (SERIAL0)
...     sitl.wait_ready(link)                          # the EKF uses GPS: AUTO is accepted now

Speed-up: :data:`FAITHFUL_SPEEDUP` (10) is the fastest measured to fly like real time on a 2-core
machine shared with other work (docs/testing.md, "ArduSub SITL in the loop").
"""

from __future__ import annotations

import os
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from sitl.forward import serve

ENV = "ARDUSUB_SITL"
ENV_DEFAULTS = "ARDUSUB_SITL_DEFAULTS"
DEFAULT_HOME = "47.397742,8.545594,0,0"
#: The fastest speed-up measured to fly missions as at real time here (see the module docstring).
FAITHFUL_SPEEDUP = 10.0
#: SERIAL0, SERIAL1, SERIAL2 of instance 0 (``-I N`` adds 10·N).
SERIAL_PORTS = (5760, 5762, 5763)
EKF_READY_TEXT = "is using GPS"  # "EKF3 IMU0 is using GPS": AUTO is refused before it


def netns_available() -> bool:
    """True if an unprivileged private network namespace can be made here."""
    if not shutil.which("unshare") or not shutil.which("ip"):
        return False
    r = subprocess.run(["unshare", "-rn", "ip", "link", "set", "lo", "up"], capture_output=True, timeout=10)
    return r.returncode == 0


def default_parameters(binary: str | os.PathLike) -> str | None:
    """ARDUSUB_SITL_DEFAULTS if set, else ``sub.parm`` beside ``binary`` if there, else None."""
    env = os.environ.get(ENV_DEFAULTS)
    if env:
        return env
    beside = Path(binary).resolve().parent / "sub.parm"
    return str(beside) if beside.is_file() else None


class ArduSubSITL:
    """One SITL process. ``url`` (SERIAL0) and ``urls`` (SERIAL0-2) are where transports connect,
    available after :meth:`start`. SERIAL1/2 answer only once SITL has booted (a client on
    ``url`` first).

    Args:
        binary: the ArduSub SITL executable.
        speedup: SITL's ``--speedup`` (simulated seconds per wall second).
        home: ``lat,lon,alt,heading``.
        model: SITL frame model (``vectored``).
        defaults: parameter file for ``--defaults`` (see :func:`default_parameters` when None).
        isolate: run in a private network namespace (default: when ``unshare -rn`` works).
        instance: SITL's ``-I N`` (ports shifted by 10·N), so SITLs can share a namespace.
        extra_args: more command-line arguments for the binary.
    """

    def __init__(self, binary: str, *, speedup: float = 1.0, home: str = DEFAULT_HOME,
                 model: str = "vectored", defaults: str | None = None, isolate: bool | None = None,
                 instance: int = 0, extra_args: tuple[str, ...] = ()):
        self.binary, self.speedup, self.home, self.model = str(binary), speedup, home, model
        self.defaults = defaults if defaults is not None else default_parameters(binary)
        self.instance, self.extra_args = int(instance), tuple(extra_args)
        self.isolate = netns_available() if isolate is None else isolate
        self._proc: subprocess.Popen | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._outer: subprocess.Popen | None = None
        self._log = None
        self.url = ""
        self.urls: tuple[str, ...] = ()
        #: True once :meth:`wait_ready` saw the EKF use GPS (it then stays on GPS)
        self.ready = False

    @classmethod
    def from_env(cls, **kwargs) -> "ArduSubSITL":
        """From ARDUSUB_SITL (the binary's path); raises LookupError if it is unset."""
        binary = os.environ.get(ENV)
        if not binary:
            raise LookupError(f"{ENV} is not set: point it at an ArduSub SITL binary (e.g. build/sitl/bin/ardusub)")
        return cls(binary, **kwargs)

    @property
    def ports(self) -> tuple[int, ...]:
        """SITL's own TCP ports (inside its namespace when isolated)."""
        return tuple(p + 10 * self.instance for p in SERIAL_PORTS)

    @property
    def workdir(self) -> Path | None:
        return Path(self._tmp.name) if self._tmp is not None else None

    def log_text(self) -> str:
        """What the SITL printed so far (for failure messages)."""
        w = self.workdir
        try:
            return (w / "sitl.log").read_text(errors="replace") if w else ""
        except OSError:
            return ""

    def command(self) -> list[str]:
        """The binary's command line."""
        cmd = [self.binary, "--model", self.model, "--home", self.home, "--speedup", f"{self.speedup:g}",
               "-I", str(self.instance), "-w"]
        if self.defaults:
            cmd += ["--defaults", str(Path(self.defaults).resolve())]
        return cmd + list(self.extra_args)

    _command = command  # the old private name

    def start(self, timeout: float = 30.0) -> "ArduSubSITL":
        """Start the process (and the forwarding); returns before SITL boots (it waits for a client
        on ``url``). Raises RuntimeError with the log's tail if it does not come up."""
        if not Path(self.binary).is_file():
            raise RuntimeError(f"{self.binary}: no such SITL binary ({ENV})")
        self.ready = False
        self._tmp = tempfile.TemporaryDirectory(prefix="ardusub-sitl-")
        work = Path(self._tmp.name)
        self._log = open(work / "sitl.log", "wb")
        if self.isolate:
            socks = [work / f"serial{i}.sock" for i in range(len(self.ports))]
            forwarders = " ".join(f"({shlex.quote(sys.executable)} -m sitl.forward {shlex.quote(str(s))} {p} &);"
                                  for s, p in zip(socks, self.ports))
            inner = f"ip link set lo up && {forwarders} exec {shlex.join(self.command())}"
            env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
            self._proc = subprocess.Popen(["unshare", "-rn", "sh", "-c", inner], cwd=work, stdout=self._log,
                                          stderr=subprocess.STDOUT, env=env, start_new_session=True)
            end = time.monotonic() + timeout
            while not all(s.exists() for s in socks):
                if time.monotonic() > end or self._proc.poll() is not None:
                    self.stop()
                    raise RuntimeError(f"SITL did not come up in its namespace: {self.log_text()[-2000:]}")
                time.sleep(0.05)
            # forwarded by a process of its own: a forwarding thread in the test process would
            # share its GIL with the transports' threads (measured: 30 ms a round trip, 20 s to
            # read back 655 items, against 5 s from a separate process)
            self._outer = subprocess.Popen([sys.executable, "-m", "sitl.ardusub_sitl", *map(str, socks)],
                                           stdout=subprocess.PIPE, stderr=self._log, env=env,
                                           start_new_session=True, text=True)
            line = self._outer.stdout.readline().split()
            if len(line) != len(socks):
                self.stop()
                raise RuntimeError(f"the SITL port forwarder did not start: {self.log_text()[-2000:]}")
            urls = [f"tcpout://127.0.0.1:{int(p)}" for p in line]
            self.urls = tuple(urls)
        else:
            self._proc = subprocess.Popen(self.command(), cwd=work, stdout=self._log, stderr=subprocess.STDOUT,
                                          start_new_session=True)
            self.urls = tuple(f"tcpout://127.0.0.1:{p}" for p in self.ports)
        self.url = self.urls[0]
        return self

    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def wait_ready(self, link, timeout: float | None = None) -> None:
        """Wait (bounded) until the vehicle can fly AUTO: its EKF uses GPS (the STATUSTEXT "EKF3
        IMU0 is using GPS", about 40 s simulated after boot) and ``link`` has its position.

        ``link`` is a connected transport. The first client on ``url`` sees the boot texts; once
        one call has seen them, later calls (other links, the EKF stays on GPS) only wait for a
        position. ``timeout`` defaults to 120 simulated seconds in wall time, at least 30 s.
        Raises TimeoutError with the vehicle's last texts, RuntimeError if the SITL exited.
        """
        timeout = timeout if timeout is not None else max(30.0, 120.0 / self.speedup)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if link.status().lat is not None:
                if self.ready or any(EKF_READY_TEXT in t for t in link.statustexts()):
                    self.ready = True
                    return
            if not self.running():
                raise RuntimeError(f"SITL exited while booting: {self.log_text()[-2000:]}")
            time.sleep(0.05)
        raise TimeoutError(f"SITL not ready (EKF using GPS, position) within {timeout:.0f} s; "
                           f"last texts: {link.statustexts()[-5:]}")

    def stop(self, timeout: float = 10.0) -> None:
        """Terminate the SITL process group (then kill it), stop forwarding, remove the work dir
        (idempotent)."""
        if self._outer is not None:
            self._outer.kill()
            self._outer.wait(timeout)
            self._outer.stdout.close()
            self._outer = None
        if self._proc is not None and self._proc.poll() is None:
            try:
                os.killpg(self._proc.pid, 15)
                self._proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self._proc.pid, 9)
                self._proc.wait(timeout)
            except ProcessLookupError:
                pass
        if self._proc is not None:
            # the forwarders share the process group; make sure none outlives the SITL
            try:
                os.killpg(self._proc.pid, 9)
            except (ProcessLookupError, PermissionError):
                pass
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "ArduSubSITL":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _forward_out(paths: list[str]) -> int:
    """Listen on a free 127.0.0.1 port per Unix socket path, print the ports on one line, and pipe
    each client to its socket (the launcher's forwarder process; runs until killed)."""
    threads = []
    ports = []
    for path in paths:
        lst = socket.socket()
        lst.bind(("127.0.0.1", 0))
        lst.listen(4)
        ports.append(str(lst.getsockname()[1]))

        def unix_connect(path=path):
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.connect(path)
            c.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 16)
            return c
        threads.append(threading.Thread(target=serve, args=(lst, unix_connect), daemon=True))
    for t in threads:
        t.start()
    print(" ".join(ports), flush=True)
    for t in threads:
        t.join()
    return 0


if __name__ == "__main__":
    raise SystemExit(_forward_out(sys.argv[1:]))
