"""A TCP relay on 127.0.0.1 that a test can cut: the radio link, a router or a tether that drops.

>>> with Relay(("127.0.0.1", vehicle_port)) as relay:        # doctest: +SKIP
...     url = relay.url                                        # "tcpout://127.0.0.1:PORT"
...     relay.cut()                                            # every connection closed, none taken
...     relay.mend()                                           # new connections relayed again

Each client connection gets its own connection to the target; bytes are copied both ways by one
thread (select, bounded waits). Stopped by ``close()`` (or ``with``).
"""

from __future__ import annotations

import select
import socket
import threading


class Relay:
    def __init__(self, target: tuple[str, int]):
        self.target = target
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listen.bind(("127.0.0.1", 0))
        self._listen.listen(8)
        self.port = self._listen.getsockname()[1]
        self._pairs: dict[socket.socket, socket.socket] = {}
        self._lock = threading.Lock()
        self._open = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="relay", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"tcpout://127.0.0.1:{self.port}"

    def cut(self) -> None:
        """Close every relayed connection and refuse new ones (a client sees EOF, then refusals)."""
        with self._lock:
            self._open = False
            for s in list(self._pairs):
                s.close()
            self._pairs.clear()

    def mend(self, target: tuple[str, int] | None = None) -> None:
        """Relay new connections again (to ``target`` from now on, if given: a vehicle that came
        back behind the same address on another port of its own)."""
        with self._lock:
            self._open = True
            if target is not None:
                self.target = target

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                socks = [self._listen, *self._pairs]
            try:
                readable, _, _ = select.select(socks, [], [], 0.05)
            except (OSError, ValueError):
                continue  # a socket closed by cut() meanwhile
            for s in readable:
                if s is self._listen:
                    self._accept()
                    continue
                with self._lock:
                    other = self._pairs.get(s)
                if other is None:
                    continue
                try:
                    data = s.recv(65536)
                    if data:
                        other.sendall(data)
                        continue
                except OSError:
                    pass
                with self._lock:  # one side closed: close both
                    for x in (s, other):
                        self._pairs.pop(x, None)
                        x.close()

    def _accept(self) -> None:
        try:
            client, _ = self._listen.accept()
        except OSError:
            return
        with self._lock:
            refuse = not self._open
        if refuse:
            client.close()
            return
        client.settimeout(2.0)  # a send to a client that stopped reading waits, bounded
        with self._lock:
            target = self.target
        try:
            upstream = socket.create_connection(target, timeout=2.0)
        except OSError:
            client.close()
            return
        with self._lock:
            self._pairs[client], self._pairs[upstream] = upstream, client

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.cut()
        self._listen.close()

    def __enter__(self) -> "Relay":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
