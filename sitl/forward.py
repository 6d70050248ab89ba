"""Byte forwarding between a TCP port and a Unix socket (to reach a SITL inside a private
network namespace, where only its loopback exists). ``python -m sitl.forward UNIX_PATH PORT``
listens on UNIX_PATH and connects each client to 127.0.0.1:PORT (run inside the namespace)."""

from __future__ import annotations

import socket
import sys
import threading


def pipe(a: socket.socket, b: socket.socket) -> None:
    """Copy a->b and b->a until either side closes."""
    def one(src, dst):
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
    threading.Thread(target=one, args=(a, b), daemon=True).start()
    threading.Thread(target=one, args=(b, a), daemon=True).start()


def serve(listener: socket.socket, connect, stop: threading.Event | None = None) -> None:
    """Accept on ``listener``; pipe each client to ``connect()``'s socket."""
    listener.settimeout(0.2)
    while stop is None or not stop.is_set():
        try:
            client, _ = listener.accept()
        except TimeoutError:
            continue
        except OSError:
            return
        try:
            pipe(client, connect())
        except OSError:
            client.close()


def connect_retrying(port: int, timeout: float = 30.0) -> socket.socket:
    """Connect to 127.0.0.1:port, retrying while the program there is still starting (bounded)."""
    import time

    end = time.monotonic() + timeout
    while True:
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=5)
            s.settimeout(None)  # an idle link must not time out
            return s
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def main(argv: list[str]) -> int:
    path, port = argv[0], int(argv[1])
    lst = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    lst.bind(path)
    lst.listen(4)
    serve(lst, lambda: connect_retrying(port))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
