"""Reading input text and JSON with errors that name the file and say how to fix it; shared by
every reader (geo inputs, mission files, the service's obstacle layers)."""

from __future__ import annotations

import json
from pathlib import Path

from gbnn_mission.errors import InputError


def read_text(path: str | Path) -> str:
    """The file's text (UTF-8, a BOM allowed). Raises :class:`InputError` if it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise InputError(f"{path}: no such file") from err
    except IsADirectoryError as err:
        raise InputError(f"{path}: is a folder, not a file") from err
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not UTF-8 text (bad byte at offset {err.start})") from err
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from err


def parse_json(text: str, *, source: str, expect: str = "") -> object:
    """``json.loads`` whose error names ``source``, the line and column, and what was expected."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        hint = f"; check the file is {expect}" if expect else ""
        raise InputError(f"{source}: invalid JSON at line {err.lineno}, column {err.colno} ({err.msg}){hint}") from err
