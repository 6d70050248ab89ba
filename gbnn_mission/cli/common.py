"""Argument parsing helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gbnn_mission.errors import ExportError


def cell_arg(text: str) -> tuple[int, int]:
    """Parse ``X,Y`` into a cell."""
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a cell; write it as X,Y (e.g. 0,29)") from None
    return (x, y)


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as JSON (atomically: a temporary file renamed into place)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise ExportError(f"{path}: cannot write ({err.strerror})") from err
    return path
