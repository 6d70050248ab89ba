"""The ``gbnn-mission`` command line.

Each sub-command lives in its own module of this package with a ``register(subparsers)`` function
that adds its parser and sets ``func`` (taking the parsed args, returning an exit code). Errors of
the package's tree become one line on stderr and exit code 2; nothing else is caught.

Start-up is part of what a user feels (docs/cli.md, Start-up): only the module of the command
being run is imported, so ``gbnn-mission --help`` imports no sub-command at all and each command
pays only for its own imports. The other commands are listed from :data:`COMMANDS` (name and
one-line help; tests/cli/test_startup.py checks the lines against each module's own).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from gbnn_mission import __version__
from gbnn_mission.errors import GBNNMissionError

#: Sub-commands in the order ``--help`` lists them: (name, module in this package, one-line help).
COMMANDS = (
    ("plan-grid", "plan_grid", "plan coverage of a grid map (.map text format)"),
    ("plan", "plan", "plan a survey (GeoJSON/KML/.plan) into ArduSub mission files"),
    ("show", "show", "summarise a .waypoints or .plan mission file"),
    ("upload", "upload", "upload a mission file to the vehicle and verify it by read-back"),
    ("download", "download", "download the vehicle's mission to a .waypoints or .plan file"),
    ("mission-status", "mission_status", "print the vehicle's mode, position and mission progress"),
    ("mock-vehicle", "mock_vehicle", "run the mock ArduSub vehicle (127.0.0.1 only)"),
    ("serve", "serve", "fly a survey and replan it when obstacles appear (HTTP API)"),
    ("sitl", "sitl", "run a real ArduSub SITL on 127.0.0.1 ports until Ctrl-C"),
    ("view", "view", "serve a plan's --html page on 127.0.0.1 and open it (the basemap needs http)"),
)


def _command_in(argv: list[str]) -> str | None:
    """The sub-command named in ``argv``: its first word that is not an option (the top level
    takes no option with a value)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the full parser of the command named in ``argv`` (default: every command:
    each of their modules is imported). When ``argv`` names a command, that command is the only
    one the parser holds (its usage and errors are its own; an unknown name is answered with the
    list of every command): a sub-parser per listed command costs ~0.6 ms of a start-up."""
    parser = argparse.ArgumentParser(
        prog="gbnn-mission",
        description="GBNN complete-coverage missions for ArduSub: plan, export, upload, replan.",
    )
    parser.add_argument("--version", action="version", version=f"gbnn-mission {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    chosen = None if argv is None else _command_in(argv)
    known = any(name == chosen for name, _, _ in COMMANDS)
    for name, module, help_ in COMMANDS:
        if argv is None or name == chosen:
            importlib.import_module(f"gbnn_mission.cli.{module}").register(sub)
        elif not known:  # listed only: its module is imported when it is the command run
            sub.add_parser(name, help=help_)
    return parser


def main(argv: list[str] | None = None) -> int:
    # numpy's OpenBLAS starts a thread per CPU when it is imported: 0.07 s of plan-grid's 0.25 s
    # start here (docs/cli.md, Start-up). No command does linear algebra big enough to use them, so
    # one, unless the user has set their own.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from gbnn_mission.cli.common import protect_negative_coordinates  # --start -33.85,151.25
    argv = protect_negative_coordinates(sys.argv[1:] if argv is None else list(argv))
    parser = build_parser(argv)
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
