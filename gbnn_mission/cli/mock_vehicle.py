"""``gbnn-mission mock-vehicle --listen URL``: run the mock ArduSub on 127.0.0.1 until Ctrl-C."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    from sitl import mock_vehicle

    p = sub.add_parser("mock-vehicle", help="run the mock ArduSub vehicle (127.0.0.1 only)",
                       description="Run a mock ArduSub 4.x vehicle that behaves as the real one measured.")
    mock_vehicle.add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sitl import mock_vehicle

    try:
        return mock_vehicle.run_from_args(args)
    except ValueError as err:  # a non-loopback --listen, a bad fault value
        from gbnn_mission.errors import InputError
        raise InputError(f"mock-vehicle: {err}") from err
