"""Argument parsing helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from gbnn_mission.errors import ExportError


#: a shell word that is a coordinate list starting with a minus sign: "-33.8497,151.2503"
_NEGATIVE_COORDINATES = re.compile(r"^-(\d+\.?\d*|\.\d+)(\s*,\s*[-+]?(\d+\.?\d*|\.\d+))+$")


def protect_negative_coordinates(argv: list[str]) -> list[str]:
    """argparse takes any word starting with ``-`` that is not a plain number for an option, so
    ``--start -33.8497,151.2503`` fails with "expected one argument". A coordinate list starting
    with a minus sign gets a leading space, which argparse reads as a value and ``float`` ignores.

    >>> protect_negative_coordinates(["--start", "-33.85,151.25", "-v", "-3"])
    ['--start', ' -33.85,151.25', '-v', '-3']
    """
    return [" " + a if _NEGATIVE_COORDINATES.match(a) else a for a in argv]


def cell_arg(text: str) -> tuple[int, int]:
    """Parse ``X,Y`` into a cell."""
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a cell; write it as X,Y (e.g. 0,29)") from None
    return (x, y)


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as JSON (atomically: a temporary file renamed into place)."""
    import json  # here: a command that writes no JSON does not import it
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise ExportError(f"{path}: cannot write ({err.strerror})") from err
    return path
