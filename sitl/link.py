"""The mock's network side: MAVLink 2 over TCP (server) or UDP on 127.0.0.1 only, with faults.

URLs: ``tcp://127.0.0.1:PORT`` (listen; many clients), ``udp://127.0.0.1:PORT`` (listen, answer
whoever sent), ``udpout://127.0.0.1:PORT`` (send to a ground station listening there). Port 0
picks a free port. Faults (loss both ways, latency and duplicates on what is sent) are applied here.
"""

from __future__ import annotations

import heapq
import ipaddress
import random
import select
import socket
import time
from itertools import count
from urllib.parse import urlparse

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.faults import Faults


def parse_listen_url(url: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a listen URL; raises ValueError unless the host is loopback."""
    u = urlparse(url)
    if u.scheme not in ("tcp", "udp", "udpout") or u.port is None:
        raise ValueError(f"{url!r}: write tcp://127.0.0.1:PORT, udp://127.0.0.1:PORT or udpout://127.0.0.1:PORT")
    host = u.hostname or "127.0.0.1"
    if host == "localhost":
        host = "127.0.0.1"
    try:
        loopback = ipaddress.ip_address(host).is_loopback and ipaddress.ip_address(host).version == 4
    except ValueError:
        loopback = False
    if not loopback:
        raise ValueError(f"{url!r}: the mock vehicle only binds or sends to 127.0.0.1 (got {host!r})")
    return u.scheme, host, u.port


class _Peer:
    def __init__(self, key, sock=None):
        self.key, self.sock = key, sock
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True


class Link:
    """Sockets, parsers and fault injection. Not thread-safe: used by the vehicle's loop only."""

    def __init__(self, url: str, *, faults, rng: random.Random, sysid: int = 1, compid: int = 1):
        self.scheme, host, port = parse_listen_url(url)
        self._faults = faults  # callable returning the current Faults
        self._rng = rng
        self._enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._peers: dict[object, _Peer] = {}
        self._delayed: list = []
        self._tie = count()
        kind = socket.SOCK_STREAM if self.scheme == "tcp" else socket.SOCK_DGRAM
        self._sock = socket.socket(socket.AF_INET, kind)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if self.scheme == "udpout":
            self._sock.bind((host, 0))
            self._peers[(host, port)] = _Peer((host, port))
            self.address = (host, port)
        else:
            self._sock.bind((host, port))
            self.address = self._sock.getsockname()
            if self.scheme == "tcp":
                self._sock.listen(8)
        self._sock.setblocking(False)

    @property
    def client_url(self) -> str:
        """The URL a ground station (gbnn_mission.transport.connect) uses to reach this link."""
        host, port = self.address
        return {"tcp": f"tcpout://{host}:{port}", "udp": f"udpout://{host}:{port}",
                "udpout": f"udpin://{host}:{port}"}[self.scheme]

    @property
    def n_clients(self) -> int:
        return len(self._peers)

    def close(self) -> None:
        for p in list(self._peers.values()):
            if p.sock is not None:
                p.sock.close()
        self._peers.clear()
        self._sock.close()

    # -- receive -------------------------------------------------------------------------------
    def poll(self, timeout: float) -> list[tuple[object, object]]:
        """Wait up to ``timeout`` s; return [(peer key, message)] that survived the loss fault."""
        socks = [self._sock] + [p.sock for p in self._peers.values() if p.sock is not None]
        wait = max(0.0, min(timeout, self._next_due() - time.monotonic()))
        readable, _, _ = select.select(socks, [], [], wait)
        out = []
        for s in readable:
            if s is self._sock and self.scheme == "tcp":
                conn, addr = s.accept()
                conn.settimeout(2.0)  # recv only after select; a send may wait, bounded
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._peers[addr] = _Peer(addr, conn)
            elif s is self._sock:
                try:
                    data, addr = s.recvfrom(65535)
                except (BlockingIOError, ConnectionRefusedError):
                    continue
                peer = self._peers.setdefault(addr, _Peer(addr))
                out += self._parse(peer, data)
            else:
                peer = next(p for p in self._peers.values() if p.sock is s)
                try:
                    data = s.recv(65535)
                except OSError:
                    data = b""
                if not data:
                    self._drop(peer)
                    continue
                out += self._parse(peer, data)
        return out

    def _parse(self, peer: _Peer, data: bytes):
        loss = self._faults().loss
        msgs = peer.parser.parse_buffer(data) or []
        return [(peer.key, m) for m in msgs
                if m.get_type() != "BAD_DATA" and not (loss and self._rng.random() < loss)]

    def _drop(self, peer: _Peer) -> None:
        if peer.sock is not None:
            peer.sock.close()
        self._peers.pop(peer.key, None)

    # -- send ----------------------------------------------------------------------------------
    def send(self, msg, to=None) -> None:
        """Queue for one peer (``to``: its key) or for every peer, through the send faults; it
        goes out at the next :meth:`flush` once due (at once without a latency fault)."""
        buf = msg.pack(self._enc)
        self._enc.seq = (self._enc.seq + 1) % 256
        f: Faults = self._faults()
        keys = [to] if to is not None else list(self._peers)
        for key in keys:
            copies = 2 if f.duplicate and self._rng.random() < f.duplicate else 1
            for _ in range(copies):
                if f.loss and self._rng.random() < f.loss:
                    continue
                due = time.monotonic() + f.latency_s
                heapq.heappush(self._delayed, (due, next(self._tie), key, buf))

    def _next_due(self) -> float:
        return self._delayed[0][0] if self._delayed else float("inf")

    def flush(self) -> None:
        """Send every queued message that is due, in order: to a TCP peer in one write (what a
        loop iteration made: its streams, answers and texts), to a UDP peer a datagram each.
        One write per iteration, not per message, wakes the ground station's reader once."""
        now = time.monotonic()
        out: dict[object, list[bytes]] = {}
        while self._delayed and self._delayed[0][0] <= now:
            _, _, key, buf = heapq.heappop(self._delayed)
            out.setdefault(key, []).append(buf)
        for key, bufs in out.items():
            peer = self._peers.get(key)
            if peer is None:
                continue
            try:
                if peer.sock is not None:
                    peer.sock.sendall(b"".join(bufs))
                else:
                    for buf in bufs:
                        self._sock.sendto(buf, peer.key)
            except (BlockingIOError, ConnectionRefusedError):
                pass  # a full or unreachable peer loses the packet, as a radio link would
            except OSError:
                if peer.sock is not None:
                    self._drop(peer)
