"""Start a real ArduSub SITL binary (named by the environment variable ARDUSUB_SITL) for tests.

SITL binds every interface, so when ``unshare -rn`` works it runs in a private network namespace
(only its own loopback) and its TCP 5760 is forwarded to a free 127.0.0.1 port here through a Unix
socket; otherwise it runs on this machine's loopback. SITL waits for the first connection on 5760
before it runs. No ArduPilot code or binary is part of this project.

>>> with ArduSubSITL.from_env(speedup=1) as sitl:     # doctest: +SKIP
...     link = connect(sitl.url)                       # tcpout://127.0.0.1:PORT
"""

from __future__ import annotations

import os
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


def netns_available() -> bool:
    """True if an unprivileged private network namespace can be made here."""
    if not shutil.which("unshare") or not shutil.which("ip"):
        return False
    r = subprocess.run(["unshare", "-rn", "ip", "link", "set", "lo", "up"], capture_output=True, timeout=10)
    return r.returncode == 0


class ArduSubSITL:
    """One SITL process. ``url`` is where a transport connects (available after :meth:`start`)."""

    def __init__(self, binary: str, *, speedup: float = 1.0, home: str = "47.397742,8.545594,0,0",
                 model: str = "vectored", defaults: str | None = None, isolate: bool | None = None):
        self.binary, self.speedup, self.home, self.model, self.defaults = binary, speedup, home, model, defaults
        self.isolate = netns_available() if isolate is None else isolate
        self._proc: subprocess.Popen | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self.url = ""

    @classmethod
    def from_env(cls, **kwargs) -> "ArduSubSITL":
        """From ARDUSUB_SITL (the binary's path); raises LookupError if it is unset."""
        binary = os.environ.get(ENV)
        if not binary:
            raise LookupError(f"{ENV} is not set: point it at an ArduSub SITL binary (e.g. build/sitl/bin/ardusub)")
        return cls(binary, **kwargs)

    def _command(self) -> list[str]:
        cmd = [self.binary, "--model", self.model, "--home", self.home, "--speedup", str(self.speedup), "-I0"]
        if self.defaults:
            cmd += ["--defaults", self.defaults]
        return cmd

    def start(self, timeout: float = 30.0) -> "ArduSubSITL":
        self._tmp = tempfile.TemporaryDirectory(prefix="ardusub-sitl-")
        work = Path(self._tmp.name)
        log = open(work / "sitl.log", "wb")
        if self.isolate:
            sock = work / "mav.sock"
            inner = (f"ip link set lo up && ({sys.executable} -m sitl.forward {sock} 5760 &) && "
                     + " ".join(f"'{c}'" for c in self._command()))
            env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
            self._proc = subprocess.Popen(["unshare", "-rn", "sh", "-c", inner], cwd=work, stdout=log,
                                          stderr=subprocess.STDOUT, env=env, start_new_session=True)
            end = time.monotonic() + timeout
            while not sock.exists():
                if time.monotonic() > end or self._proc.poll() is not None:
                    self.stop()
                    raise RuntimeError(f"SITL did not come up in its namespace (log: {work / 'sitl.log'})")
                time.sleep(0.05)
            self._listener = socket.socket()
            self._listener.bind(("127.0.0.1", 0))
            self._listener.listen(4)

            def unix_connect():
                s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                s.connect(str(sock))
                return s
            threading.Thread(target=serve, args=(self._listener, unix_connect, self._stop), daemon=True).start()
            self.url = f"tcpout://127.0.0.1:{self._listener.getsockname()[1]}"
        else:
            self._proc = subprocess.Popen(self._command(), cwd=work, stdout=log, stderr=subprocess.STDOUT,
                                          start_new_session=True)
            self.url = "tcpout://127.0.0.1:5760"
        return self

    def stop(self, timeout: float = 10.0) -> None:
        """Terminate the SITL process group (then kill it), stop forwarding, remove the work dir."""
        self._stop.set()
        if self._listener is not None:
            self._listener.close()
        if self._proc is not None and self._proc.poll() is None:
            os.killpg(self._proc.pid, 15)
            try:
                self._proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self._proc.pid, 9)
                self._proc.wait(timeout)
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "ArduSubSITL":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
