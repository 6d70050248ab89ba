"""The digest of the C sources (the .c and .h files of gbnn_mission/native), which setup.py builds
into the library (``gbnn_sources()``) and the loader compares with the sources beside it: a
library built from other sources (an edit, a pull) is not used. Standard library only: setup.py
loads this file by path, before the package can be imported.
"""

from __future__ import annotations

import zlib
from pathlib import Path


def sources_digest(folder: Path) -> str | None:
    """16 hex digits, CRC-32 then Adler-32, over the names and bytes of ``folder``'s *.c and *.h
    files in name order, or None when there are none (an install that ships no sources). A
    check for edits, not against forgery: zlib is imported in under a millisecond, hashlib's
    OpenSSL in about 10 ms of every process's start-up."""
    files = sorted(Path(folder).glob("*.[ch]"))
    if not files:
        return None
    data = b"".join(f.name.encode() + b"\0" + f.read_bytes() + b"\0" for f in files)
    return f"{zlib.crc32(data):08x}{zlib.adler32(data):08x}"
