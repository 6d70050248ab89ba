"""The ``gbnn-mission`` command line.

Each sub-command lives in its own module of this package with a ``register(subparsers)`` function
that adds its parser and sets ``func`` (taking the parsed args, returning an exit code). Errors of
the package's tree become one line on stderr and exit code 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gbnn_mission import __version__
from gbnn_mission.errors import GBNNMissionError

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = (
    "plan_grid", "plan", "show", "upload", "download", "mission_status", "mock_vehicle", "serve",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gbnn-mission",
        description="GBNN complete-coverage missions for ArduSub: plan, export, upload, replan.",
    )
    parser.add_argument("--version", action="version", version=f"gbnn-mission {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"gbnn_mission.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GBNNMissionError as err:
        print(f"gbnn-mission {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gbnn-mission {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
