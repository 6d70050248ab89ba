"""The digest of the C sources (the .c and .h files of gbnn_mission/native), which setup.py builds
into the library (``gbnn_sources()``) and the loader compares with the sources beside it: a
library built from other sources (an edit, a pull) is not used. Standard library only: setup.py
loads this file by path, before the package can be imported.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def sources_digest(folder: Path) -> str | None:
    """16 hex digits of SHA-256 over the names and bytes of ``folder``'s *.c and *.h files in name
    order, or None when there are none (an install that ships no sources)."""
    files = sorted(Path(folder).glob("*.[ch]"))
    if not files:
        return None
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
