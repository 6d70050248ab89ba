"""Faults the mock vehicle injects on demand, as one frozen value (swap it at run time)."""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink


@dataclass(frozen=True)
class Faults:
    """What goes wrong on the link and in the mission protocol.

    Attributes:
        loss: probability that each packet, in either direction, is dropped.
        latency_s: wall-clock delay added to every packet the vehicle sends.
        duplicate: probability that each packet the vehicle sends is sent twice.
        error_ack_at: during an upload, answer item ``k`` with ``error_ack_result`` and abort the
            transfer (items before ``k`` stay written: ArduPilot uploads are not atomic).
        error_ack_result: the MAV_MISSION_RESULT sent for ``error_ack_at``.
        silent_after: during an upload, stop requesting items once item ``k`` is stored; the
            vehicle then cancels after its 8 s (simulated) upload timeout, as ArduPilot does.
        once: the two mission faults above apply to the next upload only.
    """

    loss: float = 0.0
    latency_s: float = 0.0
    duplicate: float = 0.0
    error_ack_at: int | None = None
    error_ack_result: int = mavlink.MAV_MISSION_ERROR
    silent_after: int | None = None
    once: bool = True

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate"):
            v = getattr(self, name)
            if not 0.0 <= v < 1.0:
                raise ValueError(f"Faults.{name} = {v!r} must be in [0, 1)")
        if self.latency_s < 0:
            raise ValueError(f"Faults.latency_s = {self.latency_s!r} must be >= 0")
