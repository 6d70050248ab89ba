"""Reading input text and JSON with errors that name the file and say how to fix it; shared by
every reader (geo inputs, mission files, the service's obstacle layers). JSON nested deeper than
:data:`MAX_JSON_DEPTH` is refused with an :class:`InputError` before it is parsed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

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


#: how deeply :func:`parse_json` lets arrays and objects nest: GeoJSON needs 4 for a
#: MultiPolygon's coordinates and a few more for its Feature and FeatureCollection, a QGC plan
#: about 5; far deeper text is an attack or a bug, and Python's own parser would fail on it with a
#: RecursionError (about 1000 deep) that names nothing
MAX_JSON_DEPTH = 64

#: a JSON string (its escapes included), a run of characters that are neither brackets nor
#: quotes, or a stray quote: what :func:`json_depth` removes to leave the brackets outside strings
_NOT_BRACKETS = re.compile(r'"(?:[^"\\]|\\.)*"|[^\[\]{}"]+|"')


def json_depth(text: str) -> int:
    """How deeply arrays and objects nest in JSON ``text`` (brackets inside strings do not
    count; for text that is not valid JSON, an estimate).

    >>> json_depth('{"a": [1, [2, "]]]"]]}')
    3
    """
    brackets = np.frombuffer(_NOT_BRACKETS.sub("", text).encode("ascii"), dtype=np.uint8)
    if not len(brackets):
        return 0
    opens = (brackets == ord("[")) | (brackets == ord("{"))
    return max(0, int(np.cumsum(np.where(opens, 1, -1)).max()))


def check_json_depth(text: str, *, source: str, max_depth: int = MAX_JSON_DEPTH, hint: str = "") -> None:
    """Raise :class:`InputError` naming ``source`` if arrays and objects nest deeper than
    ``max_depth`` in JSON ``text`` (what :func:`parse_json` checks first; the HTTP API checks it
    alone to answer 400, not 422)."""
    # the count first: a document with fewer brackets than the limit cannot nest deeper
    if text.count("[") + text.count("{") > max_depth and (depth := json_depth(text)) > max_depth:
        raise InputError(f"{source}: JSON nested {depth} deep, deeper than the {max_depth} levels "
                         f"allowed{hint}")


def parse_json(text: str, *, source: str, expect: str = "", max_depth: int = MAX_JSON_DEPTH) -> object:
    """``json.loads`` whose error names ``source``, the line and column, and what was expected.

    Arrays and objects nested deeper than ``max_depth`` are refused before parsing, with an
    :class:`InputError` (never a RecursionError, which would name nothing and could end the
    thread that reads, e.g. the service's folder watcher)."""
    hint = f"; check the file is {expect}" if expect else ""
    check_json_depth(text, source=source, max_depth=max_depth, hint=hint)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"{source}: invalid JSON at line {err.lineno}, column {err.colno} ({err.msg}){hint}") from err
    except RecursionError as err:  # within max_depth, yet the stack is short (a thread's)
        raise InputError(f"{source}: JSON nested too deep to parse here (at most {max_depth} levels "
                         f"are allowed){hint}") from err
